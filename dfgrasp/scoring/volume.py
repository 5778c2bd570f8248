"""Volume estimates scored against the truth: the paper's MAPE and STD (eq. 5, 6; STD of the
absolute percentage errors), the median APE, the mean ratio estimate / truth and, for box
estimators, the occupancy ratio true volume / box volume, per category and estimator."""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

import numpy as np

from dfgrasp.scoring.metrics import ape, std

ALL = "all"


@dataclass(frozen=True)
class VolumeRow:
    """One estimator on one instance."""

    instance: str
    produce: str
    category: str
    source: str  # "generated" or "imported"
    estimator: str
    true_volume_m3: float
    volume_m3: float
    ratio: float  # estimate / truth
    occupancy: float | None  # true volume / box volume (box estimators only)
    box_to_true_box: float | None  # box volume / the instance's own axis-aligned box
    yaw_deg: float | None = None  # the item's yaw on the table (None: a dataset observation's)


@dataclass(frozen=True)
class SummaryRow:
    group: str  # a category, or "all"
    estimator: str
    n: int
    mape_pct: float
    std_pct: float
    median_ape_pct: float  # what a typical item sees; MAPE is carried by the worst few
    mean_ratio: float
    occupancy_mean: float | None
    occupancy_min: float | None
    occupancy_max: float | None
    box_ratio_min: float | None  # box / true box (docs/perception.md)
    box_ratio_max: float | None


def summarise(rows: list[VolumeRow]) -> list[SummaryRow]:
    groups: dict[tuple[str, str], list[VolumeRow]] = defaultdict(list)
    for r in rows:
        groups[(r.category, r.estimator)].append(r)
        groups[(ALL, r.estimator)].append(r)
    order = list(dict.fromkeys(r.estimator for r in rows))
    cats = sorted({r.category for r in rows})
    out = []
    for group in (ALL, *cats):
        for est in order:
            rs = groups.get((group, est), [])
            if not rs:
                continue
            errors = ape([r.volume_m3 for r in rs], [r.true_volume_m3 for r in rs])
            occ = [r.occupancy for r in rs if r.occupancy is not None]
            box = [r.box_to_true_box for r in rs if r.box_to_true_box is not None]
            out.append(SummaryRow(
                group=group, estimator=est, n=len(rs), mape_pct=float(np.mean(errors)),
                std_pct=std(errors), median_ape_pct=float(np.median(errors)),
                mean_ratio=float(np.mean([r.ratio for r in rs])),
                occupancy_mean=float(np.mean(occ)) if occ else None,
                occupancy_min=min(occ) if occ else None, occupancy_max=max(occ) if occ else None,
                box_ratio_min=min(box) if box else None, box_ratio_max=max(box) if box else None,
            ))
    return out
