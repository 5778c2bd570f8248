"""From a produce name to a settled, observed scene and an environment over it."""

from __future__ import annotations

import contextlib
import fcntl
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from dfgrasp.env.environment import EpisodeSetup, GraspEnvironment
from dfgrasp.env.instances import ensure_instances
from dfgrasp.errors import ConfigError, NoGraspError
from dfgrasp.paths import produce_dir
from dfgrasp.produce.catalog import label, produce_type
from dfgrasp.sim.camera import Cameras
from dfgrasp.sim.depth_noise import D435
from dfgrasp.sim.observe import observe
from dfgrasp.sim.placement import place
from dfgrasp.sim.scene import SCENES, Scene
from dfgrasp.types import Observation, ProduceInstance


def prepare_scene(inst: ProduceInstance, scene: str, distractors: list[ProduceInstance],
                  rng: np.random.Generator, deformable: bool = False, width: int = 640,
                  height: int = 480, noise: bool = True) -> tuple[Scene, np.ndarray, Observation]:
    """Place (from ``rng``), settle and render the three views; returns the scene restored to
    its settled state, that state, and what the cameras saw (the D435 noise drawn from ``rng``)."""
    built = Scene(scene, place(scene, inst, distractors, rng), deformable=deformable)
    built.settle()
    start = built.state()
    labels = tuple(sorted({label(p.instance.produce) for p in built.placements}))
    with Cameras(built, width, height) as cams:
        obs = observe(built, cams, labels, depth_noise=D435 if noise else None, rng=rng)
    built.restore(start)
    return built, start, obs


@contextlib.contextmanager
def _store_lock(root: Path) -> Iterator[None]:
    """One process at a time makes instances under ``root`` (a vector env's workers all ask
    for the same one at once)."""
    root.mkdir(parents=True, exist_ok=True)
    with open(root / ".make.lock", "w") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def make(produce: str = "apple", instance: int = 0, seed: int = 0, deformable: bool = False,
         scene: str = "tabletop", *, distractors: tuple[str, ...] = ("tomato", "lemon", "banana"),
         detector: str = "segmentation", noise: bool = True, width: int = 640,
         height: int = 480, frames: bool = False, root: Path | None = None, **options):
    """A `GraspEnvironment` for instance ``instance`` of ``produce`` placed with ``seed``.

    ``distractors`` are the types around the target in the ``clutter`` scene; ``frames`` adds
    the primary view's RGB and depth to every observation; ``options`` go to
    `GraspEnvironment` (``cfg``, ``control_timestep``, ``reward``, ``palm_control``,
    ``clip_actions``, ``perceived``, ``record``).
    """
    # deferred: perception imports open3d (about 1.3 s), which only making an environment needs,
    # not importing dfgrasp.env (every method imports its policies)
    from dfgrasp.perception import perceive

    produce_type(produce)  # unknown names raise listing the known ones
    SCENES.get(scene)
    if isinstance(instance, bool) or not isinstance(instance, int) or instance < 0:
        raise ConfigError(f"instance must be a whole number >= 0, got {instance!r}")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise ConfigError(f"seed must be an integer, got {seed!r}")
    with _store_lock(root or produce_dir()):
        target = ensure_instances([produce], instance + 1, root=root, progress=False)[instance]
        others = ([] if SCENES.get(scene).distractors == 0 else
                  [ensure_instances([t], 1, root=root, progress=False)[0] for t in distractors])
    built, start, obs = prepare_scene(target, scene, others, np.random.default_rng(seed),
                                      deformable, width, height, noise)
    perception = perceive(obs, detector=detector)
    if perception.grasp is None:
        raise NoGraspError(f"{target.name} placed with seed {seed}: "
                           f"{perception.no_grasp_reason or 'perception found no grasp'}")
    primary = obs.frames[0]
    setup = EpisodeSetup(built, start, perception.grasp, obs.target_label, target, perception,
                         (primary.rgb, primary.depth_m) if frames else None)
    return GraspEnvironment(setup, **options)
