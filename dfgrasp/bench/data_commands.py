"""The handlers of the `bench` subcommands that make data: instances and scans (`assets`),
perception reports, training sets, trainings and the damage calibration. Like the other
handlers (``commands.py``), each imports what its command uses inside it."""

from __future__ import annotations

import argparse
import contextlib

from dfgrasp.bench.command_args import (check_learned_checkpoint, cluster_of, instance_names,
                                        narrowing, runs_parent, selection)
from dfgrasp.config import build
from dfgrasp.errors import ConfigError


def cmd_assets(args: argparse.Namespace) -> int:
    from dfgrasp.bench import assets, listing
    from dfgrasp.env.instances import empty_windows, ensure_instances

    if args.assets_command == "generate":
        suite = selection(args)
        cluster = cluster_of(args)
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



def _perception_selection(args: argparse.Namespace):
    """The instances `bench perception` measures: a suite's (``--suite``, its scans imported
    where missing; ``--produce``, ``--categories`` and ``--instances`` narrow it as they do
    `bench run`'s, ``--instance-names`` picks among them), named ones, or generated ones."""
    from dfgrasp.bench.assets import Selection, suite_refs
    from dfgrasp.bench.suite import load_suite
    from dfgrasp.env.instances import generated_refs, named_refs

    if args.suite is not None:
        if args.imported:
            raise ConfigError(f"--suite {args.suite} selects the instances itself; drop "
                              "--imported (--instance-names picks among them)")
        suite = load_suite(args.suite).replace(**narrowing(args))
        if args.instance_names:
            suite = suite.replace(instance_names=args.instance_names)
        return suite_refs(suite, progress=True)
    names = instance_names(args)
    if names is not None:
        return Selection(named_refs(names))
    suite = selection(args)
    return Selection(generated_refs(suite.produce_types(), suite.instances))



def cmd_perception(args: argparse.Namespace) -> int:
    from dfgrasp.bench.perception_report import perception_report
    from dfgrasp.env.instances import ensure
    from dfgrasp.sim.depth_noise import D435

    check_learned_checkpoint()
    selection = _perception_selection(args)
    out = args.out if args.out is not None else runs_parent(None) / "perception"
    refused = tuple((r.name, r.reason) for r in selection.refused)
    table = perception_report(ensure(selection.refs, measure=set()), out,
                              depth_noise=None if args.no_depth_noise else D435, refused=refused,
                              yaws=args.yaws)
    print(table)
    return 0



def cmd_dataset(args: argparse.Namespace) -> int:
    from dfgrasp.learned.dataset import DatasetSpec, build_dataset, build_profile, dataset_meta
    from dfgrasp.produce.generate import TRAINING_SEED_BASE

    suite = selection(args)
    base = TRAINING_SEED_BASE if args.seed_base is None else args.seed_base
    cluster = cluster_of(args)
    if args.dataset_command == "grasp" and args.upgrade:
        from dfgrasp.learned.grasp_data import upgrade_grasp_dataset

        upgrade_grasp_dataset(args.out, workers=args.workers, progress=not args.no_progress)
        print(f"{args.out}: the crops' views added")
        return 0
    if args.dataset_command in ("grasp", "ranked"):
        from dfgrasp.learned.grasp_data import GraspDatasetSpec, build_grasp_dataset
        from dfgrasp.learned.ranked_data import RankedDatasetSpec, build_ranked_dataset

        make, build_fn = {"grasp": (GraspDatasetSpec, build_grasp_dataset),
                          "ranked": (RankedDatasetSpec, build_ranked_dataset)}[args.dataset_command]
        spec = make(tuple(suite.produce_types()), tuple(range(base, base + args.seeds)),
                    scenes=tuple(args.scenes), candidates=args.candidates)
        with cluster or contextlib.nullcontext():
            data, failures = build_fn(args.out, spec, workers=args.workers,
                                      progress=not args.no_progress, cluster=cluster)
        for why in failures:
            print(f"skipped: {why}")
        if args.dataset_command == "ranked":
            print(f"{len(data['seed'])} observations, {len(data['label'])} labelled candidates "
                  f"({int(data['label'].sum())} positive) of {len(spec.types)} types in {args.out}")
        else:
            print(f"{len(data)} crops, {len(data.labels)} labelled pinches "
                  f"({int(data.labels.sum())} positive) of {len(spec.types)} types in {args.out}")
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
        curve = args.curve if args.curve is not None else (runs_parent(None) / "grip"
                                                           / "learning_curve.png")
        print(train_grip_command(cfg, args.out, curve, progress=not args.no_progress))
        return 0
    if args.train_command == "ranked":
        from dfgrasp.learned.ranked_net import train_ranked_command

        print(train_ranked_command(args.data, args.out, epochs=args.epochs, seed=args.seed))
        return 0
    if args.train_command == "grasp":
        from dfgrasp.learned.grasp_net import train_grasp_command

        print(train_grasp_command(args.data, args.out, epochs=args.epochs, seed=args.seed,
                                  loco=args.loco))
        return 0

    print(train_command(args.data, args.out, epochs=args.epochs, seed=args.seed, loco=args.loco,
                        workers=args.workers))
    return 0



def cmd_calibrate(args: argparse.Namespace) -> int:
    from dfgrasp.env import damage_calibration as cal
    from dfgrasp.scoring.damage import RATIOS_FILE, read_ratios

    cal.check_types(args.produce)
    out = args.out or RATIOS_FILE
    before = read_ratios(out) if out.exists() else {}
    readings = cal.calibrate(list(args.produce) if args.produce else None, args.seeds,
                             args.workers, progress=not args.no_progress)
    cal.write_ratios(readings, args.seeds, out)
    print(cal.summary(readings, before))
    print(f"written to {out}")
    return 0
