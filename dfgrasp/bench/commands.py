"""The handlers behind each `bench` subcommand: build the configuration, call the bench modules."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
from pathlib import Path

from dfgrasp.config import build, override
from dfgrasp.errors import ConfigError

ERRORED_EXIT = 1  # `bench run`: the run ended but some episodes have outcome "error"
EXIT_UNREACHABLE = 3  # a model's server stopped answering and its circuit breaker opened


def dispatch(args: argparse.Namespace) -> int:
    handler = {
        "run": cmd_run, "report": cmd_report, "compare": cmd_compare, "check": cmd_check,
        "view": cmd_view, "list": cmd_list, "assets": cmd_assets, "perception": cmd_perception,
        "dataset": cmd_dataset, "train": cmd_train,
    }[args.command]
    return handler(args)


def _overrides(args: argparse.Namespace) -> dict:
    mapping = {
        "models": "models", "methods": "methods", "force_laws": "force_laws",
        "produce": "produce", "categories": "categories", "instances": "instances",
        "seed": "seed", "scene": "scene", "deformable": "deformable",
    }
    out = {field: getattr(args, name) for name, field in mapping.items()
           if getattr(args, name, None) is not None}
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
    from dfgrasp.reasoning.models.breaker import is_unreachable_row
    from dfgrasp.redact import redact

    if not result.unreachable:
        return None
    rows = [r for r in read_rows(run_dir) if is_unreachable_row(r)]
    for model, reason in result.unreachable.items():
        count = sum(r["model"] == model for r in rows)
        line = (f"bench: error: {reason}; {count} episodes of {model} recorded as error; once "
                f"the server answers, `bench run --resume {run_dir}` runs them again")
        print(redact(line), file=sys.stderr)
    return EXIT_UNREACHABLE


def _runs_parent(out: Path | None) -> Path:
    """``--out``, else the default runs folder; checked writable before any work starts."""
    from dfgrasp.paths import RUNS_VAR, runs_dir, writable

    return writable(out if out is not None else runs_dir(), RUNS_VAR if out is None else "--out")


def _instance_names(args: argparse.Namespace) -> tuple[str, ...] | None:
    """``--instance-names`` or ``--imported`` as names; None when neither was given."""
    from dfgrasp.env.instances import imported_names
    from dfgrasp.paths import produce_dir

    if not (args.instance_names or args.imported):
        return None
    given = [f"--{k}" for k in ("produce", "categories", "instances") if getattr(args, k)]
    if given:
        raise ConfigError(f"{'--imported' if args.imported else '--instance-names'} selects the "
                          f"instances itself; drop {', '.join(given)}")
    if args.instance_names:
        return args.instance_names
    names = imported_names()
    if not names:
        raise ConfigError(f"--imported: no imported instance in {produce_dir()}; import scans "
                          "with `bench assets import`")
    return names


def _selection(args: argparse.Namespace):
    """The suite of ``--produce``, ``--categories`` and ``--instances`` (the suite's defaults for
    those not given), checked like a suite file."""
    from dfgrasp.bench.suite import Suite

    given = {k: getattr(args, k) for k in ("produce", "categories", "instances")
             if getattr(args, k, None) is not None}
    return build(Suite, given, where="command line")


def _check_learned_checkpoint() -> None:
    """Perception runs every volume estimator, the learned ones too: refuse a missing or
    incompatible checkpoint before any work starts (the error names the rebuild command)."""
    from dfgrasp.learned.estimator import loaded_models

    loaded_models()


def cmd_run(args: argparse.Namespace) -> int:
    from dfgrasp.bench import runner
    from dfgrasp.bench.report import write_report
    from dfgrasp.bench.suite import load_suite, suite_of_run

    overrides = _overrides(args)
    options = dict(workers=args.workers, limit=args.limit, record=args.record,
                   progress=not args.no_progress, executor=args.executor,
                   ray_address=args.ray_address,
                   allow_endpoint_change=args.allow_endpoint_change)
    names = _instance_names(args)
    if names is not None:
        overrides["instance_names"] = names
    _check_learned_checkpoint()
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
        if "produce" in overrides:
            overrides.setdefault("categories", ())
        if planner is not None:
            overrides["perception"] = dataclasses.replace(suite.perception, grasp_planner=planner)
        suite = suite.replace(**overrides)
        target = dict(out=_runs_parent(args.out))
    if suite.perception.grasp_planner == "learned":
        from dfgrasp.learned.grasp_net import load

        load()  # a missing checkpoint is refused with the commands that build it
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
    from dfgrasp.bench.compare import compare_runs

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


def _cluster(args: argparse.Namespace):
    """The Ray cluster ``--executor ray [--ray-address]`` names (not started yet), or None."""
    from dfgrasp.bench.runner import cluster_for
    from dfgrasp.bench.suite import ExecutorSettings

    settings = build(ExecutorSettings, dict(kind=args.executor or "process",
                                            address=args.ray_address or ""), where="command line")
    return cluster_for(settings, args.workers)


def cmd_assets(args: argparse.Namespace) -> int:
    from dfgrasp.bench import assets, listing
    from dfgrasp.env.instances import empty_windows, ensure_instances

    if args.assets_command == "generate":
        suite = _selection(args)
        cluster = _cluster(args)
        with cluster or contextlib.nullcontext():
            instances = ensure_instances(suite.produce_types(), suite.instances,
                                         workers=args.workers, cluster=cluster)
        print(listing.instance_table(instances))
        problems = empty_windows(instances)
        for p in problems:
            print(f"empty safe window: {p.instance}: {p.problem} "
                  f"(F_min {p.ref_force_n}, F_crush {p.crush_force_n:.2f} N)")
        return 0
    if args.manifest is not None:
        return _import_manifest(args)
    if args.mesh.is_dir():
        raise ConfigError(f"{args.mesh} is a folder: pass --manifest scans.csv (columns file, type, "
                          "mass_g, name) to import the scans in it")
    if args.type_name is None:
        raise ConfigError("--type is required to import one scan (`bench list produce` lists them)")
    inst = assets.import_scan(args.mesh, args.type_name, mass_g=args.mass_g, name=args.name,
                              units=args.units, force=args.force)
    _print_import(inst)
    print(listing.instance_table([inst]))
    print(inst.name)
    return 0


def _print_import(inst) -> None:
    """The unit assumed and the size, size warnings, and why a safe window is empty."""
    from dfgrasp.env.instances import empty_windows
    from dfgrasp.produce.store import read_meta

    info = read_meta(inst.directory)["import"]
    print(f"{inst.name}: {info['size']}; colours: {info['colour']}")
    for warning in info.get("warnings", []):
        print(f"warning: {inst.name}: {warning}")
    for p in empty_windows([inst]):
        print(f"empty safe window: {p.instance}: {p.problem}; F_crush {p.crush_force_n:.2f} N. "
              "Imported, but no planned force can succeed on it in a run")


def _import_manifest(args: argparse.Namespace) -> int:
    from dfgrasp.bench import assets, listing
    from dfgrasp.produce import manifest

    given = [f"--{k.replace('_', '-')}" for k in ("type_name", "mass_g", "name")
             if getattr(args, k) is not None]
    if given:
        raise ConfigError(f"with --manifest each row gives file, type, mass_g and name; drop "
                          f"{', '.join(given).replace('--type-name', '--type')}")
    if not args.mesh.is_dir():
        raise ConfigError(f"{args.mesh} is not a folder; with --manifest pass the scans' folder")

    def report(outcome) -> None:
        row = outcome.row
        if outcome.instance is None:
            print(f"refused: {row.file.name} (line {row.line}): {outcome.refusal}")
        else:
            print(f"imported: {row.file.name} (line {row.line}) as {outcome.instance.name}")
            _print_import(outcome.instance)

    def import_row(row: manifest.ManifestRow):
        return assets.import_scan(row.file, row.type_name, row.mass_g, row.name,
                                  units=args.units, force=args.force)

    outcomes = manifest.import_manifest(args.manifest, args.mesh, import_row, on_row=report)
    done = [o.instance for o in outcomes if o.instance is not None]
    if done:
        print(listing.instance_table(done))
    print(f"{len(done)} imported, {len(outcomes) - len(done)} refused, of {len(outcomes)} rows "
          f"in {args.manifest}")
    return 0 if len(done) == len(outcomes) else 1


def cmd_perception(args: argparse.Namespace) -> int:
    from dfgrasp.bench.perception_report import perception_report
    from dfgrasp.env.instances import ensure, generated_refs, named_refs
    from dfgrasp.sim.depth_noise import D435

    names = _instance_names(args)
    if names is None:
        suite = _selection(args)
        refs = generated_refs(suite.produce_types(), suite.instances)
    else:
        refs = named_refs(names)
    out = args.out if args.out is not None else _runs_parent(None) / "perception"
    _check_learned_checkpoint()
    table = perception_report(ensure(refs), out, depth_noise=None if args.no_depth_noise else D435)
    print(table)
    return 0


def cmd_dataset(args: argparse.Namespace) -> int:
    from dfgrasp.learned.dataset import DatasetSpec, build_dataset, build_profile, dataset_meta
    from dfgrasp.produce.generate import TRAINING_SEED_BASE

    suite = _selection(args)
    base = TRAINING_SEED_BASE if args.seed_base is None else args.seed_base
    cluster = _cluster(args)
    if args.dataset_command == "grasp" and args.upgrade:
        from dfgrasp.learned.grasp_data import upgrade_grasp_dataset

        upgrade_grasp_dataset(args.out, workers=args.workers, progress=not args.no_progress)
        print(f"{args.out}: the crops' views added")
        return 0
    if args.dataset_command == "grasp":
        from dfgrasp.learned.grasp_data import GraspDatasetSpec, build_grasp_dataset

        spec = GraspDatasetSpec(tuple(suite.produce_types()), tuple(range(base, base + args.seeds)),
                                scenes=tuple(args.scenes), candidates=args.candidates)
        with cluster or contextlib.nullcontext():
            grasps, failures = build_grasp_dataset(args.out, spec, workers=args.workers,
                                                   progress=not args.no_progress, cluster=cluster)
        for why in failures:
            print(f"skipped: {why}")
        print(f"{len(grasps)} crops, {len(grasps.labels)} labelled pinches "
              f"({int(grasps.labels.sum())} positive) of {len(spec.types)} types in {args.out}")
        return 0
    spec = DatasetSpec(tuple(suite.produce_types()), tuple(range(base, base + args.seeds)),
                       args.placements)
    with cluster or contextlib.nullcontext():
        data, failures = build_dataset(args.out, spec, workers=args.workers,
                                       progress=not args.no_progress, cluster=cluster)
    for why in failures:
        print(f"skipped: {why}")
    print(f"{len(data)} observations of {len(spec.types)} types in {args.out}")
    print(build_profile(dataset_meta(args.out)))
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    from dfgrasp.learned.train import train_command

    if args.train_command == "grip":
        from dfgrasp.learned.grip.train import GripTrainConfig, train_grip_command

        given = {k: getattr(args, k) for k in ("steps", "seed", "workers", "seeds_per_type",
                                               "produce") if getattr(args, k) is not None}
        cfg = build(GripTrainConfig, given, where="bench train grip")
        curve = args.curve if args.curve is not None else (_runs_parent(None) / "grip"
                                                           / "learning_curve.png")
        print(train_grip_command(cfg, args.out, curve, progress=not args.no_progress))
        return 0
    if args.train_command == "grasp":
        from dfgrasp.learned.grasp_net import train_grasp_command

        print(train_grasp_command(args.data, args.out, epochs=args.epochs, seed=args.seed,
                                  loco=args.loco))
        return 0

    print(train_command(args.data, args.out, epochs=args.epochs, seed=args.seed, loco=args.loco,
                        workers=args.workers))
    return 0
