"""Gymnasium adapter of the grasp environment: ``gymnasium.make("dfgrasp/Grasp-v0", ...)``.

The keyword arguments are `dfgrasp.env.make`'s (`dfgrasp.env.settings.EnvSettings`), checked
when the env is made: an unknown produce, key or value is refused there, not at ``reset``.
Spaces follow the dm_env specs: a ``Box`` per float observation and for the action,
``Discrete`` for the phase and the label. ``reset(seed=s)`` with a new seed places the item
anew (``make(..., seed=s)``); the same seed gives the same episode. ``info`` carries the ground truth and the outcome (`GraspEnvironment.extras`), never
the observation.
"""

from __future__ import annotations

import dataclasses
from collections import OrderedDict

import gymnasium
import numpy as np
from gymnasium import spaces

from dfgrasp.env.environment import action_spec, observation_spec
from dfgrasp.env.settings import EnvSettings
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
    metadata = {"render_modes": []}

    def __init__(self, **kwargs) -> None:
        self.settings = s = EnvSettings(**kwargs)  # bad arguments are refused here, at make
        # The scene is built at the first reset, not here: a vector env makes one of these in
        # its own process for the spaces, then forks its workers, and a process that has
        # rendered (EGL) or run perception (OpenMP) before forking hangs its children.
        self.env = None
        shape = (s.height, s.width) if s.frames else None
        self.observation_space = spaces.Dict(OrderedDict(
            (name, _space(spec)) for name, spec in observation_spec(s.perceived, shape).items()))
        self.action_space = _space(action_spec(s.palm_control))

    def _obs(self, observation) -> OrderedDict:
        return OrderedDict((k, int(v) if np.ndim(v) == 0 else v) for k, v in observation.items())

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
        return (self._obs(step.observation), float(step.reward or 0.0), step.last(), False,
                self.env.extras())
