"""The executed outcome of one episode, from its trace and the instance's ground truth.

Order matters: damage is judged first (a crushed item that then fell is a crush), then
holding. The peak force is the largest pad force at any physics step while the item was held.
"""

from __future__ import annotations

from dataclasses import dataclass

from dfgrasp.records import EpisodeScore, ExecutionTrace, Outcome
from dfgrasp.types import ProduceInstance


@dataclass(frozen=True)
class DamageLimits:
    """Deformation limits of a deformable item (None for rigid episodes)."""

    indentation_m: float
    strain: float


def score_episode(trace: ExecutionTrace, inst: ProduceInstance, planned_force_n: float,
                  slip_tolerance_m: float, limits: DamageLimits | None = None) -> EpisodeScore:
    window = in_safe_window(planned_force_n, inst)
    if trace.error is not None:
        return EpisodeScore(Outcome.ERROR, trace.error, window)
    if trace.approach_blocked:
        return EpisodeScore(Outcome.NO_GRASP, "a pad struck the item on the way down: the "
                            "opening does not clear what lies above the grasp height", window)
    if not trace.contact:
        return EpisodeScore(Outcome.NO_GRASP, "the pads never both touched the item", window)
    by_force = trace.peak_force_n > inst.crush_force_n
    by_deformation = False
    reasons = []
    if by_force:
        reasons.append(f"peak pad force {trace.peak_force_n:.2f} N > crush force "
                       f"{inst.crush_force_n:.2f} N")
    if limits is not None and trace.deformation is not None:
        dfm = trace.deformation
        if dfm.peak_indentation_m > limits.indentation_m:
            by_deformation = True
            reasons.append(f"indentation {dfm.peak_indentation_m * 1000:.2f} mm > "
                           f"{limits.indentation_m * 1000:.2f} mm")
        if dfm.peak_strain > limits.strain:
            by_deformation = True
            reasons.append(f"strain {dfm.peak_strain:.3f} > {limits.strain:.3f}")
    if by_force or by_deformation:
        return EpisodeScore(Outcome.CRUSH, "; ".join(reasons), window, by_force, by_deformation)
    if trace.dropped:
        return EpisodeScore(Outcome.SLIP, "dropped", window)
    if trace.slip_m > slip_tolerance_m:
        return EpisodeScore(Outcome.SLIP, f"slipped {trace.slip_m * 1000:.1f} mm > "
                            f"{slip_tolerance_m * 1000:.1f} mm relative to the pads", window)
    return EpisodeScore(Outcome.SUCCESS, "held through lift, hold and shake", window)


def in_safe_window(force_n: float | None, inst: ProduceInstance) -> bool | None:
    """F_min <= F <= F_crush; None when the reference force is unknown."""
    if force_n is None or inst.ref_force_n is None:
        return None
    return inst.ref_force_n <= force_n <= inst.crush_force_n
