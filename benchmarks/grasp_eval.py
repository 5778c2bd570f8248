"""Grasp planner against grasp planner: per category no_grasp, slip and success rates at the
oracle force and the rectangle metric, on the tabletop and in the clutter scene, for each of
``--planners`` (default geometric, learned: the GG-CNN, and ranked: the candidate ranker).

With ``--data``: the grasp dataset's held-out observations (``dfgrasp.learned.grasp_eval``:
each scene replayed, perceived in full with each planner, the rectangle scored against the
simulator's positives and the pinch run at the oracle's force); the rows go to
``--out``/heldout.json.

    python benchmarks/grasp_eval.py --data data/grasp3

With ``--data`` and ``--positives``: the conversion check. Every simulator positive of the
held-out observations goes through the learned planner's rectangle-to-pose conversion
(``grasp_learned.rect_pose``) and the episode, without the network: the rows go to
``--out``/conversion.json.

    python benchmarks/grasp_eval.py --data data/grasp3 --positives --seeds 1004

With ``--data`` and ``--loco DIR``: leave one category out through episodes. ``DIR`` holds
the split checkpoints ``bench train grasp --loco --out X.pt`` writes (``X-loco/CATEGORY.pt``,
each trained on the other seven categories); each category's observations (default: every
seed) are perceived with its split's learned planner and run at the oracle's force; the rows
go to ``--out``/loco.json.

    python benchmarks/grasp_eval.py --data data/grasp3 --loco data/grasp3_loco-loco

With ``--tables FILE ...``: the tables of rows written earlier (``heldout.json``,
``loco.json``), pooled: e.g. the held-out seeds of two datasets.

    python benchmarks/grasp_eval.py --tables data/grasp3_eval/heldout.json \
        data/grasp4_eval/heldout.json

With ``--produce``: the benchmark's own runs. Each planner runs the ``oracle`` method (true
mass and friction, Coulomb force: the force is right, so what fails is the grasp) over the
same instances. The benchmark's instance seeds
(0 .. instances - 1) are apart from the grasp dataset's (1000 up), so every instance here is a
held-out seed for the learned planner. Reference forces are measured on first use (about a
dozen episodes per instance), as in any run.

    python benchmarks/grasp_eval.py --produce apple,banana,strawberry --instances 1 \\
        --scenes tabletop,clutter --out runs/grasp-eval

(no rectangle metric there: the benchmark's instances have no simulator positives).

With ``--imported``: the same runs over every imported instance of the store
(``$DFGRASP_ASSETS_DIR``, filled by ``bench assets import``) instead of ``--produce``, with the
rates also per instance. Imported instances are shapes the grasp dataset's generator did not
make: for the learned planner they are unseen shapes of seen types. The real scans shipped in
``data/scans`` (docs/learned_grasp.md, "The real scans"):

    DFGRASP_ASSETS_DIR=runs/scans-store bench assets import data/scans \
        --manifest data/scans/scans.csv
    DFGRASP_ASSETS_DIR=runs/scans-store python benchmarks/grasp_eval.py --imported \
        --scenes tabletop,clutter --workers 2 --out runs/grasp-scans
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
from dfgrasp.records import EpisodeResult
from dfgrasp.learned.grasp_eval import (PLANNERS, convert_positives, evaluate_loco,
                                        evaluate_planners, planner_table)


def rates(rows: list[EpisodeResult], key: str = "category") -> dict[str, dict[str, float]]:
    """no_grasp, slip and success rates per value of the row field ``key`` and over all rows."""
    by: dict[str, list[str]] = defaultdict(list)
    for r in rows:
        by[getattr(r, key)].append(r.outcome)
        by["all"].append(r.outcome)
    return {k: {"n": len(o), **{x: o.count(x) / len(o) for x in ("no_grasp", "slip", "success")}}
            for k, o in sorted(by.items())}


def heldout(args: argparse.Namespace) -> None:
    seeds = [int(x) for x in args.seeds.split(",")] if args.seeds else None
    rows = evaluate_planners(args.data, seeds, planners=args.planners, workers=args.workers)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "heldout.json").write_text(json.dumps(rows, indent=1) + "\n")
    seeds = sorted({r["seed"] for r in rows})
    for scene in sorted({r["scene"] for r in rows}, reverse=True):
        print(f"\n{args.data}, held-out seeds {seeds}, {scene}: oracle force, "
              f"{' / '.join(args.planners)}\n")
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


def tables(args: argparse.Namespace) -> None:
    rows = [r for path in args.tables for r in json.loads(path.read_text())]
    seeds = sorted({r["seed"] for r in rows})
    for scene in sorted({r["scene"] for r in rows}, reverse=True):
        print(f"\n{', '.join(map(str, args.tables))}, seeds {seeds}, {scene}\n")
        print(planner_table(rows, scene))


def benchmark_runs(args: argparse.Namespace) -> None:
    if args.imported:
        from dfgrasp.env.instances import imported_names
        from dfgrasp.paths import produce_dir

        names = imported_names()
        if not names:
            raise DfgraspError(f"--imported: no imported instance in {produce_dir()}; import "
                               "meshes with `bench assets import` (or set DFGRASP_ASSETS_DIR)")
        select, keys = dict(instance_names=names), ("category", "instance")
    else:
        select = dict(produce=tuple(p for p in args.produce.split(",") if p),
                      instances=args.instances)
        keys = ("category",)
    for scene in args.scenes.split(","):
        rows = {}
        for planner in args.planners:
            suite = Suite(name=f"grasp-{planner}-{scene}", methods=("oracle",), scene=scene,
                          perception=PerceptionSettings(grasp_planner=planner), **select)
            run_dir = args.out / f"{planner}-{scene}"
            run(suite, run_dir, workers=args.workers, progress=False)
            rows[planner] = read_rows(run_dir)
        for key in keys:
            table = {p: rates(r, key) for p, r in rows.items()}
            first = table[args.planners[0]]
            print(f"\n{scene}: oracle force, rates per {key} ({' / '.join(args.planners)})\n")
            print(f"| {key} | n | no_grasp | slip | success |\n|---|---|---|---|---|")
            for k in first:
                cells = [" / ".join(f"{table[p].get(k, {}).get(x, float('nan')):.2f}"
                                    for p in args.planners) for x in ("no_grasp", "slip", "success")]
                print(f"| {k} | {first[k]['n']} | " + " | ".join(cells) + " |")


def planner_names(text: str) -> tuple[str, ...]:
    names = tuple(n for n in text.split(",") if n)
    unknown = [n for n in names if n not in PLANNERS]
    if unknown or not names:
        raise argparse.ArgumentTypeError(f"unknown planner(s) {unknown or text!r}; known: "
                                         f"{', '.join(PLANNERS)}")
    return names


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
    ap.add_argument("--tables", type=Path, nargs="+", metavar="FILE",
                    help="print the pooled tables of rows written earlier (heldout.json, loco.json)")
    runs = ap.add_mutually_exclusive_group()
    runs.add_argument("--produce", help="types, comma-separated: the benchmark's runs")
    runs.add_argument("--imported", action="store_true",
                      help="the benchmark's runs over every imported instance of the store")
    ap.add_argument("--instances", type=int, default=1)
    ap.add_argument("--scenes", default="tabletop,clutter")
    ap.add_argument("--planners", type=planner_names, default=PLANNERS,
                    help=f"grasp planners compared, comma-separated (default {','.join(PLANNERS)})")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", type=Path, default=Path("runs/grasp-eval"))
    args = ap.parse_args()
    if args.data is None and args.produce is None and not args.imported and not args.tables:
        ap.error("give --data (held-out observations), --tables (rows written earlier) and/or "
                 "--produce or --imported (benchmark runs)")
    if args.tables:
        tables(args)
    if args.data is not None and args.loco is not None:
        loco(args)
    elif args.data is not None and args.positives:
        conversion(args)
    elif args.data is not None:
        heldout(args)
    if args.produce is not None or args.imported:
        benchmark_runs(args)


if __name__ == "__main__":
    try:
        main()
    except DfgraspError as exc:
        sys.exit(f"grasp_eval: error: {exc}")
