"""What an episode produced: the simulator's trace, its score and the result row (the last
stages of the data flow that ``dfgrasp.types`` describes)."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np

from dfgrasp.errors import ModelUnreachableError
from dfgrasp.types import LLMCall

# --------------------------------------------------------------------------- execution


@dataclass(frozen=True)
class DeformationRecord:
    """Deformable produce only: the worst deformation seen during the episode."""

    peak_indentation_m: float  # after removing the best rigid motion
    peak_strain: float  # peak compressive strain at the contact
    resolution: int


@dataclass(frozen=True)
class ExecutionTrace:
    """What happened in the simulator. Series are sampled at control steps; peaks use every step."""

    time_s: np.ndarray  # (T,)
    pad_force_n: np.ndarray  # (T, 2) touch sensor of each pad
    command_n: np.ndarray  # (T,) commanded finger force
    object_pos_m: np.ndarray  # (T, 3)
    object_quat_wxyz: np.ndarray  # (T, 4)
    palm_pos_m: np.ndarray  # (T, 3) grasp-centre site
    finger_travel_m: np.ndarray  # (T, 2) left and right finger travel from fully open
    palm_yaw_rad: float  # the palm's yaw during the episode (fingers travel along its y axis)
    phases: tuple[tuple[str, float], ...]  # (phase name, start time)
    peak_force_n: float  # largest pad force over every physics step before the release
    peak_force_closing_n: float  # the same, before the lift starts (ramp overshoot)
    contact: bool  # both pads touched the object
    approach_blocked: bool  # a pad struck something on the way down (the descent stopped)
    lift_height_m: float  # object rise at the end of the hold
    slip_m: float  # largest object motion relative to the pads once grasped
    dropped: bool
    final_force_n: float  # the command at the end (adaptive methods raise it)
    force_steps: int = 0
    deformation: DeformationRecord | None = None
    error: str | None = None
    steps: int = 0
    wall_s: float = 0.0


# --------------------------------------------------------------------------- scoring


class Outcome(str, enum.Enum):
    SUCCESS = "success"
    SLIP = "slip"
    CRUSH = "crush"
    NO_GRASP = "no_grasp"
    ERROR = "error"


@dataclass(frozen=True)
class EpisodeScore:
    outcome: Outcome
    reason: str
    in_safe_window: bool | None  # F_min <= planned force <= F_crush
    crushed_by_force: bool = False
    crushed_by_deformation: bool = False


@dataclass(frozen=True)
class EpisodeResult:
    """One row of ``episodes.jsonl``. Flat, JSON-serialisable, versioned by the results schema."""

    key: str
    instance: str
    produce: str
    category: str
    model: str
    method: str
    force_law: str | None
    seed: int
    repeat: int
    split: str  # "calibration" or "test"
    deformable: bool
    outcome: str
    reason: str
    true_volume_m3: float
    true_mass_kg: float
    true_density_kg_m3: float
    true_friction: float
    ref_force_n: float | None
    crush_force_n: float
    est_volume_m3: float | None = None
    est_mass_kg: float | None = None
    est_mass_std_kg: float | None = None  # across reasoning samples
    est_density_kg_m3: float | None = None
    est_friction: float | None = None
    correction_factor: float | None = None
    predicted_force_n: float | None = None
    executed_force_n: float | None = None
    in_safe_window: bool | None = None
    peak_force_n: float | None = None
    slip_m: float | None = None
    lift_height_m: float | None = None
    peak_indentation_m: float | None = None
    peak_strain: float | None = None
    indentation_limit_m: float | None = None  # deformable runs: the item's damage limits
    strain_limit: float | None = None
    crushed_by_force: bool | None = None
    crushed_by_deformation: bool | None = None
    volumes: dict[str, float] = field(default_factory=dict)
    timings_s: dict[str, float] = field(default_factory=dict)
    input_tokens: int = 0
    output_tokens: int = 0
    cost_usd: float = 0.0
    llm_calls: int = 0
    error: str | None = None
    calls: tuple[LLMCall, ...] = ()  # the exact messages and replies; kept in llm_calls.jsonl
    source: str = "generated"  # the instance's: "generated" or "imported" (a scan)

    @property
    def model_unreachable(self) -> bool:
        """The episode ended because its model was unreachable (no answer came): a resume
        runs it again."""
        return self.outcome == Outcome.ERROR.value and self.reason.startswith(
            ModelUnreachableError.__name__)
