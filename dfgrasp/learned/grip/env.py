"""The training environment of the grip controller: episodes over training instances.

`GripTrainEnv` is a Gymnasium env for stable-baselines3. Each ``reset`` picks one of its
instances (``np_random``, so seeded by the learner) and restores that instance's settled
scene; its grasp environment (`dfgrasp.env.make_from`: placed with the instance's seed, rendered
and perceived once) is made the first time the instance is drawn and kept. A ``step`` is one decision of the
controller: its force held for ``DECISION_STEPS`` control steps in one
``GraspEnvironment.repeat`` (`controller.command`: it only tightens while the item is held).
Observations are `controller.features`; the ground truth is read
only for the reward (and ``info``), never observed:

- ``+HOLD_REWARD`` for each decision that ends in lift, hold or shake (held, not dropped);
- ``-(slip growth) / slip tolerance``, the slip counted up to the tolerance;
- ``-(peak force growth) / crush force``;
- at the end, ``OUTCOME_REWARD`` of the outcome (``+1`` success, ``-2`` crush, ``0`` else).

Instances are generated ones from ``TRAINING_SEED_BASE`` on only: the suites score seeds below
it, and an instance of theirs is refused.
"""

from __future__ import annotations

import logging

import gymnasium
import numpy as np
from gymnasium import spaces

from dfgrasp.env.instances import InstanceRef
from dfgrasp.env.policies import HOLDING_PHASES
from dfgrasp.env.settings import EnvSettings
from dfgrasp.env.setup import make_from
from dfgrasp.errors import ConfigError, DfgraspError
from dfgrasp.learned.grip.controller import (DECISION_STEPS, INITIAL_ACTION, N_FEATURES,
                                             command, features, force_of)
from dfgrasp.produce.generate import TRAINING_SEED_BASE
from dfgrasp.records import Outcome
from dfgrasp.types import ExecutionConfig

log = logging.getLogger(__name__)
HOLD_REWARD = 0.01
OUTCOME_REWARD = {Outcome.SUCCESS: 1.0, Outcome.CRUSH: -2.0}


def training_instances(refs: list[InstanceRef]) -> list[InstanceRef]:
    """``refs``, refused unless every one is a generated instance of a training seed."""
    clash = sorted(r.name for r in refs if r.seed is None or r.seed < TRAINING_SEED_BASE)
    if clash:
        raise ConfigError(f"the grip controller trains on generated instances of seed >= "
                          f"{TRAINING_SEED_BASE} only (the suites score the seeds below); "
                          f"refused: {', '.join(clash)}")
    return list(refs)


class GripTrainEnv(gymnasium.Env):
    metadata = {"render_modes": []}

    def __init__(self, instances: list[InstanceRef], root=None,
                 cfg: ExecutionConfig | None = None) -> None:
        if not instances:
            raise ConfigError("the grip controller needs at least one training instance")
        self.instances = training_instances(instances)
        self.root, self.cfg = root, cfg or ExecutionConfig()
        self.observation_space = spaces.Box(-np.inf, np.inf, (N_FEATURES,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self._envs: dict[int, object] = {}  # instance index -> its grasp environment
        self._unusable: set[int] = set()
        self.env = None

    def _environment(self, k: int):
        if k not in self._envs:
            ref = self.instances[k]  # placed with its own seed
            s = EnvSettings(produce=ref.produce, instance=ref.seed, seed=ref.seed,
                            root=self.root, cfg=self.cfg, record=False)
            try:
                self._envs[k] = make_from(s)
            except DfgraspError as exc:  # e.g. perception found no grasp there
                log.warning("%s: left out of training: %s", ref.name, exc)
                self._unusable.add(k)
                return None
        return self._envs[k]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        while True:
            if len(self._unusable) == len(self.instances):
                raise ConfigError("no training instance could be made (see the log)")
            k = int(self.np_random.integers(len(self.instances)))
            if k not in self._unusable and (env := self._environment(k)) is not None:
                break
        self.env, self.index = env, k
        self.force, self.slip, self.peak = force_of(INITIAL_ACTION), 0.0, 0.0
        step = env.reset()
        self.phase = int(step.observation["phase"])
        return self._features(step.observation), {"instance": self.instances[k].name}

    def _features(self, observation) -> np.ndarray:
        return features(observation, self.env.setup.perception.box, self.force)

    def step(self, action):
        self.force = command(float(np.asarray(action, dtype=np.float64).reshape(-1)[0]),
                             self.force, self.phase)
        env = self.env
        step = env.repeat(np.array([self.force]), DECISION_STEPS)
        self.phase = int(step.observation["phase"])
        ep, truth = env.episode, env.setup.truth
        tolerance = self.cfg.slip_tolerance_m
        slip = min(ep.slip_track.slip_m, tolerance)
        reward = (-(slip - self.slip) / tolerance - (ep.peak - self.peak) / truth.crush_force_n
                  + HOLD_REWARD * (int(step.observation["phase"]) in HOLDING_PHASES))
        self.slip, self.peak = slip, ep.peak
        info = {}
        if step.last():
            outcome = env.score.outcome
            reward += OUTCOME_REWARD.get(outcome, 0.0)
            info = {"outcome": outcome.value, "instance": self.instances[self.index].name,
                    "peak_over_crush": ep.peak / truth.crush_force_n}
        return self._features(step.observation), float(reward), step.last(), False, info
