"""What the deformable studies share: the types `--produce` keeps, and running the parts a
command line names (`deformable_speed.py`, `deformable_accuracy.py`)."""

from __future__ import annotations

import argparse
import tempfile
from collections.abc import Callable
from pathlib import Path

from dfgrasp.env.flex_probes import probe_instance
from dfgrasp.produce import elastic
from dfgrasp.produce.generate import generate_set

# "generated": the type's generated instance (seed 0) instead of a probe; the generated
# mushroom's cap hangs over its gills, so its flex is filled by TetGen, not fanned
CONVERGENCE_PROBES = (("strawberry", "ellipsoid"), ("tomato", "ellipsoid"),
                      ("watermelon-flesh", "box"), ("button-mushroom", "mushroom"),
                      ("button-mushroom", "generated"))

def wanted(produce: str, produce_only: str | None) -> bool:
    """Whether --produce (comma-separated types; None: all) keeps ``produce``."""
    return not produce_only or produce in produce_only.split(",")


def deformable_types(produce_only: str | None) -> list[str]:
    return [t for t in elastic.deformable_types() if wanted(t, produce_only)]


def run_parts(doc: str, parts: dict[str, Callable], argv: list[str]) -> None:
    """Run the ``--parts`` named (default: all), each in one scratch folder; those that take
    a type selection get ``--produce``."""
    by_type = [name for name, fn in parts.items() if "produce_only" in fn.__code__.co_varnames]
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("--parts", default=",".join(parts),
                        help=f"comma-separated, from {', '.join(parts)}")
    parser.add_argument("--produce", default=None,
                        help=f"{', '.join(by_type)}: only these types (comma-separated)")
    args = parser.parse_args(argv)
    unknown = [p for p in args.parts.split(",") if p not in parts]
    if unknown:
        parser.error(f"unknown part(s) {', '.join(unknown)}; known: {', '.join(parts)}")
    with tempfile.TemporaryDirectory(prefix="dfgrasp-probes-") as tmp:
        for part in args.parts.split(","):
            if part in by_type:
                parts[part](Path(tmp), args.produce)
            else:
                parts[part](Path(tmp))


def convergence_instances(root: Path, produce_only: str | None = None) -> list:
    return [generate_set([produce], [0], root=root, progress=False)[0] if shape == "generated"
            else probe_instance(produce, root, shape)
            for produce, shape in CONVERGENCE_PROBES if wanted(produce, produce_only)]
