"""The grip controller's checkpoint: the PPO policy's weights, what it was made for, and how.

A small torch file (``weights_only``): the policy's state and architecture, the input it was
trained on (`input_spec`: the features, the decision interval, the force scale), the command,
seed and steps that made it, the versions, its training metrics and learning curve. A missing
checkpoint, or one made for other inputs or of another format, is refused with the command that
rebuilds it. Loading it needs stable-baselines3 (the ``rl`` extra): the policy is SB3's own
``ActorCriticPolicy``, rebuilt and filled with the stored weights.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from dfgrasp.errors import ConfigError
from dfgrasp.learned.grip.controller import (DECISION_STEPS, FEATURES, FORCE_RANGE_N,
                                             INITIAL_ACTION)
from dfgrasp.sim.episode import CONTROL_TIMESTEP_S

CHECKPOINT_FORMAT = 1
PACKAGED = Path(__file__).parent.parent / "data" / "grip.pt"
ENV = "DFGRASP_GRIP_CHECKPOINT"
REBUILD = "bench train grip"  # the packaged checkpoint's settings are the command's defaults


def checkpoint_path() -> Path:
    """``$DFGRASP_GRIP_CHECKPOINT`` or the checkpoint shipped in the package."""
    env = os.environ.get(ENV)
    return Path(env) if env else PACKAGED


def input_spec() -> dict[str, Any]:
    """What the code feeds the policy and how it reads its action."""
    return {"features": list(FEATURES), "decision_steps": DECISION_STEPS,
            "control_timestep_s": CONTROL_TIMESTEP_S, "force_range_n": list(FORCE_RANGE_N),
            "initial_action": INITIAL_ACTION}


def refuse(path: Path, why: str) -> ConfigError:
    return ConfigError(f"grip controller checkpoint {path} {why}; rebuild it with `{REBUILD}` "
                       f"(pip install -e '.[rl]' first; or point ${ENV} at one that fits)")


def sb3():
    """stable-baselines3, or a ConfigError saying how to install it."""
    try:
        import stable_baselines3
    except ImportError:
        raise ConfigError("the grip controller (rl-grip, bench train grip) needs "
                          "stable-baselines3: pip install -e '.[rl]'") from None
    return stable_baselines3


def policy_kwargs(net: list[int], log_std_init: float) -> dict[str, Any]:
    """The ``policy_kwargs`` of PPO's ``MlpPolicy`` for this architecture."""
    import torch

    return {"net_arch": {"pi": list(net), "vf": list(net)}, "activation_fn": torch.nn.Tanh,
            "log_std_init": log_std_init}


def save_checkpoint(path: Path, policy, net: list[int], log_std_init: float,
                    payload: dict[str, Any]) -> Path:
    import torch

    path.parent.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().clone() for k, v in policy.state_dict().items()}
    torch.save({"format": CHECKPOINT_FORMAT, "torch": str(torch.__version__),
                "input": input_spec(), "policy": {"net": list(net), "log_std_init": log_std_init,
                                                  "state": state}, **payload}, path)
    return path


def load_policy(path: Path | None = None):
    """(the SB3 policy in eval mode, the checkpoint's payload)."""
    import numpy as np
    from gymnasium import spaces

    # deferred: the volume checkpoint's module imports perception's open3d, which reading
    # the methods (this module's registration) must not load
    from dfgrasp.learned.checkpoint import read_checked

    path = checkpoint_path() if path is None else Path(path)
    payload = read_checked(path, CHECKPOINT_FORMAT, input_spec(), refuse)
    sb3()
    from stable_baselines3.common.policies import ActorCriticPolicy

    spec = payload["policy"]
    policy = ActorCriticPolicy(
        spaces.Box(-np.inf, np.inf, (len(FEATURES),), np.float32),
        spaces.Box(-1.0, 1.0, (1,), np.float32), lambda _: 0.0,
        **policy_kwargs(spec["net"], spec["log_std_init"]))
    try:
        policy.load_state_dict(spec["state"])
    except RuntimeError as exc:
        raise refuse(path, f"does not fit the policy: {exc}") from None
    policy.set_training_mode(False)
    return policy, payload
