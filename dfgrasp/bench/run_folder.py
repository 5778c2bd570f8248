"""Run folders: ``run.json`` (config, versions, commit, seeds, what decides the episodes),
``expected.txt`` (the key of every episode of the complete run) and the lock that lets one
process write a folder at a time (:func:`locked`); the rows are ``results.py``'s.
"""

from __future__ import annotations

import fcntl
import itertools
import json
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from dfgrasp.bench.results import SCHEMA_VERSION, plain, scan_rows
from dfgrasp.errors import ConfigError
from dfgrasp.provenance import git_commit, versions
from dfgrasp.readers import read_json
from dfgrasp.redact import redact_data
from dfgrasp.writers import write_atomic

RUN_FILE = "run.json"
EXPECTED_FILE = "expected.txt"  # the key of every episode of the complete run, one a line
LOCK_FILE = ".lock"  # held by the process writing the folder; holds its process id
REFUSED_KEY = "scans_refused"  # run.json: the suite's scans that could not be imported


def _write_json(path: Path, doc: dict[str, Any]) -> None:
    """Write ``doc`` atomically, credentials redacted (a last line of defence for run.json)."""
    write_atomic(path, json.dumps(redact_data(doc), indent=2, sort_keys=True) + "\n")


def write_run_json(run_dir: Path, suite: Any, argv: list[str] | None = None,
                   endpoints: dict[str, dict[str, str]] | None = None,
                   decisions: dict[str, Any] | None = None) -> dict[str, Any]:
    """Create ``run.json``; on resume keep the original and record the resumption.

    ``endpoints``: each model's provider, base URL (credentials redacted) and model id;
    ``decisions``: what decides the episodes (``bench.identity``), recorded when the run starts.
    """
    path = Path(run_dir) / RUN_FILE
    now = datetime.now(timezone.utc).isoformat(timespec="seconds")
    if path.exists():
        meta = read_run_json(run_dir)
        scan_rows(run_dir)  # an unreadable episodes.jsonl is refused before the resume is recorded
        meta.setdefault("resumed", []).append({"at": now, "versions": versions(),
                                               "git_commit": git_commit()})
        if endpoints is not None:
            meta["resumed"][-1]["endpoints"] = endpoints
    else:
        meta = {"schema_version": SCHEMA_VERSION, "created": now, "suite": plain(suite),
                "versions": versions(), "git_commit": git_commit(), "argv": argv or sys.argv}
        if endpoints is not None:
            meta["endpoints"] = endpoints
        if decisions is not None:
            meta["decisions"] = decisions
    _write_json(path, meta)
    return meta


def _update_run_json(run_dir: Path, key: str, value: Any) -> None:
    meta = read_run_json(run_dir)
    meta[key] = plain(value)
    _write_json(Path(run_dir) / RUN_FILE, meta)


def set_refused(run_dir: Path, refused: Any) -> None:
    """Record in ``run.json`` the scans of the suite's manifest that were refused (each a name,
    type, file, manifest line and reason; ``bench.assets.Refused``): the report lists them."""
    _update_run_json(run_dir, REFUSED_KEY, list(refused))


def refused_scans(meta: dict[str, Any]) -> list[dict[str, Any]]:
    """The refused scans a ``run.json`` records (none for a suite without scans)."""
    return meta.get(REFUSED_KEY, [])

def set_expected(run_dir: Path, keys: list[str]) -> None:
    """Record the episodes of the complete run: their keys in ``expected.txt``, the one source
    a report counts against, and their number in ``run.json``."""
    path = Path(run_dir) / EXPECTED_FILE
    write_atomic(path, "".join(f"{key}\n" for key in keys))
    _update_run_json(run_dir, "episodes_expected", len(keys))


def read_expected(run_dir: Path) -> frozenset[str] | None:
    """The keys of the complete run's episodes; None when the run records none (an older
    dfgrasp's run folder)."""
    path = Path(run_dir) / EXPECTED_FILE
    if not path.exists():
        return None
    try:
        return frozenset(path.read_text(encoding="utf-8").split())
    except UnicodeDecodeError:
        raise ConfigError(f"{path} is not UTF-8 text: it should hold one episode key a "
                          "line") from None


@contextmanager
def locked(run_dir: Path) -> Iterator[None]:
    """Hold the run folder for this process: a second `bench run` on it is refused (two
    writers would run its episodes twice). The lock is the kernel's (``flock``), so a killed
    process never leaves it held."""
    path = Path(run_dir) / LOCK_FILE
    fh = open(path, "a+", encoding="utf-8")
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        fh.seek(0)
        holder = fh.read().strip() or "unknown"
        fh.close()
        raise ConfigError(f"{run_dir} is being written by another bench run (process {holder}); "
                          "wait for it to end, or stop it (its rows are kept) and resume then") \
            from None
    fh.seek(0)
    fh.truncate()
    fh.write(f"{os.getpid()}\n")
    fh.flush()
    try:
        yield
    finally:
        fh.truncate(0)
        fh.close()  # closing releases the lock


# run.json keys a reader relies on, with their JSON types
_RUN_KEYS = {"suite": dict, "created": str, "resumed": list, "episodes_expected": int,
             REFUSED_KEY: list}


def read_run_json(run_dir: Path) -> dict[str, Any]:
    path = Path(run_dir) / RUN_FILE
    if not path.exists():
        raise ConfigError(f"{run_dir} is not a run folder: {RUN_FILE} is missing")
    meta = read_json(path, "run file")
    for key, kind in _RUN_KEYS.items():
        if key in meta and (not isinstance(meta[key], kind) or isinstance(meta[key], bool)):
            raise ConfigError(f"run file {path}: {key} must be a JSON {kind.__name__}, got "
                              f"{meta[key]!r:.60}")
    if "suite" not in meta:
        raise ConfigError(f"run file {path} lacks its suite")
    return meta


def create_run_dir(base: Path, name: str) -> Path:
    """A new run folder ``base/<UTC time>-<name>``, created exclusively: two runs started in the
    same second get ``...-<name>`` and ``...-<name>-2``."""
    base = Path(base)
    base.mkdir(parents=True, exist_ok=True)
    stamp = datetime.now(timezone.utc).strftime("%Y%m%d-%H%M%S")
    for n in itertools.count(1):
        path = base / (f"{stamp}-{name}" + (f"-{n}" if n > 1 else ""))
        try:
            path.mkdir()
        except FileExistsError:
            continue
        return path


def open_run_dir(run_dir: Path) -> Path:
    """``run_dir`` to resume (it has a run.json) or to start in (missing or empty)."""
    run_dir = Path(run_dir)
    if (run_dir / RUN_FILE).exists():
        return run_dir
    if run_dir.exists() and (not run_dir.is_dir()
                             or any(p.name != LOCK_FILE for p in run_dir.iterdir())):
        raise ConfigError(f"{run_dir} is not a run folder (it has no {RUN_FILE}) and not empty; "
                          "give a new or empty folder")
    run_dir.mkdir(parents=True, exist_ok=True)
    return run_dir
