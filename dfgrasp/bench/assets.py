"""The benchmark's produce set: which instances a suite runs, and scans imported into the store.

Making instances and measuring their reference forces is the environment layer's
(:mod:`dfgrasp.env.instances`); this module picks a suite's instances and imports scans (one
file, or a folder with a manifest), measuring each one's F_min as it comes in.

A suite with a ``scans`` manifest (the ``real-scans`` suite: ``data/scans/scans.csv``) runs its
rows: each is imported on first use, and reused after from the store when the store's instance
of that name is the same scan (file contents, type and mass). A row that cannot be imported is
kept as a :class:`Refused` with its reason, for the run's report.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from dfgrasp.env.instances import InstanceRef, generated_refs, measure_reference, named_refs
from dfgrasp.errors import ConfigError, MeshImportError, UnknownNameError
from dfgrasp.paths import produce_dir, scans_manifest
from dfgrasp.produce import store
from dfgrasp.produce.catalog import catalog
from dfgrasp.produce.importer import import_mesh, scan_digest
from dfgrasp.produce.manifest import ManifestRow, import_rows, read_manifest
from dfgrasp.readers import shown
from dfgrasp.sim import deformable
from dfgrasp.types import ProduceInstance


@dataclass(frozen=True)
class Refused:
    """A row of a suite's scans manifest that does not run, and why."""

    name: str
    produce: str
    file: str  # as the manifest names it, inside its folder
    line: int
    reason: str


@dataclass(frozen=True)
class Selection:
    """The instances a suite runs, and the scans of its manifest that were refused."""

    refs: list[InstanceRef]
    refused: tuple[Refused, ...] = ()


def _check_deformable(suite, types: dict[str, str]) -> None:
    """``types``: instance name -> type; a deformable suite needs a flex variant of each."""
    rigid = [name for name, produce in types.items() if not deformable.supports(produce)]
    if suite.deformable and rigid:
        raise ConfigError(
            f"a deformable suite needs types with a deformable variant; {', '.join(rigid)} "
            "ha(s) none (those that do: "
            + ", ".join(n for n in catalog() if deformable.supports(n)) + ")"
        )


def suite_refs(suite, root: Path | None = None, progress: bool = False) -> Selection:
    """The instances a suite runs: its ``scans`` (imported where the store lacks them), else its
    ``instance_names``, else ``instances`` per type."""
    if suite.scans:
        return scan_refs(suite, root, progress)
    if not suite.instance_names:
        return Selection(generated_refs(suite.produce_types(), suite.instances, root))
    refs = named_refs(suite.instance_names, root)
    _check_deformable(suite, {r.name: r.produce for r in refs})
    return Selection(refs)


def _manifest_rows(suite) -> tuple[Path, list[ManifestRow]]:
    """The suite's manifest and its rows (those ``instance_names`` picks), checked."""
    manifest = scans_manifest(suite.scans)
    rows = read_manifest(manifest, manifest.parent)
    if suite.instance_names:
        by_name = {r.name: r for r in rows}
        unknown = [n for n in suite.instance_names if n not in by_name]
        if unknown:
            raise UnknownNameError(f"{', '.join(unknown)}: not a row of the scans manifest "
                                   f"{shown(manifest)}; its rows: {', '.join(by_name)}")
        rows = [by_name[n] for n in suite.instance_names]
    _check_deformable(suite, {r.name: r.type_name for r in rows})
    return manifest, rows


def _same_mass(stored: float | None, given: float | None) -> bool:
    if stored is None or given is None:
        return stored is None and given is None
    return math.isclose(stored, given, rel_tol=1e-6)


def _difference(meta: dict, row: ManifestRow) -> str:
    """How the store's instance ``meta`` differs from ``row``'s scan ("" when it is that scan)."""
    info = meta.get("import") or {}
    if meta.get("source") != "imported":
        return "a generated instance"
    if meta.get("produce") != row.type_name:
        return f"a {meta.get('produce')} import, the row's type is {row.type_name}"
    if "sha256" not in info:
        return "an import that recorded no file digest (an older dfgrasp)"
    if info["sha256"] != scan_digest(row.file):
        return "an import of another file (its SHA-256 differs)"
    if not _same_mass(info.get("mass_g"), row.mass_g):
        return f"an import with mass_g {info.get('mass_g')}, the row's is {row.mass_g}"
    return ""


def stored_scan(row: ManifestRow, stored: dict[str, Path],
                manifest: Path) -> ProduceInstance | None:
    """The store's import of ``row`` (``stored``: name -> folder), or None when the store has no
    instance of that name. Another instance under the name is a :class:`MeshImportError` that
    says how it differs and how to replace it."""
    directory = stored.get(row.name)
    if directory is None:
        return None
    why = _difference(store.read_meta(directory), row)
    if why:
        raise MeshImportError(
            f"the store's {row.name} ({shown(directory)}) is not this row's scan: {why}; "
            f"replace it with `bench assets import {shown(manifest.parent)} --manifest "
            f"{shown(manifest)} --force`, or remove that folder")
    return store.load_instance(directory)


def scan_refs(suite, root: Path | None = None, progress: bool = False) -> Selection:
    """The suite's scans as instances: each row reused from the store or imported into it
    (``import_mesh``: repaired, scaled, decomposed; F_min is measured with the others', by
    ``ensure``). Rows the importer refuses are returned with their reasons; when every row is
    refused, nothing can run and the error lists why."""
    manifest, rows = _manifest_rows(suite)
    stored = {d.name: d for d in store.list_instances(root)}
    bar = tqdm(total=len(rows), desc="scans", unit="scan", disable=not progress)

    def import_row(row: ManifestRow) -> ProduceInstance:
        reused = stored_scan(row, stored, manifest)
        return reused or import_mesh(row.file, row.type_name, row.mass_g, row.name, root=root)

    with bar:
        outcomes = import_rows(rows, import_row, on_row=lambda _: bar.update())
    refs = [InstanceRef(o.instance.name, o.instance.produce, None, o.instance.directory,
                        "imported") for o in outcomes if o.instance is not None]
    refused = tuple(Refused(o.row.name, o.row.type_name,
                            o.row.file.relative_to(manifest.parent).as_posix(), o.row.line,
                            o.refusal) for o in outcomes if o.instance is None)
    if not refs:
        raise MeshImportError(f"none of the {len(rows)} scans of {shown(manifest)} could be "
                              f"imported into {root or produce_dir()}: "
                              + "; ".join(f"{r.name} (line {r.line}): {r.reason}"
                                          for r in refused))
    return Selection(refs, refused)


def import_scan(path: Path, type_name: str, mass_g: float | None = None, name: str | None = None,
                root: Path | None = None, units: str | None = None,
                force: bool = False) -> ProduceInstance:
    """Import one scan and measure its reference force (see ``produce.importer.import_mesh``)."""
    inst = import_mesh(path, type_name, mass_g=mass_g, name=name, root=root, units=units,
                       force=force)
    return measure_reference(inst.directory)
