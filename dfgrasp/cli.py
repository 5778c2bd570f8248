"""`bench`: parse the command line, build the configuration, call ``dfgrasp.bench``."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from dfgrasp.errors import DfgraspError


def _csv(text: str) -> tuple[str, ...]:
    return tuple(x.strip() for x in text.split(",") if x.strip())


def _default_workers() -> int:
    return max(1, min(os.cpu_count() or 1, 8))


def _add_selection(p: argparse.ArgumentParser) -> None:
    p.add_argument("--produce", type=_csv, help="produce types, comma-separated (default: all 26)")
    p.add_argument("--categories", type=_csv, help="categories, comma-separated")
    p.add_argument("--instances", type=int, help="instances per produce type")


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="bench", description=__doc__)
    sub = ap.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run a benchmark suite")
    run.add_argument("--suite", default="default", help="suite name or TOML path")
    run.add_argument("--models", type=_csv, help="LLMs, comma-separated (default: offline `table`)")
    run.add_argument("--methods", type=_csv, help="grasp methods, comma-separated")
    run.add_argument("--force-laws", type=_csv, help="force laws to compare, comma-separated")
    _add_selection(run)
    run.add_argument("--seed", type=int)
    run.add_argument("--scene", help="tabletop or clutter")
    run.add_argument("--grasp-planner", choices=["geometric", "learned"],
                     help="grasp stage: the geometric planner (default) or the GG-CNN")
    run.add_argument("--deformable", action="store_true", default=None,
                     help="soft produce as MuJoCo flex bodies, crush from deformation")
    run.add_argument("--workers", type=int, default=_default_workers())
    run.add_argument("--record", action="store_true", help="write a rerun .rrd per episode")
    run.add_argument("--out", type=Path, default=Path("runs"), help="parent folder of run folders")
    run.add_argument("--limit", type=int, help="run at most N (pending) episodes")
    run.add_argument("--resume", type=Path, metavar="DIR", help="continue the run in DIR")
    run.add_argument("--no-progress", action="store_true")

    rep = sub.add_parser("report", help="tables and plots of a run")
    rep.add_argument("run_dir", type=Path)

    cmp_ = sub.add_parser("compare", help="differences between two runs")
    cmp_.add_argument("run_a", type=Path)
    cmp_.add_argument("run_b", type=Path)

    chk = sub.add_parser("check", help="fail when hit or success rate fell below a baseline")
    chk.add_argument("run_dir", type=Path)
    chk.add_argument("--baseline", type=Path, required=True)
    chk.add_argument("--write", action="store_true", help="write the run's rates as the baseline")

    view = sub.add_parser("view", help="open an episode's rerun recording")
    view.add_argument("run_dir", type=Path)
    view.add_argument("episode", nargs="?", help="episode key or a substring of it")

    lst = sub.add_parser("list", help="list produce, models, methods, suites, force laws")
    lst.add_argument("what", choices=["produce", "models", "methods", "suites", "force-laws",
                                      "estimators", "detectors"])

    assets = sub.add_parser("assets", help="produce instances")
    asub = assets.add_subparsers(dest="assets_command", required=True)
    gen = asub.add_parser("generate", help="generate instances and measure reference forces")
    gen.add_argument("--produce", type=_csv)
    gen.add_argument("--categories", type=_csv)
    gen.add_argument("--instances", type=int, default=3)
    gen.add_argument("--workers", type=int, default=_default_workers())
    imp = asub.add_parser("import", help="turn a scanned mesh into an instance")
    imp.add_argument("mesh", type=Path)
    imp.add_argument("--type", required=True, dest="type_name")
    imp.add_argument("--mass-g", type=float)
    imp.add_argument("--name")

    per = sub.add_parser("perception", help="volume-estimation report over produce types")
    _add_selection(per)
    per.add_argument("--out", type=Path, default=Path("runs/perception"))

    data = sub.add_parser("dataset", help="build a training set for a learned estimator")
    dsub = data.add_subparsers(dest="dataset_command", required=True)
    dvol = dsub.add_parser("volume", help="clouds and true volumes of generated produce")
    dvol.add_argument("--out", type=Path, required=True, help="dataset folder (keep it out of git)")
    _add_selection(dvol)
    dvol.add_argument("--seeds", type=int, default=8, help="instance seeds per type")
    dvol.add_argument("--seed-base", type=int, help="first instance seed (default 1000)")
    dvol.add_argument("--placements", type=int, default=1, help="observations per instance")
    dvol.add_argument("--workers", type=int, default=_default_workers())
    dvol.add_argument("--no-progress", action="store_true")

    dgr = dsub.add_parser("grasp", help="depth crops and simulator-labelled pinch rectangles")
    dgr.add_argument("--out", type=Path, required=True, help="dataset folder (keep it out of git)")
    _add_selection(dgr)
    dgr.add_argument("--seeds", type=int, default=2, help="instance seeds per type")
    dgr.add_argument("--seed-base", type=int, help="first instance seed (default 1000)")
    dgr.add_argument("--scenes", type=_csv, default=("tabletop", "clutter"),
                     help="scenes each instance is placed in (default tabletop,clutter)")
    dgr.add_argument("--candidates", type=int, default=40, help="pinch candidates per crop")
    dgr.add_argument("--workers", type=int, default=_default_workers())
    dgr.add_argument("--no-progress", action="store_true")

    train = sub.add_parser("train", help="train a learned estimator")
    tsub = train.add_subparsers(dest="train_command", required=True)
    for what, helptext in (("volume", "the learned volume models on a volume dataset"),
                           ("grasp", "the GG-CNN grasp network on a grasp dataset")):
        t = tsub.add_parser(what, help=helptext)
        t.add_argument("--data", type=Path, required=True, help=f"folder from `bench dataset {what}`")
        t.add_argument("--out", type=Path, help="checkpoint path (default: the packaged one)")
        t.add_argument("--epochs", type=int, help="training epochs (default: the config's)")
        t.add_argument("--seed", type=int, default=0)
        t.add_argument("--loco", action="store_true",
                       help="also leave each category out in turn (8 more trainings)")
        if what == "volume":
            t.add_argument("--workers", type=int, default=_default_workers(),
                           help="trainings at once (each one thread)")
    return ap


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    from dfgrasp.bench import commands

    try:
        return commands.dispatch(args)
    except DfgraspError as exc:
        print(f"bench: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
