"""What each change to the learned-volume PointNet brings, on the held-out split.

Trains the primary-view PointNet (and, with ``--fused``, the fused one) of each named
variant of ``TrainConfig`` on the training seeds of ``--data`` and prints the held-out
volume MAPE, STD and median APE pooled and per category, the same scores as
``bench train volume``. One training per variant, one thread, seeded: a rerun prints the same
figures on the same machine.

    python benchmarks/learned_volume_ablation.py --data data/volume2 --variants shipped,40-epochs
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from dfgrasp.learned.dataset import load_dataset
from dfgrasp.learned.train import (TrainConfig, Trained, fit_pointnet, held_out_seeds,
                                   model_inputs, score)
from dfgrasp.learned.volume_model import deterministic

VARIANTS = {  # changes to the shipped TrainConfig
    "shipped": {},
    "40-epochs": {"epochs": 40},
    "40-epochs-no-head-features": {"epochs": 40, "head_features": False},  # format 1's design
    "40-epochs-jitter": {"epochs": 40, "jitter_dm": 0.005},  # 0.5 mm Gaussian on every point
    "40-epochs-wide": {"epochs": 40, "widths": (64, 128, 256)},
    "jitter": {"jitter_dm": 0.005},
}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--variants", default=",".join(VARIANTS),
                    help=f"comma-separated, of: {', '.join(VARIANTS)}")
    ap.add_argument("--fused", action="store_true", help="also the fused-cloud PointNet")
    args = ap.parse_args()
    names = args.variants.split(",")
    unknown = [n for n in names if n not in VARIANTS]
    if unknown:
        ap.error(f"unknown variant(s) {', '.join(unknown)}; known: {', '.join(VARIANTS)}")
    base = TrainConfig()
    deterministic(base.threads)
    ds = load_dataset(args.data)
    inputs = model_inputs(ds)
    test = np.isin(ds.seed, held_out_seeds(sorted(set(ds.seed.tolist())), base.test_fraction))
    views = {"learned": (inputs.primary, inputs.primary_head, 0)}
    if args.fused:
        views["learned-fused"] = (inputs.fused, inputs.fused_head, 1)
    print("| variant | estimator | group | n | MAPE % | STD % | median APE % | train s |")
    print("|---|---|---|---|---|---|---|---|")
    for name in names:
        cfg = replace(base, **VARIANTS[name])
        models, targets, scales, seconds = {}, {}, {}, {}
        for view, (clouds, features, offset) in views.items():
            t0 = time.perf_counter()
            models[view], targets[view], scales[view], _ = fit_pointnet(
                clouds[~test], features[~test], inputs.log_v[~test], cfg, cfg.epochs,
                cfg.seed + offset)
            seconds[view] = time.perf_counter() - t0
        volumes = Trained(models, targets, scales, {}).volumes(inputs, test)
        volumes.pop("hull")
        for r in score(ds, test, volumes):
            print(f"| {name} | {r.estimator} | {r.group} | {r.n} | {r.mape_pct:.1f} | "
                  f"{r.std_pct:.1f} | {r.median_ape_pct:.1f} | {seconds[r.estimator]:.0f} |",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
