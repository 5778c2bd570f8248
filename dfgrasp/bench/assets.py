"""The benchmark's produce set: which instances a suite runs, and scans imported into the store.

Making instances and measuring their reference forces is the environment layer's
(:mod:`dfgrasp.env.instances`); this module picks a suite's instances and imports scans (one
file, or a folder with a manifest), measuring each one's F_min as it comes in.
"""

from __future__ import annotations

from pathlib import Path

from dfgrasp.env.instances import InstanceRef, generated_refs, measure_reference, named_refs
from dfgrasp.errors import ConfigError
from dfgrasp.produce.catalog import catalog
from dfgrasp.produce.importer import import_mesh
from dfgrasp.sim import deformable
from dfgrasp.types import ProduceInstance


def suite_refs(suite, root: Path | None = None) -> list[InstanceRef]:
    """The instances a suite runs: its ``instance_names``, else ``instances`` per type."""
    if not suite.instance_names:
        return generated_refs(suite.produce_types(), suite.instances, root)
    refs = named_refs(suite.instance_names, root)
    if suite.deformable:
        rigid = [r.name for r in refs if not deformable.supports(r.produce)]
        if rigid:
            raise ConfigError(
                f"a deformable suite needs types with a deformable variant; {', '.join(rigid)} "
                "ha(s) none (those that do: "
                + ", ".join(n for n in catalog() if deformable.supports(n)) + ")"
            )
    return refs


def import_scan(path: Path, type_name: str, mass_g: float | None = None, name: str | None = None,
                root: Path | None = None, units: str | None = None,
                force: bool = False) -> ProduceInstance:
    """Import one scan and measure its reference force (see ``produce.importer.import_mesh``)."""
    inst = import_mesh(path, type_name, mass_g=mass_g, name=name, root=root, units=units,
                       force=force)
    return measure_reference(inst.directory)
