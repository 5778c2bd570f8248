"""Policies over the grasp environment: observation -> grip-force command.

A policy is any callable ``policy(observation) -> action`` for one episode. Every method in
`dfgrasp.methods.METHODS` becomes one through `plan_policy`: a plan's force is held
(`HoldForce`), and a plan with an adaptive reaction (DeliGrasp) steps its force up when the
pads feel slip (`SlipStepForce`, from the observation's ``slip_speed`` only). The oracle's
plan was made with the truth, outside the observation; its policy only holds that force.

A policy whose action never depends on the observation may say so with ``open_loop = True``
(`HoldForce` does): `run_policy` then asks it once and holds its action to the episode's end in
one `GraspEnvironment.repeat`, the same episode as stepping it, without the per-step overhead.

A user policy for ``bench run --policy MODULE:FUNCTION`` (or ``path/to/file.py:FUNCTION``) is a
factory ``make_policy(label, perception) -> policy`` called once per episode with the task's
produce label and what perception saw (`dfgrasp.types.Perception`).
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import ClassVar
from pathlib import Path

import numpy as np

from dfgrasp.errors import ConfigError
from dfgrasp.sim.episode import HOLDING, PHASES
from dfgrasp.types import AdaptiveForce, GraspPlan, GripperSpec

Policy = Callable[[Mapping[str, np.ndarray]], np.ndarray | float]
PolicyFactory = Callable[..., Policy]
HOLDING_PHASES = frozenset(PHASES.index(p) for p in HOLDING)
ADAPT_COOLDOWN_S = 0.1  # DeliGrasp steps the force at most this often
_TIME_TOLERANCE_S = 1e-6  # elapsed times are sums of 2 ms steps: compare with a margin


@dataclass
class HoldForce:
    """One force for the whole episode."""

    force_n: float
    open_loop: ClassVar[bool] = True

    def __call__(self, observation) -> np.ndarray:
        return np.array([self.force_n])


@dataclass
class SlipStepForce:
    """DeliGrasp's adaptive grip: while holding, each felt slip (pad-relative speed over
    ``slip_speed_m_s``) adds ``step_n``, at most every ``cooldown_s``, up to ``max_force_n``."""

    force_n: float
    step_n: float
    max_force_n: float
    slip_speed_m_s: float
    cooldown_s: float = ADAPT_COOLDOWN_S
    _last: float = field(default=-np.inf, repr=False)

    @classmethod
    def of(cls, force_n: float, adaptive: AdaptiveForce) -> SlipStepForce:
        return cls(force_n, adaptive.step_n, adaptive.max_force_n, adaptive.slip_speed_m_s)

    def __call__(self, observation) -> np.ndarray:
        t = float(observation["time"][0])
        if (int(observation["phase"]) in HOLDING_PHASES
                and observation["slip_speed"][0] > self.slip_speed_m_s
                and self.force_n < self.max_force_n
                and t - self._last >= self.cooldown_s - _TIME_TOLERANCE_S):
            self.force_n = min(self.force_n + self.step_n, self.max_force_n)
            self._last = t
        return np.array([self.force_n])


def plan_policy(plan: GraspPlan, gripper: GripperSpec) -> Policy:
    """The policy of any method's plan: its force (within the gripper's limit), held or
    stepped up on slip."""
    force = min(plan.force_n, gripper.max_force_n)
    if plan.adaptive is not None:
        return SlipStepForce.of(force, plan.adaptive)
    return HoldForce(force)


def load_policy_factory(path: str) -> PolicyFactory:
    """``package.module:function`` or ``path/to/file.py:function``, imported and checked."""
    module_name, sep, attr = path.rpartition(":")
    if not sep or not module_name or not attr:
        raise ConfigError(f"a policy is MODULE:FUNCTION or path/to/file.py:FUNCTION, got "
                          f"{path!r}")
    try:
        if module_name.endswith(".py"):
            file = Path(module_name)
            if not file.is_file():
                raise ConfigError(f"policy file {file} does not exist")
            spec = importlib.util.spec_from_file_location(f"dfgrasp_policy_{file.stem}", file)
            module = importlib.util.module_from_spec(spec)
            sys.modules[spec.name] = module
            spec.loader.exec_module(module)
        else:
            module = importlib.import_module(module_name)
    except ConfigError:
        raise
    except Exception as exc:
        raise ConfigError(f"policy module {module_name!r} does not import: "
                          f"{type(exc).__name__}: {exc} (is it on PYTHONPATH?)") from None
    factory = getattr(module, attr, None)
    if not callable(factory):
        known = ", ".join(n for n in dir(module) if not n.startswith("_")
                          and callable(getattr(module, n)))
        raise ConfigError(f"{module_name!r} has no callable {attr!r}; callables there: "
                          f"{known or 'none'}")
    return factory
