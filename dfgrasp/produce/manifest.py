"""Scans manifests: a CSV naming the scans of one folder to import (``bench assets import DIR
--manifest scans.csv``).

Columns ``file`` and ``type`` are required, ``mass_g`` and ``name`` optional. Every row is
checked before any scan is imported (:func:`read_manifest`): the file cell is filled, names a
file inside the folder (no ``..``, no absolute path) that exists, the type is in the catalog,
the mass is a positive number of grams, the name is valid and no two rows give one name. A bad
manifest lists every bad row at once and imports nothing. What only reading the scan can tell
(not a mesh, implausible size, flat) refuses that row, and the others are imported
(:func:`import_manifest`).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from dfgrasp.errors import ConfigError, DfgraspError
from dfgrasp.produce.catalog import produce_type
from dfgrasp.produce.importer import check_name, default_name
from dfgrasp.readers import read_text, shown
from dfgrasp.types import ProduceInstance

COLUMNS = ("file", "type", "mass_g", "name")
REQUIRED = ("file", "type")


@dataclass(frozen=True)
class ManifestRow:
    line: int  # in the manifest file, for the report
    file: Path
    type_name: str
    mass_g: float | None
    name: str  # given, else the default name of the scan


@dataclass(frozen=True)
class ImportOutcome:
    row: ManifestRow
    instance: ProduceInstance | None  # None: refused
    refusal: str = ""  # why it was refused


def _cells(manifest: Path) -> list[tuple[int, dict[str, str]]]:
    """The manifest's rows (line number, column -> stripped cell); a byte-order mark is dropped."""
    reader = csv.DictReader(io.StringIO(read_text(manifest, "manifest", encoding="utf-8-sig"),
                                        newline=""))
    columns = [c.strip() for c in reader.fieldnames or []]
    unknown = [c for c in columns if c not in COLUMNS]
    missing = [c for c in REQUIRED if c not in columns]
    if unknown or missing:
        raise ConfigError(f"manifest {shown(manifest)}: columns are {', '.join(COLUMNS)} "
                          f"(file and type required); missing: {', '.join(missing) or 'none'}, "
                          f"unknown: {', '.join(unknown) or 'none'}")
    return [(reader.line_num, {k.strip(): (v or "").strip() for k, v in r.items() if k})
            for r in reader]


def _row(line: int, cells: dict[str, str], folder: Path) -> ManifestRow:
    """One row checked, or a :class:`DfgraspError` saying what is wrong with it."""
    for column in REQUIRED:
        if not cells.get(column):
            raise ConfigError(f"the {column} cell is empty")
    given = Path(cells["file"])
    path = (folder / given).resolve()
    if given.is_absolute() or not path.is_relative_to(folder.resolve()):
        raise ConfigError(f"file {cells['file']!r} lies outside the folder {shown(folder)}; "
                          "name the scans by their path inside it")
    if not path.is_file():
        raise ConfigError(f"file {cells['file']!r} does not exist in {shown(folder)}")
    ptype = produce_type(cells["type"])
    mass = cells.get("mass_g") or None
    if mass is not None:
        try:
            mass = float(mass)
        except ValueError:
            mass = None
        if mass is None or not 0 < mass < float("inf"):
            raise ConfigError(f"mass_g {cells['mass_g']!r} is not a positive number of grams "
                              "(or empty: the catalog's density)")
    name = check_name(cells.get("name") or default_name(given, ptype.name))
    return ManifestRow(line, folder / given, ptype.name, mass, name)


def read_manifest(manifest: Path, folder: Path) -> list[ManifestRow]:
    """Every row of ``manifest`` checked; a :class:`ConfigError` lists every bad row at once."""
    rows, problems, lines_of = [], [], {}
    for line, cells in _cells(Path(manifest)):
        try:
            row = _row(line, cells, Path(folder))
        except DfgraspError as exc:
            problems.append(f"line {line}: {exc}")
            continue
        if row.name in lines_of:
            problems.append(f"line {line}: the name {row.name!r} is line {lines_of[row.name]}'s "
                            "too; give each row its own name")
        lines_of.setdefault(row.name, line)
        rows.append(row)
    if problems:
        raise ConfigError(f"manifest {shown(manifest)} has {len(problems)} bad row(s), so "
                          f"nothing was imported: {'; '.join(problems)}")
    if not rows:
        raise ConfigError(f"manifest {shown(manifest)} names no scan (a header and no rows)")
    return rows


def import_rows(rows: list[ManifestRow], import_row: Callable[[ManifestRow], ProduceInstance],
                on_row: Callable[[ImportOutcome], None] | None = None) -> list[ImportOutcome]:
    """Import checked rows through ``import_row``; a row it refuses (any error: a scan that is
    no mesh, a flat one) is reported with the reason and the next goes on."""
    outcomes = []
    for row in rows:
        try:
            outcome = ImportOutcome(row, import_row(row))
        except DfgraspError as exc:
            outcome = ImportOutcome(row, None, str(exc))
        except Exception as exc:  # noqa: BLE001 - a scan no check foresaw must not stop the rest
            outcome = ImportOutcome(row, None, f"{type(exc).__name__}: {exc}")
        outcomes.append(outcome)
        if on_row is not None:
            on_row(outcome)
    return outcomes


def import_manifest(manifest: Path, folder: Path,
                    import_row: Callable[[ManifestRow], ProduceInstance],
                    on_row: Callable[[ImportOutcome], None] | None = None) -> list[ImportOutcome]:
    """Import every row of a checked manifest (:func:`read_manifest`, :func:`import_rows`)."""
    return import_rows(read_manifest(manifest, folder), import_row, on_row)
