"""Does retraining reproduce the packaged learned-volume checkpoint? And how fast is it?

Retrains on ``--data`` with the packaged checkpoint's seed and epochs (held-out split only,
no leave-one-category-out) into a temporary file, then prints every held-out MAPE of the
packaged checkpoint beside the retrained one, the largest difference and the stated
tolerance; exits 1 when a difference exceeds it. Also prints the training time and the
inference latency of one cloud.

Tolerance: on the machine and thread count that trained the checkpoint, training is
deterministic and the figures agree exactly; elsewhere (another CPU, BLAS or torch build)
float rounding can change the trajectory, and the claim is that every held-out per-category
MAPE stays within ``TOLERANCE_PP`` percentage points (the pooled "all" within half that).

    python benchmarks/learned_volume.py --data data/volume
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from dfgrasp.learned.checkpoint import PACKAGED, load_checkpoint
from dfgrasp.learned.estimator import learned_volume
from dfgrasp.learned.train import train_command

TOLERANCE_PP = 2.0  # per category; "all" within TOLERANCE_PP / 2


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--checkpoint", type=Path, default=PACKAGED)
    args = ap.parse_args()
    shipped = load_checkpoint(args.checkpoint).payload
    cfg = shipped["config"]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "volume.pt"
        t0 = time.perf_counter()
        train_command(args.data, path, epochs=cfg["epochs"], seed=cfg["seed"],
                      progress=lambda _: None)
        train_s = time.perf_counter() - t0
        again = load_checkpoint(path).payload
    ours = {(r["group"], r["estimator"]): r["mape_pct"] for r in again["metrics"]["held_out"]}
    worst = 0.0
    failed = False
    print("| group | estimator | packaged MAPE % | retrained MAPE % | difference pp |")
    print("|---|---|---|---|---|")
    for r in shipped["metrics"]["held_out"]:
        key = (r["group"], r["estimator"])
        diff = ours[key] - r["mape_pct"]
        limit = TOLERANCE_PP / 2 if r["group"] == "all" else TOLERANCE_PP
        failed |= abs(diff) > limit
        worst = max(worst, abs(diff))
        print(f"| {key[0]} | {key[1]} | {r['mape_pct']:.2f} | {ours[key]:.2f} | {diff:+.2f} |")
    print(f"\nlargest difference {worst:.3f} pp; tolerance {TOLERANCE_PP} pp per category, "
          f"{TOLERANCE_PP / 2} pp pooled: {'FAIL' if failed else 'within'}")
    print(f"retraining (held-out split, {cfg['epochs']} epochs, {cfg['threads']} thread): "
          f"{train_s:.0f} s (packaged: {shipped['train_s']:.0f} s)")
    cloud = np.random.default_rng(0).normal(scale=0.03, size=(3000, 3)) + [0, 0, 0.04]
    learned_volume("learned", cloud, 0.0)  # loads the checkpoint
    times = []
    for _ in range(50):
        t = time.perf_counter()
        learned_volume("learned", cloud, 0.0)
        times.append(time.perf_counter() - t)
    print(f"inference: {1000 * np.median(times):.2f} ms a cloud (median of 50, 3000 points in)")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
