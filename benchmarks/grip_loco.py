"""Leave one category out for the grip controller: for each category, a policy trained on the
other categories' types only, scored on the default suite's instances of the left-out one,
beside a policy trained on all 26 types with the same steps (the control) and the packaged one.

    python benchmarks/grip_loco.py --steps 100000 --workers 2

Each training is ``bench train grip --produce <the other types> --steps N --out DIR/<cat>.pt``
(training seeds 1000.., never a suite's); each score is ``bench run --methods rl-grip
--categories <cat>`` with ``$DFGRASP_GRIP_CHECKPOINT`` pointing at the
policy. A checkpoint or a run already in ``DIR`` is reused, so a stopped study resumes.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

from dfgrasp.bench.results import read_rows
from dfgrasp.learned.grip.checkpoint import ENV
from dfgrasp.produce.catalog import CATEGORIES, catalog, types_in
from dfgrasp.tables import Table

OUTCOMES = ("success", "slip", "crush")


def bench(*args: str, checkpoint: Path | None = None) -> None:
    env = dict(os.environ)
    if checkpoint is not None:
        env[ENV] = str(checkpoint)
    subprocess.run([sys.executable, "-m", "dfgrasp.cli", *args], check=True, env=env)


def trained(path: Path, produce: list[str], steps: int, workers: int) -> float:
    """Train the policy at ``path`` unless it is there; the training's minutes (0 if reused)."""
    if path.exists():
        return 0.0
    t0 = time.perf_counter()
    types = ["--produce", ",".join(produce)] if produce else []  # none: all 26
    bench("train", "grip", *types, "--steps", str(steps), "--workers", str(workers),
          "--out", str(path), "--curve", str(path.with_suffix(".png")), "--no-progress")
    return (time.perf_counter() - t0) / 60


def scored(checkpoint: Path | None, runs: Path, categories: list[str], workers: int) -> list:
    """rl-grip's rows on the default suite's instances of ``categories`` (one run, reused)."""
    if not (runs.exists() and any(runs.iterdir())):
        args = ["run", "--methods", "rl-grip", "--workers", str(workers), "--out", str(runs),
                "--no-progress"]
        if set(categories) != set(CATEGORIES):
            args += ["--categories", ",".join(categories)]
        bench(*args, checkpoint=checkpoint)
    (run,) = [p for p in runs.iterdir() if p.is_dir()]
    return read_rows(run)


def shares(rows: list) -> list[str]:
    return [f"{sum(r.outcome == o for r in rows) / len(rows):.3f}" for o in OUTCOMES]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=100_000, help="training steps per policy")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--categories", default=",".join(CATEGORIES),
                    help="categories to leave out, comma-separated (default: all 8)")
    ap.add_argument("--out", type=Path, default=Path("data/grip-loco"),
                    help="checkpoints, curves and runs (default data/grip-loco)")
    args = ap.parse_args()
    left_out = args.categories.split(",")
    types_in(left_out)  # an unknown category is refused before any training
    every = list(catalog().names())
    minutes = {"all": trained(args.out / "all.pt", [], args.steps, args.workers)}
    control = scored(args.out / "all.pt", args.out / "runs-all", list(CATEGORIES), args.workers)
    packaged = scored(None, args.out / "runs-packaged", list(CATEGORIES), args.workers)
    table = []
    for cat in left_out:
        mine = {t.name for t in types_in([cat])}
        path = args.out / f"{cat}.pt"
        minutes[cat] = trained(path, [t for t in every if t not in mine], args.steps, args.workers)
        rows = scored(path, args.out / f"runs-{cat}", [cat], args.workers)
        table.append((cat, str(len(rows)), *shares(rows),
                      *shares([r for r in control if r.category == cat])[::2],
                      *shares([r for r in packaged if r.category == cat])[:1]))
    print(f"leave one category out, {args.steps} training steps per policy, rl-grip on the "
          f"default suite's instances; training minutes (0: reused) "
          + ", ".join(f"{k} {v:.1f}" for k, v in minutes.items())
          + f"; load {os.getloadavg()[0]:.1f}\n")
    print(Table(("left out", "episodes", "success", "slip", "crush",
                 f"all 26 types, {args.steps} steps: success", "crush",
                 "packaged policy: success"),
                tuple(table)).markdown())


if __name__ == "__main__":
    main()
