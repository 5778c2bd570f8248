"""The grasp env's own vector env: ``gymnasium.make_vec("dfgrasp/Grasp-v0", num_envs=N, ...)``.

Gymnasium's ``AsyncVectorEnv`` (``vectorization_mode="async"``) steps N envs in N worker
processes and waits for them in its own: N envs on N cores are N + 1 processes, and each step
pays, one after the other, the main process's own work (sending the actions, receiving and
merging the results, copying the observations) and the wake-ups of the workers and of the main
process. `GraspVectorEnv`, the registered ``vector_entry_point`` (what `make_vec` makes when no
mode is named), steps env 0 in the calling process while the others step in Gymnasium's
``AsyncVectorEnv`` (observations through shared memory, not copied there): N processes on N
cores, the workers' wake-up hidden under env 0's step. The episodes are the envs' own, and the
vector's conventions are Gymnasium's: ``reset(seed=s)`` seeds env i with ``s + i``, an env
that ended resets itself at its next step (``AutoresetMode.NEXT_STEP``), ``info`` holds each
env's entries with their ``_key`` masks, and each step's observations are new arrays.

The keyword arguments are the env's (`dfgrasp.env.settings.GymSettings`), and ``context``: the
``multiprocessing`` start method of the workers (``"spawn"`` in a process that has rendered: a
forked EGL context hangs).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import partial

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AsyncVectorEnv, AutoresetMode
from gymnasium.vector.utils import batch_space

from dfgrasp.env.gym import make_gym_env
from dfgrasp.errors import ConfigError


def _joined(space: spaces.Space, first, rest):
    """A batch of ``space``'s values: ``first`` (one env's) then ``rest`` (a batch of them)."""
    if isinstance(space, spaces.Dict):
        return {key: _joined(sub, first[key], rest[key]) for key, sub in space.spaces.items()}
    out = np.empty((1 + len(rest), *space.shape), space.dtype)
    out[0] = first
    if len(rest):
        out[1:] = rest
    return out


class GraspVectorEnv(gymnasium.vector.VectorEnv):
    """Env 0 here, envs 1 .. N-1 in Gymnasium's ``AsyncVectorEnv`` (see the module)."""

    def __init__(self, env_fns: Sequence[Callable[[], gymnasium.Env]],
                 context: str | None = None) -> None:
        self.num_envs = len(env_fns)
        self.local = env_fns[0]()
        self.single_observation_space = self.local.observation_space
        self.single_action_space = self.local.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}
        self.remote = AsyncVectorEnv(env_fns[1:], shared_memory=True, copy=False,
                                     context=context) if len(env_fns) > 1 else None
        self._ended = False  # env 0 ended its episode at its last step: the next one resets it

    def reset(self, *, seed: int | Sequence[int | None] | None = None,
              options: dict | None = None):
        seeds = ([None] * self.num_envs if seed is None else
                 [seed + i for i in range(self.num_envs)] if isinstance(seed, int) else list(seed))
        if len(seeds) != self.num_envs:
            raise ConfigError(f"reset(seed=...): {len(seeds)} seeds for {self.num_envs} envs; "
                              "give one per env, one int (env i gets seed + i) or None")
        if self.remote is not None:
            self.remote.reset_async(seed=seeds[1:], options=options)
        obs, info = self.local.reset(seed=seeds[0], options=options)
        self._ended = False
        if self.remote is None:
            return _joined(self.single_observation_space, obs, []), self._infos(info, {})
        rest, infos = self.remote.reset_wait()
        return _joined(self.single_observation_space, obs, rest), self._infos(info, infos)

    def step(self, actions):
        actions = np.asarray(actions)
        if self.remote is not None:
            self.remote.step_async(actions[1:])
        if self._ended:  # Gymnasium's next-step autoreset
            (obs, info), reward, terminated, truncated = self.local.reset(), 0.0, False, False
        else:
            obs, reward, terminated, truncated, info = self.local.step(actions[0])
        self._ended = bool(terminated or truncated)
        if self.remote is None:
            rest, rewards, terms, truncs, infos = [], [], [], [], {}
        else:
            rest, rewards, terms, truncs, infos = self.remote.step_wait()
        return (_joined(self.single_observation_space, obs, rest),
                np.array([reward, *rewards], dtype=np.float64),
                np.array([terminated, *terms], dtype=np.bool_),
                np.array([truncated, *truncs], dtype=np.bool_), self._infos(info, infos))

    def _infos(self, first: dict, rest: dict) -> dict:
        """Env 0's info and the workers' (batched by ``AsyncVectorEnv``) as one batch."""
        infos = self._add_info({}, first, 0)
        keys = [key for key in rest if not key.startswith("_")]
        for i in range(self.num_envs - 1):
            if keys:
                infos = self._add_info(infos, {key: rest[key][i] for key in keys
                                               if rest[f"_{key}"][i]}, i + 1)
        return infos

    def close_extras(self, **kwargs) -> None:
        self.local.close()
        if self.remote is not None:
            self.remote.close()


def make_vector_env(num_envs: int = 1, context: str | None = None, **kwargs) -> GraspVectorEnv:
    """`GraspVectorEnv` of ``num_envs`` envs made with these keyword arguments (the
    registered ``vector_entry_point`` of ``dfgrasp/Grasp-v0``)."""
    if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
        raise ConfigError(f"num_envs must be a whole number >= 1, got {num_envs!r}")
    return GraspVectorEnv([partial(make_gym_env, **kwargs)] * num_envs, context=context)
