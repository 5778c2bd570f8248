"""``rl-grip``: the perceived grasp, and a grip force a PPO policy controls from touch.

Perception gives the grasp and the box; the force is the learned controller's, decided every
50 ms from what the pads and fingers sense (`controller.GripPolicy`). The checkpoint is loaded
once per process and checked before a run starts (a missing or incompatible one is refused with
the command that rebuilds it).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dfgrasp.learned.grip.checkpoint import checkpoint_path, load_policy
from dfgrasp.learned.grip.controller import GripPolicy
from dfgrasp.methods.base import METHODS, Method, MethodContext, grasp_pose
from dfgrasp.types import GraspPlan, GripperSpec, Observation

_LOADED: dict[Path, tuple] = {}


def loaded():
    """The current checkpoint's (policy, payload), loaded once per process."""
    path = checkpoint_path()
    if path not in _LOADED:
        import torch  # deferred: torch loads with the first use, not with the registry

        torch.set_num_threads(1)
        _LOADED[path] = load_policy(path)
    return _LOADED[path]


def actor():
    """``features -> action`` of the loaded policy: its mean, clipped to ``[-1, 1]``."""
    import torch

    policy = loaded()[0]

    def act(x: np.ndarray) -> float:
        with torch.no_grad():
            mean = policy.get_distribution(torch.as_tensor(x[None])).distribution.mean
        return float(np.clip(mean[0, 0].item(), -1.0, 1.0))

    return act


def rl_grip(obs: Observation, ctx: MethodContext) -> GraspPlan:
    perception = ctx.perceive(obs)
    # The controller decides the force as it goes: the plan has none (NaN) of its own.
    return GraspPlan("rl-grip", float("nan"), grasp_pose(perception), None,
                     perception=perception)


def grip_policy(plan: GraspPlan, gripper: GripperSpec) -> GripPolicy:
    return GripPolicy(actor(), plan.perception.box)


METHODS.add("rl-grip", Method("rl-grip", rl_grip, False, None, policy=grip_policy,
                              ready=loaded,
                              description="grip force from a PPO policy trained on touch "
                                          "(bench train grip)"))
