"""Gymnasium adapter of the grasp environment: ``gymnasium.make("dfgrasp/Grasp-v0", ...)``.

The keyword arguments are `dfgrasp.env.settings.GymSettings`'s: `make`'s, checked when the
env is made (an unknown produce, key or value is refused there, not at ``reset``), and two
options for learners such as stable-baselines3:

- ``normalised_actions=True``: the action space is ``[-1, 1]`` per action (``float32``, as
  stable-baselines3 recommends), mapped linearly onto the action's bounds (``[0, 100]`` N, and
  ``+-0.2`` m/s with ``palm_control``);
- ``flat_observations=True``: one Box in place of the ``Dict``, through Gymnasium's
  ``FlattenObservation``: every observation in the order of ``OBSERVATIONS`` (and
  ``PERCEIVED``), the phase and the label one-hot. ``MlpPolicy`` takes it as it is; without
  it, SB3's ``MultiInputPolicy`` takes the ``Dict``.

Spaces follow the dm_env specs: a ``Box`` per float observation and for the action,
``Discrete`` for the phase and the label. ``reset(seed=s)`` with a new seed places the item anew
(``make(..., seed=s)``, logging what it prepares); a reset without a new seed restores the
settled scene, without rendering or perceiving again. ``info`` carries the ground truth at
``reset`` and, with the outcome, at the last step (`GraspEnvironment.extras`; empty between,
where a vector env would merge it every step), never in the observation.
"""

from __future__ import annotations

import dataclasses
from collections import OrderedDict

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.wrappers import FlattenObservation

from dfgrasp.env.environment import action_spec, observation_spec
from dfgrasp.env.settings import GymSettings
from dfgrasp.env.setup import make_from
from dfgrasp.errors import SimulationError


def _space(spec) -> spaces.Space:
    if np.issubdtype(spec.dtype, np.integer) and spec.shape == ():
        return spaces.Discrete(int(spec.maximum) - int(spec.minimum) + 1,
                               start=int(spec.minimum))
    return spaces.Box(np.broadcast_to(spec.minimum, spec.shape).astype(spec.dtype),
                      np.broadcast_to(spec.maximum, spec.shape).astype(spec.dtype),
                      spec.shape, spec.dtype)


class GraspGymEnv(gymnasium.Env):
    """The environment of `GymSettings` (``normalised_actions`` and ``flat_observations`` are
    the wrappers `make_gym_env` adds)."""

    metadata = {"render_modes": []}

    def __init__(self, render_mode: str | None = None, **kwargs) -> None:
        self.settings = s = GymSettings(**kwargs)
        self.render_mode = render_mode  # none is rendered: gymnasium.make warns of any asked
        # The scene is built at the first reset, not here: a vector env makes one of these in
        # its own process for the spaces, then forks its workers, and a process that has
        # rendered (EGL) or run perception (OpenMP) before forking hangs its children.
        self.env = None
        shape = (s.height, s.width) if s.frames else None
        self.observation_space = spaces.Dict(OrderedDict(
            (name, _space(spec)) for name, spec in observation_spec(s.perceived, shape).items()))
        self.action_space = _space(action_spec(s.palm_control))

    def _obs(self, observation: OrderedDict) -> OrderedDict:
        """The dm observation (each step's own dict) with its discrete entries as ints."""
        observation["phase"], observation["label"] = (int(observation["phase"]),
                                                      int(observation["label"]))
        return observation

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if self.env is None or (seed is not None and seed != self.settings.seed):
            if seed is not None:
                self.settings = dataclasses.replace(self.settings, seed=int(seed))
            self.env = make_from(self.settings)
        step = self.env.reset()
        return self._obs(step.observation), self.env.extras()

    def step(self, action):
        if self.env is None:
            raise SimulationError("reset() the environment before step()")
        step = self.env.step(action)
        # the truth and the outcome at the last step only: a vector env merges every step's
        # info in its main process, which cost more than a step of the physics
        return (self._obs(step.observation), float(step.reward or 0.0), step.last(), False,
                self.env.extras() if step.last() else {})


class NormalisedActions(gymnasium.ActionWrapper, gymnasium.utils.RecordConstructorArgs):
    """Actions in ``[-1, 1]`` (``float32``), mapped linearly onto the env's bounds."""

    def __init__(self, env: gymnasium.Env) -> None:
        gymnasium.utils.RecordConstructorArgs.__init__(self)
        gymnasium.ActionWrapper.__init__(self, env)
        self.low, self.high = env.action_space.low, env.action_space.high
        self.action_space = spaces.Box(-1.0, 1.0, env.action_space.shape, np.float32)

    def action(self, action):
        return self.low + (np.asarray(action, np.float64) + 1) * (self.high - self.low) / 2


class FlatObservations(FlattenObservation):
    """Gymnasium's `FlattenObservation` of the ``Dict`` space (the same space, the same
    values), its flattening done as slices of one new array rather than a concatenation of
    one flattened array per entry (`spaces.utils.flatten`), which cost more than a step."""

    def __init__(self, env: gymnasium.Env) -> None:
        super().__init__(env)
        self._boxes, self._onehots, size = [], [], 0
        for key, space in env.observation_space.spaces.items():
            if isinstance(space, spaces.Discrete):
                self._onehots.append((key, size - int(space.start)))
                size += int(space.n)
            else:
                width = int(np.prod(space.shape))
                self._boxes.append((key, slice(size, size + width)))
                size += width
        self._size, self._dtype = size, self.observation_space.dtype
        self.func = self._flatten

    def _flatten(self, observation) -> np.ndarray:
        out = np.zeros(self._size, self._dtype)
        for key, part in self._boxes:
            out[part] = np.ravel(observation[key])
        for key, start in self._onehots:
            out[start + int(observation[key])] = 1
        return out


def make_gym_env(render_mode: str | None = None, **kwargs) -> gymnasium.Env:
    """`GraspGymEnv`, wrapped as its ``normalised_actions`` and ``flat_observations`` say
    (the registered entry point of ``dfgrasp/Grasp-v0``)."""
    env: gymnasium.Env = GraspGymEnv(render_mode, **kwargs)
    if env.settings.normalised_actions:
        env = NormalisedActions(env)
    if env.unwrapped.settings.flat_observations:
        env = FlatObservations(env)
    return env
