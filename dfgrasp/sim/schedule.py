"""The grasp episode's timing and paths: how many physics steps each phase of
`dfgrasp.sim.episode` lasts, and the palm's and fingers' commands along them."""

from __future__ import annotations

import numpy as np

from dfgrasp.sim.gripper import FINGER_DAMPING, PAD_FACE_OPEN_M
from dfgrasp.types import ExecutionConfig

APPROACH_S = 0.25
CLOSE_TIMEOUT_S = 2.5
RELEASE_S = 0.3
FINGER_KP = 200.0  # finger position servo during approach; with the damping, zeta ~ 0.9
FINGER_SERVO_LIMIT_N = 20.0
# A guarded close pushes gently so the pads arrive slowly: under a constant force the fingers
# move at force / damping. 0.125 N caps that at 25 mm/s (a 2 N close on a strawberry at 0.12 m/s
# overshot by 12%); the 4 mm pre-grasp gap then closes in 0.16 s.
MAX_CLOSE_FORCE_N = 0.125
MIN_CLOSE_FORCE_N = 0.02


def phase_steps(phase: str, cfg: ExecutionConfig, dt: float) -> int:
    """Physics steps of ``phase`` (the close's: its timeout) at timestep ``dt``."""
    if phase == "ramp":
        return max(1, int(round(cfg.ramp_s / dt)))
    if phase == "shake":
        return int(round(cfg.shake_cycles / cfg.shake_hz / dt))
    seconds = {"approach": APPROACH_S, "close": CLOSE_TIMEOUT_S, "settle": cfg.settle_s,
               "lift": cfg.lift_s, "hold": cfg.hold_s, "release": RELEASE_S}[phase]
    return int(round(seconds / dt))


def min_jerk(s: np.ndarray | float) -> np.ndarray | float:
    """0..1 -> 0..1 with zero velocity and acceleration at both ends."""
    s = np.clip(s, 0.0, 1.0)
    return s * s * s * (10 - 15 * s + 6 * s * s)


def finger_travel_for(opening_m: float) -> float:
    """Joint travel of each finger that leaves ``opening_m`` between the pad faces."""
    return float(np.clip(PAD_FACE_OPEN_M - opening_m / 2, 0.0, PAD_FACE_OPEN_M))


def finger_servo(travel_m: float, q_m: float, v_m_s: float) -> float:
    """The approach's finger command that holds a finger at ``travel_m``."""
    return min(max(FINGER_KP * (travel_m - q_m) - FINGER_DAMPING * v_m_s,
                   -FINGER_SERVO_LIMIT_N), FINGER_SERVO_LIMIT_N)


def gentle_close_force(cfg: ExecutionConfig, command_n: float) -> float:
    """The guarded close's finger force before the pads touch, for a grip of ``command_n``."""
    return float(np.clip(cfg.close_force_fraction * command_n, MIN_CLOSE_FORCE_N,
                         MAX_CLOSE_FORCE_N))


def palm_path(start: np.ndarray, end: np.ndarray, index: int, k: int, n: int) -> np.ndarray:
    """(k, 3) palm targets at steps ``index + 1 .. index + k`` of an n-step minimum-jerk move."""
    s = min_jerk((index + 1 + np.arange(k)) / n)
    return start + (end - start) * s[:, None]


def shake_offsets(cfg: ExecutionConfig, index: int, k: int, dt: float) -> np.ndarray:
    """(k,) palm offsets across the pinch axis at steps ``index + 1 .. index + k`` of the
    shake: ``shake_cycles`` cycles at ``shake_hz`` under a smooth start and stop."""
    period = cfg.shake_cycles / cfg.shake_hz
    t = (index + 1 + np.arange(k)) * dt
    envelope = np.sin(np.pi * t / period) ** 2
    return cfg.shake_amplitude_m * envelope * np.sin(2 * np.pi * cfg.shake_hz * t)
