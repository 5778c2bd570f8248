"""What the learned grip controller sees and does, at training and in the benchmark alike.

Every ``DECISION_STEPS`` control steps (50 ms) the policy reads `features`: the pad forces,
the finger gap and velocities, the tactile slip speed, the phase (one-hot), the perceived box
(its edges and volume, from perception) and its own last command. Nothing else: no label, no
mass, friction, F_min or crush force. Its action ``a`` in ``[-1, 1]`` is a grip force on a log
scale from ``FORCE_RANGE_N[0]`` to ``FORCE_RANGE_N[1]`` (`force_of`), held until the next
decision; while the item is held (lift, hold, shake) the grip only tightens (`command`): a
loosening there is what drops an item, and per-decision exploration noise loosened it every few
steps (the first training, without this, held only the items of F_min under 0.4 N).
`GripPolicy` runs a trained actor as a policy of the environment, so an episode of the
benchmark is, step for step, an episode of training (`dfgrasp.learned.grip.env`, which holds
each action with ``GraspEnvironment.repeat``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np

from dfgrasp.env.policies import HOLDING_PHASES
from dfgrasp.sim.episode import PHASES
from dfgrasp.types import OrientedBox

DECISION_STEPS = 5  # control steps of 10 ms a decision is held
FORCE_RANGE_N = (0.02, 40.0)  # the action's log-scale range; the lightest F_min is ~0.02 N
INITIAL_ACTION = -1.0  # the "last command" of an episode's first decision, on the action scale
FORCE_FLOOR_N = 0.01  # log scales of zero readings
SLIP_FLOOR_M_S = 1e-3
FEATURES = ("log10 pad force left N", "log10 pad force right N", "finger gap dm",
            "finger velocity left dm/s", "finger velocity right dm/s", "log10 slip speed m/s",
            *(f"phase {p}" for p in PHASES), "box edge shortest dm", "box edge middle dm",
            "box edge longest dm", "log10 box volume m^3 + 4", "last command (action scale)")
N_FEATURES = len(FEATURES)


def force_of(action: float) -> float:
    """The grip force (N) of an action in ``[-1, 1]`` (clipped), on a log scale."""
    low, high = FORCE_RANGE_N
    share = (min(max(float(action), -1.0), 1.0) + 1.0) / 2.0
    return float(low * (high / low) ** share)


def action_of(force_n: float) -> float:
    """The action whose force is ``force_n`` (`force_of`'s inverse)."""
    low, high = FORCE_RANGE_N
    return float(2.0 * np.log(force_n / low) / np.log(high / low) - 1.0)


def command(action: float, last_force_n: float, phase: int) -> float:
    """The force of ``action`` at a decision made in ``phase``: never below the last one while
    the item is held."""
    force = force_of(action)
    return max(force, last_force_n) if phase in HOLDING_PHASES else force


def features(obs: Mapping[str, np.ndarray], box: OrientedBox, last_force_n: float) -> np.ndarray:
    """The policy's input (``float32``, ``N_FEATURES``) from one observation of the
    environment, the perceived box and the policy's last command."""
    out = np.empty(N_FEATURES, dtype=np.float32)
    out[0:2] = np.log10(obs["pad_force"] + FORCE_FLOOR_N)
    out[2] = 10.0 * obs["finger_gap"][0]
    out[3:5] = 10.0 * obs["finger_velocity"]
    out[5] = np.log10(obs["slip_speed"][0] + SLIP_FLOOR_M_S)
    phases = np.zeros(len(PHASES), dtype=np.float32)
    phases[int(obs["phase"])] = 1.0
    out[6:6 + len(PHASES)] = phases
    k = 6 + len(PHASES)
    out[k:k + 3] = 10.0 * np.sort(np.asarray(box.extents_m, dtype=np.float64))
    out[k + 3] = np.log10(box.volume_m3) + 4.0
    out[k + 4] = action_of(last_force_n)
    return out


class GripPolicy:
    """A trained actor (``features -> action``) as a policy of the environment: it decides at
    an episode's first step and every ``DECISION_STEPS`` after, and holds its force between."""

    open_loop = False

    def __init__(self, act: Callable[[np.ndarray], float], box: OrientedBox) -> None:
        self.act, self.box = act, box
        self.calls, self.force = 0, force_of(INITIAL_ACTION)

    def __call__(self, observation) -> np.ndarray:
        if self.calls % DECISION_STEPS == 0:
            action = float(self.act(features(observation, self.box, self.force)))
            self.force = command(action, self.force, int(observation["phase"]))
        self.calls += 1
        return np.array([self.force])
