"""The handlers behind each `bench` subcommand: build the configuration, call the bench modules."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from dfgrasp.errors import ConfigError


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
    return {field: getattr(args, name) for name, field in mapping.items()
            if getattr(args, name, None) is not None}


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
    _check_learned_checkpoint()
    planner = getattr(args, "grasp_planner", None)
    if args.resume is not None:
        if overrides:
            raise ConfigError(
                f"--resume continues {args.resume} with its own suite; drop "
                f"{', '.join('--' + k.replace('_', '-') for k in overrides)}"
            )
        suite = suite_of_run(args.resume)
        run_dir = args.resume
    else:
        suite = load_suite(args.suite)
        if "produce" in overrides:
            overrides.setdefault("categories", ())
        if planner is not None:
            overrides["perception"] = dataclasses.replace(suite.perception, grasp_planner=planner)
        suite = suite.replace(**overrides)
        run_dir = runner.new_run_dir(args.out, suite)
    if suite.perception.grasp_planner == "learned":
        from dfgrasp.learned.grasp_net import load

        load()  # a missing checkpoint is refused with the commands that build it
    result = runner.run(suite, run_dir, workers=args.workers, limit=args.limit,
                        record=args.record, progress=not args.no_progress)
    print(f"{result.written} episodes written, {result.skipped} already done, in {run_dir}")
    if result.interrupted:
        print(f"interrupted; continue with: bench run --resume {run_dir}")
        return 130
    report = write_report(run_dir)
    print(report.summary_text)
    print(f"report: {report.markdown}")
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
    from dfgrasp.bench.check import check_run, write_baseline

    if args.write:
        write_baseline(args.run_dir, args.baseline)
        print(f"baseline written to {args.baseline}")
        return 0
    result = check_run(args.run_dir, args.baseline)
    print(result.text)
    return 0 if result.passed else 1


def cmd_view(args: argparse.Namespace) -> int:
    from dfgrasp.viz.view import view_episode

    # no episode given: every recording matches, so the only one opens or the choice is listed
    return view_episode(args.run_dir, args.episode or "")


def cmd_list(args: argparse.Namespace) -> int:
    from dfgrasp.bench import listing

    print(listing.LISTINGS[args.what]())
    return 0


def cmd_assets(args: argparse.Namespace) -> int:
    from dfgrasp.bench import assets, listing

    if args.assets_command == "generate":
        from dfgrasp.bench.suite import Suite

        suite = Suite(produce=args.produce or (), categories=args.categories or ()).validate()
        instances = assets.ensure_instances(suite.produce_types(), args.instances,
                                            workers=args.workers)
        print(listing.instance_table(instances))
        problems = assets.empty_windows(instances)
        for p in problems:
            print(f"empty safe window: {p.instance}: {p.problem} "
                  f"(F_min {p.ref_force_n}, F_crush {p.crush_force_n:.2f} N)")
        return 0
    from dfgrasp.produce.importer import import_mesh

    inst = import_mesh(args.mesh, args.type_name, mass_g=args.mass_g, name=args.name)
    inst = assets.measure_reference(inst.directory)
    print(listing.instance_table([inst]))
    print(inst.name)
    return 0


def cmd_perception(args: argparse.Namespace) -> int:
    from dfgrasp.bench.assets import ensure_instances
    from dfgrasp.bench.perception_report import perception_report
    from dfgrasp.bench.suite import Suite

    suite = Suite(produce=args.produce or (), categories=args.categories or ()).validate()
    _check_learned_checkpoint()
    instances = ensure_instances(suite.produce_types(), args.instances or 3)
    table = perception_report(instances, Path(args.out))
    print(table)
    return 0


def cmd_dataset(args: argparse.Namespace) -> int:
    from dfgrasp.bench.suite import Suite
    from dfgrasp.learned.dataset import SEED_BASE, DatasetSpec, build_dataset

    suite = Suite(produce=args.produce or (), categories=args.categories or ()).validate()
    base = SEED_BASE if args.seed_base is None else args.seed_base
    if args.dataset_command == "grasp":
        from dfgrasp.learned.grasp_data import GraspDatasetSpec, build_grasp_dataset

        spec = GraspDatasetSpec(tuple(suite.produce_types()), tuple(range(base, base + args.seeds)),
                                scenes=tuple(args.scenes), candidates=args.candidates)
        grasps, failures = build_grasp_dataset(args.out, spec, workers=args.workers,
                                               progress=not args.no_progress)
        for why in failures:
            print(f"skipped: {why}")
        print(f"{len(grasps)} crops, {len(grasps.labels)} labelled pinches "
              f"({int(grasps.labels.sum())} positive) of {len(spec.types)} types in {args.out}")
        return 0
    spec = DatasetSpec(tuple(suite.produce_types()), tuple(range(base, base + args.seeds)),
                       args.placements)
    data, failures = build_dataset(args.out, spec, workers=args.workers,
                                   progress=not args.no_progress)
    for why in failures:
        print(f"skipped: {why}")
    print(f"{len(data)} observations of {len(spec.types)} types in {args.out}")
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    from dfgrasp.learned.train import train_command

    if args.train_command == "grasp":
        from dfgrasp.learned.grasp_net import train_grasp_command

        print(train_grasp_command(args.data, args.out, epochs=args.epochs, seed=args.seed,
                                  loco=args.loco))
        return 0

    print(train_command(args.data, args.out, epochs=args.epochs, seed=args.seed, loco=args.loco,
                        workers=args.workers))
    return 0
