"""What an environment is made of, checked when it is made: `make`'s and the Gymnasium
env's keyword arguments as one settings class of the package's validation layer
(`dfgrasp.config.settings`).

A bad value is refused by ``make(...)`` or ``gymnasium.make("dfgrasp/Grasp-v0", ...)`` itself,
before any scene is built, with one line per problem naming the argument, what was given and
what is valid, e.g. ``EnvSettings: produce = "appel": unknown produce type 'appel'; known:
grape, cherry, ...`` or ``EnvSettings: colour = "red": unknown key; valid keys: produce, ...``.
"""

from __future__ import annotations

from dataclasses import field
from pathlib import Path
from typing import Annotated, Literal

from pydantic import AfterValidator, BeforeValidator, Field

from dfgrasp.config import check_known, known, settings
from dfgrasp.errors import SimulationError
from dfgrasp.produce.catalog import catalog
from dfgrasp.sim.camera import ImageHeight, ImageWidth
from dfgrasp.sim.episode import CONTROL_TIMESTEP_S
from dfgrasp.sim.scene import SCENES
from dfgrasp.sim.stepping import substeps_for
from dfgrasp.types import ExecutionConfig, Positive

ProduceName = Annotated[str, known(lambda n: catalog().canonical(n))]
Reward = Literal["outcome", "shaped"]


def _detector(name: str) -> str:
    # deferred: the detectors live in perception, which imports open3d (about 1.3 s); making
    # an environment needs it anyway, importing dfgrasp.env does not
    from dfgrasp.perception.detection import DETECTORS

    return check_known(DETECTORS.canonical, name)


def _path(value: object) -> object:
    return Path(value) if isinstance(value, str) else value


@settings
class EnvSettings:
    """The keyword arguments of `dfgrasp.env.make` (and of the Gymnasium env, with
    `GymSettings`'s two more).

    - ``produce``, ``instance``: the generated instance ``<produce>-<instance>`` (made in the
      store ``root`` if missing, its F_min measured); ``seed`` places it and draws the depth
      noise;
    - ``scene`` (``tabletop``, ``clutter``), ``distractors`` (the types around the target in
      ``clutter``), ``deformable`` (a flex body);
    - perception: ``detector``, ``noise`` (the D435 depth model), ``width`` x ``height`` of the
      views; ``frames`` adds the primary view's RGB-D to every observation;
    - the episode (`GraspEnvironment`): ``cfg`` (its phases), ``control_timestep`` (a whole
      multiple of ``cfg.timestep_s``), ``reward``, ``palm_control``, ``clip_actions``,
      ``perceived`` (the perceived box in the observation), ``record`` (the series).
    """

    produce: ProduceName = "apple"
    instance: Annotated[int, Field(ge=0)] = 0
    seed: int = 0
    deformable: bool = False
    scene: Annotated[str, known(SCENES.canonical)] = "tabletop"
    distractors: tuple[ProduceName, ...] = ("tomato", "lemon", "banana")
    detector: Annotated[str, AfterValidator(_detector)] = "segmentation"
    noise: bool = True
    width: ImageWidth = 640
    height: ImageHeight = 480
    frames: bool = False
    root: Annotated[Path | None, BeforeValidator(_path)] = None
    cfg: ExecutionConfig = field(default_factory=ExecutionConfig)
    control_timestep: Positive = CONTROL_TIMESTEP_S
    reward: Reward = "outcome"
    palm_control: bool = False
    clip_actions: bool = False
    perceived: bool = True
    record: bool = True

    def __post_init__(self) -> None:
        try:
            substeps_for(self.control_timestep, self.cfg.timestep_s)
        except SimulationError as exc:
            raise ValueError(str(exc)) from None

    def episode_options(self) -> dict:
        """The keyword arguments of `GraspEnvironment` among these settings."""
        return dict(cfg=self.cfg, control_timestep=self.control_timestep, reward=self.reward,
                    palm_control=self.palm_control, clip_actions=self.clip_actions,
                    perceived=self.perceived, record=self.record)


@settings
class GymSettings(EnvSettings):
    """`EnvSettings` and the Gymnasium env's own two: ``normalised_actions`` (the action
    space is ``[-1, 1]`` per action, mapped linearly onto its bounds in newtons and m/s, as
    stable-baselines3 expects) and ``flat_observations`` (one ``float32`` Box of every
    observation concatenated in the order of the ``Dict`` space, the phase and the label
    one-hot, in place of that ``Dict``: ``MlpPolicy`` takes it as it is)."""

    normalised_actions: bool = False
    flat_observations: bool = False
