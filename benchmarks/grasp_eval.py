"""Grasp planner against grasp planner in the benchmark: per category no_grasp, slip and success
rates at the oracle force, on the tabletop and in the clutter scene.

Each planner runs the ``oracle`` method (true mass and friction, Coulomb force: the force is
right, so what fails is the grasp) over the same instances. The benchmark's instance seeds
(0 .. instances - 1) are apart from the grasp dataset's (1000 up), so every instance here is a
held-out seed for the learned planner. Reference forces are measured on first use (about a
dozen episodes per instance), as in any run.

    python benchmarks/grasp_eval.py --produce apple,banana,strawberry --instances 1 \\
        --scenes tabletop,clutter --out runs/grasp-eval

Imported scans: the suite selects instances by type and count; once ``--instance-names`` /
``--imported`` exist (helper "own-objects"), pass them through ``Suite`` here.
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path

from dfgrasp.bench.results import read_rows
from dfgrasp.bench.runner import run
from dfgrasp.bench.suite import PerceptionSettings, Suite

PLANNERS = ("geometric", "learned")


def rates(rows: list[dict]) -> dict[str, dict[str, float]]:
    by: dict[str, list[str]] = defaultdict(list)
    for r in rows:
        by[r["category"]].append(r["outcome"])
        by["all"].append(r["outcome"])
    return {cat: {"n": len(o), **{k: o.count(k) / len(o) for k in ("no_grasp", "slip", "success")}}
            for cat, o in sorted(by.items())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--produce", required=True, help="types, comma-separated")
    ap.add_argument("--instances", type=int, default=1)
    ap.add_argument("--scenes", default="tabletop,clutter")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", type=Path, default=Path("runs/grasp-eval"))
    args = ap.parse_args()
    produce = tuple(p for p in args.produce.split(",") if p)
    for scene in args.scenes.split(","):
        table = {}
        for planner in PLANNERS:
            suite = Suite(name=f"grasp-{planner}-{scene}", produce=produce,
                          instances=args.instances, methods=("oracle",), scene=scene,
                          perception=PerceptionSettings(grasp_planner=planner)).validate()
            run_dir = args.out / f"{planner}-{scene}"
            run(suite, run_dir, workers=args.workers, progress=False)
            table[planner] = rates(read_rows(run_dir))
        print(f"\n{scene}: oracle force, rates per category (geometric | learned)\n")
        print("| category | n | no_grasp | slip | success |\n|---|---|---|---|---|")
        for cat in table["geometric"]:
            g, lrn = table["geometric"][cat], table["learned"].get(cat, {})
            cells = [f"{g[k]:.2f} / {lrn.get(k, float('nan')):.2f}"
                     for k in ("no_grasp", "slip", "success")]
            print(f"| {cat} | {g['n']} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
