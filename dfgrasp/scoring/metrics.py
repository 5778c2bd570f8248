"""Metrics over many episodes: the paper's (eq. 5-9, calibration) and the executed outcomes.

- mass MAPE and STD of the absolute percentage errors (eq. 5, 6);
- force hit rate within the asymmetric tolerance [(1 - d-) F_ref, (1 + d+) F_ref] (eq. 7-9);
- a multiplicative calibration factor per group, fitted on the calibration split (geometric
  mean of F_ref / F_pred, the least-squares fit in log space) and applied to the test split;
- executed outcome rates and the safe-window rate F_min <= F <= F_crush;
- volume error of each perception estimator against the true volume.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from dfgrasp.records import EpisodeResult, Outcome

MIN_DENOMINATOR_KG = 5e-4  # the paper floors MAPE denominators; the lightest item is ~1 g


def ape(pred: np.ndarray, true: np.ndarray, floor: float = 0.0) -> np.ndarray:
    """Absolute percentage errors, in percent."""
    pred, true = np.asarray(pred, float), np.asarray(true, float)
    return np.abs(pred - true) / np.maximum(np.abs(true), floor) * 100.0


def std(values: np.ndarray) -> float:
    """Sample standard deviation (eq. 6); NaN below two values."""
    values = np.asarray(values, float)
    return float(np.std(values, ddof=1)) if values.size > 1 else float("nan")


def is_hit(pred: float, ref: float, lower: float, upper: float) -> bool:
    return (1 - lower) * ref <= pred <= (1 + upper) * ref


def calibration_factor(pred: np.ndarray, ref: np.ndarray) -> float:
    """s minimising sum (log(s F_pred) - log F_ref)^2; 1.0 without data."""
    pred, ref = np.asarray(pred, float), np.asarray(ref, float)
    ok = (pred > 0) & (ref > 0)
    if not ok.any():
        return 1.0
    return float(np.exp(np.mean(np.log(ref[ok] / pred[ok]))))


Key = tuple[str, ...]


def group(rows: Iterable[EpisodeResult], key: Callable[[EpisodeResult], Key],
          with_all: bool = True) -> dict[Key, list[EpisodeResult]]:
    """Rows by key; with ``with_all`` also by the key with its last part set to "all"."""
    out: dict[Key, list[EpisodeResult]] = defaultdict(list)
    for row in rows:
        k = key(row)
        out[k].append(row)
        if with_all:
            out[(*k[:-1], "all")].append(row)
    return dict(out)


@dataclass(frozen=True)
class MassMetrics:
    model: str
    method: str
    category: str
    n: int
    mape: float
    std: float


def mass_metrics(rows: Iterable[EpisodeResult]) -> list[MassMetrics]:
    """One mass estimate per (instance, model, method, repeat): force laws share it."""
    usable = list({(r.instance, r.model, r.method, r.repeat): r for r in rows
                   if r.est_mass_kg is not None}.values())
    out = []
    by = group(usable, lambda r: (r.model, r.method, r.category))
    for (model, method, cat), grp in sorted(by.items()):
        errs = ape([r.est_mass_kg for r in grp], [r.true_mass_kg for r in grp], MIN_DENOMINATOR_KG)
        out.append(MassMetrics(model, method, cat, len(grp), float(errs.mean()), std(errs)))
    return out


def _force_key(r: EpisodeResult) -> Key:
    return (r.model, r.method, r.force_law or "-", r.category)


@dataclass(frozen=True)
class ForceMetrics:
    model: str
    method: str
    force_law: str
    category: str
    n_calibration: int
    n_test: int
    hit_rate_raw: float  # uncalibrated, every split
    hit_rate: float  # calibrated, test split (the paper's Table 3)
    force_mape: float  # fraction, calibrated, test split
    force_mape_raw: float
    factor: float
    safe_window_rate: float  # F_min <= F <= F_crush, uncalibrated, every split


def force_metrics(rows: Iterable[EpisodeResult],
                  tolerance: Callable[[str], tuple[float, float]]) -> list[ForceMetrics]:
    """``tolerance(category) -> (lower, upper)``. Factors are fitted per category, so the
    "all" row applies each row's own category factor."""
    usable = [r for r in rows if r.predicted_force_n is not None and r.ref_force_n]
    by_cat = group(usable, _force_key, with_all=False)
    factors = {
        k: calibration_factor([r.predicted_force_n for r in g if r.split == "calibration"],
                              [r.ref_force_n for r in g if r.split == "calibration"])
        for k, g in by_cat.items()
    }
    out = []
    for key, grp in sorted(group(usable, _force_key).items()):
        test = [r for r in grp if r.split == "test"]
        raw_hits = [is_hit(r.predicted_force_n, r.ref_force_n, *tolerance(r.category)) for r in grp]
        cal_hits = [is_hit(factors[_force_key(r)] * r.predicted_force_n, r.ref_force_n,
                           *tolerance(r.category)) for r in test]
        cal_err = ape([factors[_force_key(r)] * r.predicted_force_n for r in test],
                      [r.ref_force_n for r in test]) / 100
        raw_err = ape([r.predicted_force_n for r in grp], [r.ref_force_n for r in grp]) / 100
        windows = [r.in_safe_window for r in grp if r.in_safe_window is not None]
        out.append(ForceMetrics(
            *key, n_calibration=len(grp) - len(test), n_test=len(test),
            hit_rate_raw=_mean(raw_hits), hit_rate=_mean(cal_hits),
            force_mape=_mean(cal_err), force_mape_raw=_mean(raw_err),
            factor=factors.get(key, float("nan")), safe_window_rate=_mean(windows),
        ))
    return out


