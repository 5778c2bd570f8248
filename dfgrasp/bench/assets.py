"""The benchmark's produce set: which instances a suite runs, and scans imported into the store.

Making instances and measuring their reference forces is the environment layer's
(:mod:`dfgrasp.env.instances`); this module picks a suite's instances and imports scans (one
file, or a folder with a manifest), measuring each one's F_min as it comes in.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from dfgrasp.env.instances import InstanceRef, generated_refs, measure_reference, named_refs
from dfgrasp.errors import ConfigError, DfgraspError
from dfgrasp.produce.catalog import catalog
from dfgrasp.produce.importer import import_mesh
from dfgrasp.produce.store import read_meta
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


MANIFEST_COLUMNS = ("file", "type", "mass_g", "name")  # file and type required


@dataclass(frozen=True)
class ManifestRow:
    line: int  # in the manifest file, for the report
    file: Path
    type_name: str
    mass_g: float | None
    name: str | None


@dataclass(frozen=True)
class ImportOutcome:
    row: ManifestRow
    instance: ProduceInstance | None  # None: refused
    message: str  # the unit and size line, or why it was refused


def read_manifest(manifest: Path, folder: Path) -> list[ManifestRow]:
    """The rows of a scans manifest (CSV: file, type, mass_g optional, name optional).

    A malformed file (no header, unknown or missing columns) is an error before any import;
    a bad value in a row is that row's problem, reported when it is imported.
    """
    import csv

    try:
        with Path(manifest).open(newline="") as fh:
            reader = csv.DictReader(fh)
            columns = [c.strip() for c in reader.fieldnames or []]
            raw = [(reader.line_num, {k.strip(): (v or "").strip() for k, v in r.items() if k})
                   for r in reader]
    except FileNotFoundError:
        raise ConfigError(f"manifest {manifest} does not exist") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"manifest {manifest} is not a text CSV file ({exc})") from None
    unknown = [c for c in columns if c not in MANIFEST_COLUMNS]
    missing = [c for c in ("file", "type") if c not in columns]
    if unknown or missing:
        raise ConfigError(f"manifest {manifest}: columns are {', '.join(MANIFEST_COLUMNS)} "
                          f"(file and type required); missing: {', '.join(missing) or 'none'}, "
                          f"unknown: {', '.join(unknown) or 'none'}")
    rows = []
    for line, r in raw:
        mass = r.get("mass_g") or None
        rows.append(ManifestRow(line, Path(folder) / r["file"], r["type"],
                                mass if mass is None else _mass(mass), r.get("name") or None))
    return rows


def _mass(text: str) -> float | str:
    try:
        return float(text)
    except ValueError:
        return text  # reported as the row's problem when it is imported


def import_scan(path: Path, type_name: str, mass_g: float | None = None, name: str | None = None,
                root: Path | None = None, units: str | None = None,
                force: bool = False) -> ProduceInstance:
    """Import one scan and measure its reference force (see ``produce.importer.import_mesh``)."""
    inst = import_mesh(path, type_name, mass_g=mass_g, name=name, root=root, units=units,
                       force=force)
    return measure_reference(inst.directory)


def import_manifest(manifest: Path, folder: Path, root: Path | None = None,
                    units: str | None = None, force: bool = False,
                    on_row=None) -> list[ImportOutcome]:
    """Import every row of a manifest, refusing bad rows with the reason and going on."""
    outcomes = []
    for row in read_manifest(manifest, folder):
        try:
            if isinstance(row.mass_g, str):
                raise ConfigError(f"mass_g {row.mass_g!r} is not a number (grams, or empty)")
            inst = import_scan(row.file, row.type_name, row.mass_g, row.name, root, units, force)
            outcome = ImportOutcome(row, inst, read_meta(inst.directory)["import"]["size"])
        except DfgraspError as exc:
            outcome = ImportOutcome(row, None, str(exc))
        outcomes.append(outcome)
        if on_row is not None:
            on_row(outcome)
    return outcomes
