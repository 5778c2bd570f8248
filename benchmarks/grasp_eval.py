"""Grasp planner against grasp planner: per category no_grasp, slip and success rates at the
oracle force and the rectangle metric, on the tabletop and in the clutter scene.

With ``--data``: the grasp dataset's held-out observations (``dfgrasp.learned.grasp_eval``:
each scene replayed, perceived in full with each planner, the rectangle scored against the
simulator's positives and the pinch run at the oracle's force); the rows go to
``--out``/heldout.json.

    python benchmarks/grasp_eval.py --data /work/data/grasp3

With ``--data`` and ``--positives``: the conversion check. Every simulator positive of the
held-out observations goes through the learned planner's rectangle-to-pose conversion
(``grasp_learned.rect_pose``) and the episode, without the network: the rows go to
``--out``/conversion.json.

    python benchmarks/grasp_eval.py --data /work/data/grasp3 --positives --seeds 1004

With ``--data`` and ``--loco DIR``: leave one category out through episodes. ``DIR`` holds
the split checkpoints ``bench train grasp --loco --out X.pt`` writes (``X-loco/CATEGORY.pt``,
each trained on the other seven categories); each category's observations (default: every
seed) are perceived with its split's learned planner and run at the oracle's force; the rows
go to ``--out``/loco.json.

    python benchmarks/grasp_eval.py --data /work/data/grasp3 --loco /work/data/grasp3_loco-loco

With ``--produce``: the benchmark's own runs. Each planner runs the ``oracle`` method (true
mass and friction, Coulomb force: the force is right, so what fails is the grasp) over the
same instances. The benchmark's instance seeds
(0 .. instances - 1) are apart from the grasp dataset's (1000 up), so every instance here is a
held-out seed for the learned planner. Reference forces are measured on first use (about a
dozen episodes per instance), as in any run.

    python benchmarks/grasp_eval.py --produce apple,banana,strawberry --instances 1 \\
        --scenes tabletop,clutter --out runs/grasp-eval

(no rectangle metric there: the benchmark's instances have no simulator positives).

Imported scans: the suite selects instances by type and count; once ``--instance-names`` /
``--imported`` exist (helper "own-objects"), pass them through ``Suite`` here.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from dfgrasp.bench.results import read_rows
from dfgrasp.bench.runner import run
from dfgrasp.bench.suite import PerceptionSettings, Suite
from dfgrasp.errors import DfgraspError
from dfgrasp.learned.grasp_eval import (PLANNERS, convert_positives, evaluate_loco,
                                        evaluate_planners, planner_table)


def rates(rows: list[dict]) -> dict[str, dict[str, float]]:
    by: dict[str, list[str]] = defaultdict(list)
    for r in rows:
        by[r["category"]].append(r["outcome"])
        by["all"].append(r["outcome"])
    return {cat: {"n": len(o), **{k: o.count(k) / len(o) for k in ("no_grasp", "slip", "success")}}
            for cat, o in sorted(by.items())}


def heldout(args: argparse.Namespace) -> None:
    seeds = [int(x) for x in args.seeds.split(",")] if args.seeds else None
    rows = evaluate_planners(args.data, seeds, workers=args.workers)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "heldout.json").write_text(json.dumps(rows, indent=1) + "\n")
    seeds = sorted({r["seed"] for r in rows})
    for scene in sorted({r["scene"] for r in rows}, reverse=True):
        print(f"\n{args.data}, held-out seeds {seeds}, {scene}: oracle force, geometric / learned\n")
        print(planner_table(rows, scene))


def loco(args: argparse.Namespace) -> None:
    seeds = [int(x) for x in args.seeds.split(",")] if args.seeds else None
    rows = evaluate_loco(args.data, args.loco, seeds, workers=args.workers)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "loco.json").write_text(json.dumps(rows, indent=1) + "\n")
    seeds = sorted({r["seed"] for r in rows})
    for scene in sorted({r["scene"] for r in rows}, reverse=True):
        print(f"\n{args.data}, seeds {seeds}, {scene}: each category's observations with the "
              f"split trained on the other seven (learned planner, oracle force)\n")
        print(planner_table(rows, scene))


def conversion(args: argparse.Namespace) -> None:
    seeds = [int(x) for x in args.seeds.split(",")] if args.seeds else None
    rows = convert_positives(args.data, seeds, workers=args.workers)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "conversion.json").write_text(json.dumps(rows, indent=1) + "\n")
    print(f"\n{args.data}: the simulator's positives through the learned planner's pose "
          f"conversion, oracle force\n")
    print("| scene | category | positives | success | slip | no_grasp | median offset mm |"
          " median yaw gap deg |\n|---|---|---|---|---|---|---|---|")
    for scene in sorted({r["scene"] for r in rows}, reverse=True):
        for cat in sorted({r["category"] for r in rows}) + ["all"]:
            sel = [r for r in rows if r["scene"] == scene and cat in ("all", r["category"])]
            if not sel:
                continue
            rate = {k: np.mean([r["outcome"] == k for r in sel]) for k in ("success", "slip",
                                                                            "no_grasp")}
            off = np.nanmedian([r["offset_mm"] for r in sel])
            yaw = np.nanmedian([r["yaw_deg"] for r in sel])
            print(f"| {scene} | {cat} | {len(sel)} | {rate['success']:.2f} | {rate['slip']:.2f} |"
                  f" {rate['no_grasp']:.2f} | {off:.1f} | {yaw:.1f} |")


def benchmark_runs(args: argparse.Namespace) -> None:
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
        print(f"\n{scene}: oracle force, rates per category (geometric / learned)\n")
        print("| category | n | no_grasp | slip | success |\n|---|---|---|---|---|")
        for cat in table["geometric"]:
            g, lrn = table["geometric"][cat], table["learned"].get(cat, {})
            cells = [f"{g[k]:.2f} / {lrn.get(k, float('nan')):.2f}"
                     for k in ("no_grasp", "slip", "success")]
            print(f"| {cat} | {g['n']} | " + " | ".join(cells) + " |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, help="a grasp dataset: score its held-out observations")
    ap.add_argument("--seeds", help="held-out seeds, comma-separated (default: the checkpoint's)")
    ap.add_argument("--positives", action="store_true",
                    help="with --data: run the simulator's positive rectangles through the "
                         "learned planner's pose conversion instead of the planners")
    ap.add_argument("--loco", type=Path,
                    help="with --data: the split checkpoints of `bench train grasp --loco` "
                         "(DIR/NAME-loco): each category through episodes with its split")
    ap.add_argument("--produce", help="types, comma-separated: the benchmark's runs")
    ap.add_argument("--instances", type=int, default=1)
    ap.add_argument("--scenes", default="tabletop,clutter")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", type=Path, default=Path("runs/grasp-eval"))
    args = ap.parse_args()
    if args.data is None and args.produce is None:
        ap.error("give --data (held-out observations) and/or --produce (benchmark runs)")
    if args.data is not None and args.loco is not None:
        loco(args)
    elif args.data is not None and args.positives:
        conversion(args)
    elif args.data is not None:
        heldout(args)
    if args.produce is not None:
        benchmark_runs(args)


if __name__ == "__main__":
    try:
        main()
    except DfgraspError as exc:
        sys.exit(f"grasp_eval: error: {exc}")
