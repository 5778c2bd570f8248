"""What several `bench` subcommands read from their arguments: the instance selection, the
runs folder, the Ray cluster, and the learned checkpoint every perception needs. Each imports
what it uses inside it, as the handlers do (``commands.py``)."""

from __future__ import annotations

import argparse
from pathlib import Path

from dfgrasp.config import build
from dfgrasp.errors import ConfigError


def runs_parent(out: Path | None) -> Path:
    """``--out``, else the default runs folder; checked writable before any work starts."""
    from dfgrasp.paths import RUNS_VAR, runs_dir, writable

    return writable(out if out is not None else runs_dir(), RUNS_VAR if out is None else "--out")



def instance_names(args: argparse.Namespace) -> tuple[str, ...] | None:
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



def narrowing(args: argparse.Namespace) -> dict:
    """``--produce``, ``--categories`` and ``--instances`` as the suite fields they replace: types
    given replace the suite's categories too, categories given its types."""
    out = {k: getattr(args, k) for k in ("produce", "categories", "instances")
           if getattr(args, k, None) is not None}
    if "produce" in out:
        out.setdefault("categories", ())
    if "categories" in out:
        out.setdefault("produce", ())
    return out


def selection(args: argparse.Namespace):
    """The suite of ``--produce``, ``--categories`` and ``--instances`` (the suite's defaults for
    those not given), checked like a suite file."""
    from dfgrasp.bench.suite import Suite

    return build(Suite, narrowing(args), where="command line")



def check_learned_checkpoint() -> None:
    """Perception runs every volume estimator, the learned ones too: refuse a missing or
    incompatible checkpoint before any work starts (the error names the rebuild command)."""
    from dfgrasp.learned.estimator import loaded_models

    loaded_models()



def cluster_of(args: argparse.Namespace):
    """The Ray cluster ``--executor ray [--ray-address]`` names (not started yet), or None."""
    from dfgrasp.bench.runner import cluster_for
    from dfgrasp.bench.suite import ExecutorSettings

    settings = build(ExecutorSettings, dict(kind=args.executor or "process",
                                            address=args.ray_address or ""), where="command line")
    return cluster_for(settings, args.workers)
