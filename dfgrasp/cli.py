"""`bench`: parse the command line, build the configuration, call ``dfgrasp.bench``."""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

from dfgrasp.errors import DfgraspError
from dfgrasp.redact import redact


def _csv(text: str) -> tuple[str, ...]:
    names = tuple(x.strip() for x in text.split(",") if x.strip())
    if not names:
        raise argparse.ArgumentTypeError("names nothing; give one or more comma-separated names")
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise argparse.ArgumentTypeError(f"names {', '.join(repeated)} more than once; name "
                                         "each once")
    return names


def _at_least(low: int):
    """An argparse type: an integer >= ``low``, refused with the valid range."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < low:
            raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {text!r}")
        return value

    parse.__name__ = f"integer >= {low}"
    return parse


def _above(low: float, or_equal: bool = False):
    """An argparse type: a finite number > ``low`` (>= with ``or_equal``), refused with the
    valid range."""
    sign = ">=" if or_equal else ">"

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and (value >= low if or_equal else value > low)):
            raise argparse.ArgumentTypeError(f"must be a number {sign} {low:g}, got {text!r}")
        return value

    parse.__name__ = f"number {sign} {low:g}"
    return parse


_positive = _above(0)


DESCRIPTION = ("The dfgrasp benchmark: run suites, report, compare and check runs, manage produce "
               "instances, build datasets and train the learned stages. `bench COMMAND -h` "
               "describes each command.")
COUNT = _at_least(1)  # instances, workers, attempts, epochs ...
INDEX = _at_least(0)  # seeds, limits


def _default_workers() -> int:
    return max(1, min(os.cpu_count() or 1, 8))


def _add_workers(p: argparse.ArgumentParser, helptext: str = "worker processes") -> None:
    p.add_argument("--workers", type=COUNT, default=_default_workers(),
                   help=f"{helptext} (default: the machine's CPU count, at most 8)")


def _add_executor(p: argparse.ArgumentParser) -> None:
    p.add_argument("--executor", choices=["process", "ray"],
                   help="where the work runs: worker processes here (default) or Ray")
    p.add_argument("--ray-address", metavar="HOST:PORT",
                   help="with --executor ray: the cluster to use (default: a local Ray "
                        "started for the run, of --workers CPUs)")


def _add_selection(p: argparse.ArgumentParser, instances: int | None = None) -> None:
    p.add_argument("--produce", type=_csv, help="produce types, comma-separated (default: all 26)")
    p.add_argument("--categories", type=_csv, help="categories, comma-separated")
    p.add_argument("--instances", type=COUNT, default=instances,
                   help="instances per produce type" + (f" (default {instances})" if instances
                                                        else ""))


def _add_names(p: argparse.ArgumentParser) -> None:
    names = p.add_mutually_exclusive_group()
    names.add_argument("--instance-names", type=_csv, metavar="NAME,NAME",
                       help="exactly these instances, generated or imported (`bench list instances`)")
    names.add_argument("--imported", action="store_true", help="every imported instance")


def _add_run(sub) -> None:
    run = sub.add_parser("run", help="run a benchmark suite")
    run.add_argument("--suite", help="suite name or TOML path (default: default)")
    run.add_argument("--models", type=_csv, help="LLMs, comma-separated (default: offline `table`)")
    run.add_argument("--methods", type=_csv,
                     help="grasp methods, comma-separated (default: the suite's; "
                          "`bench list methods`)")
    run.add_argument("--force-laws", type=_csv,
                     help="force laws to compare, comma-separated (default: the suite's)")
    run.add_argument("--policy", action="append", metavar="MODULE:FUNCTION",
                     help="a user policy factory make_policy(label, perception) -> policy "
                          "(also path/to/file.py:FUNCTION; repeatable); runs beside --methods, "
                          "alone without it")
    _add_selection(run)
    _add_names(run)
    run.add_argument("--seed", type=INDEX,
                     help="the suite's seed, from which each episode's is drawn (default: the "
                          "suite's, 0)")
    run.add_argument("--scene", help="tabletop or clutter")
    run.add_argument("--grasp-planner", choices=["geometric", "learned", "ranked"],
                     help="grasp stage: the geometric planner (default), the GG-CNN or the "
                          "candidate ranker")
    run.add_argument("--deformable", action="store_true", default=None,
                     help="soft produce as MuJoCo flex bodies, crush from deformation")
    _add_workers(run)
    _add_executor(run)
    run.add_argument("--record", action="store_true", help="write a rerun .rrd per episode")
    run.add_argument("--out", type=Path,
                     help="parent folder of run folders (default: $DFGRASP_RUNS_DIR, else ./runs "
                          "in a checkout, else ~/.local/share/dfgrasp/runs)")
    run.add_argument("--limit", type=INDEX, help="run at most N (pending) episodes")
    run.add_argument("--resume", type=Path, metavar="DIR", help="continue the run in DIR")
    run.add_argument("--allow-errors", action="store_true",
                     help="exit 0 even when episodes ended as error (default: exit 1)")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    llm = run.add_argument_group("LLM servers (default: the suite's [llm] table)")
    llm.add_argument("--llm-timeout", type=_positive, metavar="S", dest="llm_timeout_s",
                     help="seconds to wait for one HTTP answer (default 60)")
    llm.add_argument("--llm-attempts", type=COUNT, metavar="N",
                     help="HTTP attempts per request, the first included (default 5)")
    llm.add_argument("--llm-breaker", type=COUNT, metavar="N", dest="llm_breaker_threshold",
                     help="consecutive failures (no answer, HTTP 5xx, a request given up on "
                          "429) after which a model is given up for the run (default 5)")
    llm.add_argument("--no-reachability-check", action="store_false", default=None,
                     dest="llm_check_reachable",
                     help="do not connect to remote models' servers before the run")
    llm.add_argument("--allow-endpoint-change", action="store_true",
                     help="let --resume continue against another base URL, provider or model id")


def _add_runs_tools(sub) -> None:
    rep = sub.add_parser("report", help="tables and plots of a run")
    rep.add_argument("run_dir", type=Path)
    cmp_ = sub.add_parser("compare", help="differences between two runs")
    cmp_.add_argument("run_a", type=Path)
    cmp_.add_argument("run_b", type=Path)
    cmp_.add_argument("--rows", action="store_true",
                      help="episode by episode: rows equal bit for bit, to --rel, or differing")
    cmp_.add_argument("--rel", type=_above(0, or_equal=True), default=1e-9,
                      help="--rows: relative tolerance of float fields (0: bit for bit)")
    cmp_.add_argument("--methods", type=_csv, default=(), help="--rows: only these methods")
    cmp_.add_argument("--show", type=INDEX, default=10,
                      help="--rows: differing rows to print")
    chk = sub.add_parser("check", help="fail when hit or success rate fell below a baseline")
    chk.add_argument("run_dir", type=Path)
    chk.add_argument("--baseline", type=Path, required=True)
    chk.add_argument("--write", action="store_true", help="write the run's rates as the baseline")
    view = sub.add_parser("view", help="open an episode's rerun recording")
    view.add_argument("run_dir", type=Path)
    view.add_argument("episode", nargs="?", help="episode key or a substring of it")
    lst = sub.add_parser("list", help="list produce, models, methods, suites, force laws, "
                                      "estimators, detectors or the stored instances")
    lst.add_argument("what", choices=["produce", "models", "methods", "suites", "force-laws",
                                      "estimators", "detectors", "instances",
                                      "grasp-planners"])


def _add_assets(sub) -> None:
    assets = sub.add_parser("assets", help="produce instances")
    asub = assets.add_subparsers(dest="assets_command", required=True)
    gen = asub.add_parser("generate", help="generate instances and measure reference forces")
    _add_selection(gen, instances=3)
    _add_workers(gen)
    _add_executor(gen)
    imp = asub.add_parser("import", help="turn a scanned mesh (OBJ, PLY, STL, GLB), or a folder "
                                         "of them with --manifest, into instances")
    imp.add_argument("mesh", type=Path, help="a scan, or a folder of scans with --manifest")
    imp.add_argument("--type", dest="type_name", help="the produce type (one scan)")
    imp.add_argument("--mass-g", type=_positive, help="the weighed mass (one scan)")
    imp.add_argument("--name", help="instance name (one scan): letters, digits, - and _")
    imp.add_argument("--manifest", type=Path,
                     help="CSV of the folder's scans: file, type, mass_g (optional), name (optional)")
    imp.add_argument("--units", choices=["m", "cm", "mm", "in"],
                     help="the file's length unit (default: detected from the type's size)")
    imp.add_argument("--force", action="store_true", help="replace earlier imports of the same name")

    per = sub.add_parser("perception", help="volume-estimation report over produce types")
    per.add_argument("--suite", help="the instances of a suite (name or TOML path): real-scans "
                                     "imports the repository's scans on first use")
    _add_selection(per)
    _add_names(per)
    per.add_argument("--out", type=Path, help="report folder (default: <runs>/perception)")
    per.add_argument("--no-depth-noise", action="store_true",
                     help="render exact depth (default: the D435 depth-noise model, as episodes see)")
    per.add_argument("--yaws", type=COUNT, default=1,
                     help="observations of each instance, at yaws drawn from one seed (default "
                          "1; more keep the fewer's yaws and add to them)")


def _add_dataset(sub) -> None:
    data = sub.add_parser("dataset",
                          help="build a training set for a learned stage (volume, grasp)")
    dsub = data.add_subparsers(dest="dataset_command", required=True)
    dvol = dsub.add_parser("volume", help="clouds and true volumes of generated produce")
    dgr = dsub.add_parser("grasp", help="depth crops and simulator-labelled pinch rectangles")
    drk = dsub.add_parser("ranked", help="the ranked planner's candidates from perception, each "
                                         "labelled by its episode")
    for p, seeds in ((dvol, "instance seeds per type (default 10)"),
                     (dgr, "instance seeds per type (default 5; a dataset in --out with fewer "
                           "seeds is extended)"),
                     (drk, "instance seeds per type (default 4)")):
        p.add_argument("--out", type=Path, required=True,
                       help="dataset folder (keep it out of git)")
        _add_selection(p)
        p.add_argument("--seeds", type=COUNT, default={dvol: 10, dgr: 5}.get(p, 4), help=seeds)
        p.add_argument("--seed-base", type=INDEX, help="first instance seed (default 1000)")
        _add_workers(p)
        _add_executor(p)
        p.add_argument("--no-progress", action="store_true", help="no progress bar")
    dvol.add_argument("--placements", type=COUNT, default=8,
                      help="observations per instance: placements and yaws in one scene (default 8)")
    for p, count in ((dgr, 16), (drk, 12)):
        p.add_argument("--scenes", type=_csv, default=("tabletop", "clutter"),
                       help="scenes each instance is placed in (default tabletop,clutter)")
        p.add_argument("--candidates", type=COUNT, default=count,
                       help=f"pinch candidates labelled per observation (default {count})")
    dgr.add_argument("--upgrade", action="store_true",
                     help="add the crops' views to the version 2 dataset in --out (replays it)")


def _add_train(sub) -> None:
    train = sub.add_parser("train", help="train a learned stage: the volume models, the grasp "
                                          "network or the rl-grip controller")
    tsub = train.add_subparsers(dest="train_command", required=True)
    for what, helptext in (("volume", "the learned volume models on a volume dataset"),
                           ("grasp", "the GG-CNN grasp network on a grasp dataset"),
                           ("ranked", "the ranked planner's candidate ranker on a ranked "
                                      "dataset")):
        t = tsub.add_parser(what, help=helptext)
        t.add_argument("--data", type=Path, required=True, help=f"folder from `bench dataset {what}`")
        t.add_argument("--out", type=Path, help="checkpoint path (default: the packaged one)")
        t.add_argument("--epochs", type=COUNT, help="training epochs (default: the config's)")
        t.add_argument("--seed", type=INDEX, default=0, help="default 0")
        if what != "ranked":
            t.add_argument("--loco", action="store_true",
                           help="also leave each category out in turn (8 more trainings)")
        if what == "volume":
            _add_workers(t, "trainings at once (each one thread)")
    grip = tsub.add_parser("grip", help="the rl-grip controller: PPO in the grasp environment "
                                        "on training instances (needs the rl extra)")
    grip.add_argument("--steps", type=COUNT, help="training steps, decisions of 50 ms "
                                                  "(default 400000)")
    grip.add_argument("--seed", type=INDEX, help="default 0")
    grip.add_argument("--workers", type=COUNT,
                      help="training environments, one process each (default 2; part of what "
                           "a training is: the same command gives the same checkpoint)")
    grip.add_argument("--seeds-per-type", type=COUNT,
                      help="training instances per type, seeds 1000.. (default 3)")
    grip.add_argument("--produce", type=_csv, help="produce types (default: all 26)")
    grip.add_argument("--out", type=Path, help="checkpoint path (default: the packaged one)")
    grip.add_argument("--curve", type=Path,
                      help="learning-curve PNG (default: <runs>/grip/learning_curve.png)")
    grip.add_argument("--no-progress", action="store_true", help="no progress bar")


def _add_calibrate(sub) -> None:
    cal = sub.add_parser("calibrate", help="measure the damage model's constants")
    csub = cal.add_subparsers(dest="calibrate_command", required=True)
    dmg = csub.add_parser("damage", help="flex deformation over Hertz per deformable type, "
                                         "written to the file the scoring reads")
    dmg.add_argument("--produce", type=_csv,
                     help="only these deformable types (the file keeps the others' ratios)")
    dmg.add_argument("--seeds", type=COUNT, default=3,
                     help="generated instances per type, seeds 0 .. N-1 (default 3)")
    dmg.add_argument("--out", type=Path,
                     help="ratio file (default: the packaged one, which the scoring reads)")
    _add_workers(dmg)
    dmg.add_argument("--no-progress", action="store_true", help="no progress bar")


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="bench", description=DESCRIPTION)
    sub = ap.add_subparsers(dest="command", required=True)
    for add in (_add_run, _add_runs_tools, _add_assets, _add_dataset, _add_train,
                _add_calibrate):
        add(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    from dfgrasp.bench import commands

    try:
        return commands.dispatch(args)
    except DfgraspError as exc:
        for line in redact(str(exc)).splitlines():  # one line per problem
            print(f"bench: error: {line}", file=sys.stderr)
        return getattr(exc, "exit_code", 2)
    except OSError as exc:  # the disk, a permission: not a bug of ours, so no traceback
        where = f" {exc.filename}" if exc.filename else ""
        print(f"bench: error:{where}: {redact(exc.strerror or str(exc))}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:  # outside a run's own handling (e.g. while generating assets)
        print("bench: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
