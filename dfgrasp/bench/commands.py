"""The handlers behind each `bench` subcommand: build the configuration, call the bench modules.

Each handler imports the modules its command uses inside it: a command then loads only what
it needs (importing this module takes 0.55 s; with every handler's imports, the simulator,
torch and open3d among them, 8.8 s: `python -c "import dfgrasp.bench.commands"` against the
same with `dfgrasp.bench.runner`, `.report`, `.check`, `.perception_report`, `dfgrasp.viz.view`
and `dfgrasp.learned.estimator`, on the loaded 2-core machine)."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from dfgrasp.bench.command_args import (check_learned_checkpoint, instance_names, narrowing,
                                        runs_parent)
from dfgrasp.bench.data_commands import (cmd_assets, cmd_calibrate, cmd_dataset, cmd_perception,
                                         cmd_train)
from dfgrasp.config import override
from dfgrasp.errors import ConfigError

ERRORED_EXIT = 1  # `bench run`: the run ended but some episodes have outcome "error"
EXIT_UNREACHABLE = 3  # a model's server stopped answering and its circuit breaker opened


def dispatch(args: argparse.Namespace) -> int:
    handler = {
        "run": cmd_run, "report": cmd_report, "compare": cmd_compare, "check": cmd_check,
        "view": cmd_view, "list": cmd_list, "assets": cmd_assets, "perception": cmd_perception,
        "dataset": cmd_dataset, "train": cmd_train, "calibrate": cmd_calibrate,
    }[args.command]
    return handler(args)


def _overrides(args: argparse.Namespace) -> dict:
    mapping = {
        "models": "models", "methods": "methods", "force_laws": "force_laws",
        "seed": "seed", "scene": "scene", "deformable": "deformable",
    }
    out = {field: getattr(args, name) for name, field in mapping.items()
           if getattr(args, name, None) is not None} | narrowing(args)
    if getattr(args, "policy", None):  # user policies run as methods named policy:PATH
        from dfgrasp.methods.base import POLICY_PREFIX

        out["methods"] = (*out.get("methods", ()), *(POLICY_PREFIX + p for p in args.policy))
    return out


def _llm_settings(args: argparse.Namespace, suite):
    """The suite with the --llm-* flags applied (allowed on --resume: they decide no answer)."""
    fields = ("timeout_s", "attempts", "breaker_threshold", "check_reachable")
    changes = {f: getattr(args, f"llm_{f}") for f in fields
               if getattr(args, f"llm_{f}", None) is not None}
    if not changes:
        return suite
    return suite.replace(llm=override(suite.llm, where="--llm-*", **changes))


def _unreachable_exit(result, run_dir: Path) -> int | None:
    """One line per model whose breaker opened, and the exit status; None if none did."""
    import sys

    from dfgrasp.bench.results import read_rows
    from dfgrasp.redact import redact

    if not result.unreachable:
        return None
    rows = [r for r in read_rows(run_dir) if r.model_unreachable]
    for model, reason in result.unreachable.items():
        count = sum(r.model == model for r in rows)
        line = (f"bench: error: {reason}; {count} episodes of {model} recorded as error; once "
                f"the server answers, `bench run --resume {run_dir}` runs them again")
        print(redact(line), file=sys.stderr)
    return EXIT_UNREACHABLE


def cmd_run(args: argparse.Namespace) -> int:
    from dfgrasp.bench import runner
    from dfgrasp.bench.report import write_report
    from dfgrasp.bench.suite import load_suite, suite_of_run

    overrides = _overrides(args)
    options = dict(workers=args.workers, limit=args.limit, record=args.record,
                   progress=not args.no_progress, executor=args.executor,
                   ray_address=args.ray_address,
                   allow_endpoint_change=args.allow_endpoint_change)
    names = instance_names(args)
    if names is not None:
        overrides["instance_names"] = names
    check_learned_checkpoint()
    planner = getattr(args, "grasp_planner", None)
    if args.resume is not None:
        given = [*("--" + k.replace("_", "-") for k in overrides),
                 *(flag for flag, value in (("--suite", args.suite), ("--out", args.out),
                                            ("--grasp-planner", planner))
                   if value is not None)]
        if given:
            raise ConfigError(f"--resume continues {args.resume} with its own suite and "
                              f"folder; drop {', '.join(given)}")
        suite = suite_of_run(args.resume)
        target = dict(run_dir=args.resume)
    else:
        suite = load_suite(args.suite or "default")
        if planner is not None:
            overrides["perception"] = dataclasses.replace(suite.perception, grasp_planner=planner)
        suite = suite.replace(**overrides)
        target = dict(out=runs_parent(args.out))
    if suite.perception.grasp_planner == "learned":
        from dfgrasp.learned.grasp_net import load

        load()  # a missing checkpoint is refused with the commands that build it
    if suite.perception.grasp_planner == "ranked":
        from dfgrasp.learned.ranked_net import load as load_ranker

        load_ranker()
    result = runner.run(_llm_settings(args, suite), **target, **options)
    run_dir = result.run_dir
    print(f"{result.written} episodes written, {result.skipped} already done, in {run_dir}")
    if result.interrupted:
        print(f"interrupted; continue with: bench run --resume {run_dir}")
        return 128 + result.interrupted
    report = write_report(run_dir)
    print(report.summary_text)
    print(f"report: {report.markdown}")
    status = _unreachable_exit(result, run_dir)
    if status is not None:
        return status
    if report.errors and not args.allow_errors:
        print(f"exit status {ERRORED_EXIT}: {report.errors} episode(s) ended as error "
              "(--allow-errors accepts them)")
        return ERRORED_EXIT
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from dfgrasp.bench.report import write_report

    report = write_report(args.run_dir)
    print(report.summary_text)
    print(f"report: {report.markdown}")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    from dfgrasp.bench.compare import compare_rows, compare_runs

    if args.rows:
        print(compare_rows(args.run_a, args.run_b, args.rel, tuple(args.methods), args.show))
    else:
        print(compare_runs(args.run_a, args.run_b))
    return 0


def cmd_check(args: argparse.Namespace) -> int:
    from dfgrasp.bench.check import NOT_COMPARABLE, check_run, write_baseline

    if args.write:
        write_baseline(args.run_dir, args.baseline)
        print(f"baseline written to {args.baseline}")
        return 0
    result = check_run(args.run_dir, args.baseline)
    print(result.text)
    if not result.comparable:
        return NOT_COMPARABLE
    return 0 if result.passed else 1


def cmd_view(args: argparse.Namespace) -> int:
    from dfgrasp.viz.view import view_episode

    # no episode given: every recording matches, so the only one opens or the choice is listed
    return view_episode(args.run_dir, args.episode or "")


def cmd_list(args: argparse.Namespace) -> int:
    from dfgrasp.bench import listing

    print(listing.LISTINGS[args.what]())
    return 0