@dataclass(frozen=True)
class OutcomeMetrics:
    model: str
    method: str
    force_law: str
    category: str
    n: int
    rates: tuple[tuple[str, float], ...]  # (outcome, share) for every Outcome

    def rate(self, outcome: Outcome | str) -> float:
        value = outcome.value if isinstance(outcome, Outcome) else outcome
        return dict(self.rates)[value]


def outcome_metrics(rows: Iterable[EpisodeResult]) -> list[OutcomeMetrics]:
    out = []
    for key, grp in sorted(group(rows, _force_key).items()):
        counts = {o.value: 0 for o in Outcome}
        for r in grp:
            counts[r.outcome] += 1
        out.append(OutcomeMetrics(*key, n=len(grp),
                                  rates=tuple((o, c / len(grp)) for o, c in counts.items())))
    return out


def _mean(values) -> float:
    values = list(values)
    return float(np.mean(values)) if values else float("nan")


@dataclass(frozen=True)
class DamageMetrics:
    """Deformable episodes: what crushed them, and how close the rest came to the limits."""

    model: str
    method: str
    force_law: str
    category: str
    n: int  # deformable episodes with a deformation record
    crush_by_force: float  # share whose peak pad force passed the crush force
    crush_by_deformation: float  # share whose indentation or strain passed its limit
    indentation_ratio: float  # median peak indentation / its limit
    max_indentation_ratio: float
    strain_ratio: float  # median peak strain / its limit


def damage_metrics(rows: Iterable[EpisodeResult]) -> list[DamageMetrics]:
    usable = [r for r in rows if r.deformable and r.peak_indentation_m is not None
              and r.indentation_limit_m and r.peak_strain is not None and r.strain_limit]
    out = []
    for key, grp in sorted(group(usable, _force_key).items()):
        indent = [r.peak_indentation_m / r.indentation_limit_m for r in grp]
        out.append(DamageMetrics(
            *key, n=len(grp), crush_by_force=_mean(bool(r.crushed_by_force) for r in grp),
            crush_by_deformation=_mean(bool(r.crushed_by_deformation) for r in grp),
            indentation_ratio=float(np.median(indent)), max_indentation_ratio=max(indent),
            strain_ratio=float(np.median([r.peak_strain / r.strain_limit for r in grp]))))
    return out


@dataclass(frozen=True)
class VolumeSample:
    """One instance's volume estimate by one estimator, against its true volume."""

    estimator: str
    category: str
    instance: str
    ratio: float  # estimated / true volume


def volume_samples(rows: Iterable[EpisodeResult]) -> list[VolumeSample]:
    """Perception runs once per instance, so its episodes share one set of volumes."""
    per_instance = {r.instance: r for r in rows if r.volumes and r.true_volume_m3 > 0}
    return [VolumeSample(est, r.category, r.instance, v / r.true_volume_m3)
            for r in per_instance.values() for est, v in sorted(r.volumes.items())]


@dataclass(frozen=True)
class VolumeMetrics:
    estimator: str
    category: str
    n: int
    mape: float  # percent
    median_ratio: float  # estimated / true


def volume_metrics(rows: Iterable[EpisodeResult]) -> list[VolumeMetrics]:
    by = group(volume_samples(rows), lambda s: (s.estimator, s.category))
    out = []
    for (est, cat), grp in sorted(by.items()):
        ratios = np.array([s.ratio for s in grp])
        mape = float(ape(ratios, np.ones_like(ratios)).mean())
        out.append(VolumeMetrics(est, cat, len(grp), mape, float(np.median(ratios))))
    return out
