"""Run folders: ``run.json`` (config, versions, commit, seeds, what decides the episodes),
``expected.txt`` (the key of every episode of the complete run) and append-only
``episodes.jsonl``.

``llm_calls.jsonl`` keeps every prompt and reply; an image a prompt carried is written there
as its SHA-256, size and file (``{"sha256": ..., "width": ..., "height": ...,
"file": "images/<sha256>.png"}``), and its PNG once per run under ``images/``, never inline.

Each episode row is one JSON line carrying ``schema_version``; a row is flushed and fsynced as
soon as it is written, so a run killed at any moment keeps every finished episode, and a
truncated last line (the kill landed mid-write) is dropped on resume. One process writes a run
folder at a time (:func:`locked`).
"""

from __future__ import annotations

import dataclasses
import fcntl
import itertools
import json
import os
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from pydantic import TypeAdapter, ValidationError

from dfgrasp.errors import ConfigError
from dfgrasp.provenance import git_commit, versions
from dfgrasp.readers import read_json, read_jsonl
from dfgrasp.records import EpisodeResult
from dfgrasp.redact import redact_data
from dfgrasp.types import Message, PromptImage

SCHEMA_VERSION = 1
RUN_FILE = "run.json"
EPISODES_FILE = "episodes.jsonl"
CALLS_FILE = "llm_calls.jsonl"  # every prompt and reply, one line per call, keyed by episode
EXPECTED_FILE = "expected.txt"  # the key of every episode of the complete run, one a line
SET_ASIDE_FILE = "episodes.unreadable.jsonl"  # unreadable lines a resume moved out of the way
LOCK_FILE = ".lock"  # held by the process writing the folder; holds its process id
IMAGES_DIR = "images"  # the PNG of every image a prompt carried, named by its SHA-256
REFUSED_KEY = "scans_refused"  # run.json: the suite's scans that could not be imported


def image_file(image: PromptImage) -> str:
    """Where the run folder keeps ``image``, relative to it."""
    return f"{IMAGES_DIR}/{image.sha256}.png"


def plain(value: Any) -> Any:
    if isinstance(value, PromptImage):  # named, not inlined: its PNG is a file of the run
        return {"sha256": value.sha256, "width": value.width, "height": value.height,
                "file": image_file(value)}
    if isinstance(value, Message) and not value.images:  # a text message, logged as before
        return {"role": value.role, "content": value.content}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        # field by field (not dataclasses.asdict, which would turn an image into its bytes)
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    if hasattr(value, "item"):  # numpy scalars
        return value.item()
    return value


def row_dict(result: EpisodeResult) -> dict[str, Any]:
    row = plain(result)
    del row["calls"]
    return {"schema_version": SCHEMA_VERSION, **row}


_ROW = TypeAdapter(EpisodeResult)
_ROW_FIELDS = frozenset(f.name for f in dataclasses.fields(EpisodeResult)) - {"calls"}


def result_of(row: dict[str, Any]) -> EpisodeResult:
    """An EpisodeResult back from a row, each field checked against its type (the calls live
    in ``llm_calls.jsonl``); ValidationError for a line that is not an episode row."""
    return _ROW.validate_python({k: v for k, v in row.items() if k in _ROW_FIELDS})


def read_calls(run_dir: Path, key: str | None = None) -> list[dict[str, Any]]:
    """Logged LLM calls of a run, optionally of one episode."""
    path = Path(run_dir) / CALLS_FILE
    if not path.exists():
        return []
    calls = [c for _, c in read_jsonl(path, "LLM call log") if isinstance(c, dict)]
    return [c for c in calls if key is None or c.get("episode") == key]


@dataclass(frozen=True)
class RowScan:
    """``episodes.jsonl`` read back: its rows, and the lines (1-based) that gave none."""

    rows: list[EpisodeResult]
    unreadable: tuple[int, ...]  # torn, not JSON, not UTF-8 or not an episode row
    repeated: tuple[int, ...]  # a row whose episode an earlier line already has (ignored)


def scan_rows(run_dir: Path) -> RowScan:
    path = Path(run_dir) / EPISODES_FILE
    if not path.exists():
        return RowScan([], (), ())
    rows, unreadable, repeated, seen = [], [], [], set()
    for number, row in read_jsonl(path, "episode file"):
        if not isinstance(row, dict):
            unreadable.append(number)
            continue
        if row.get("schema_version") != SCHEMA_VERSION:
            raise ConfigError(
                f"{path} has rows of schema_version {row.get('schema_version')!r}; this dfgrasp "
                f"reads {SCHEMA_VERSION}"
            )
        try:
            result = result_of(row)
        except ValidationError:  # lacks fields of a row, or a field of the wrong type
            unreadable.append(number)
            continue
        if result.key in seen:
            repeated.append(number)
        else:
            seen.add(result.key)
            rows.append(result)
    return RowScan(rows, tuple(unreadable), tuple(repeated))


def read_rows(run_dir: Path) -> list[EpisodeResult]:
    """Every readable row of a run, each episode once; a torn line is ignored."""
    return scan_rows(run_dir).rows


def drop_orphan_calls(run_dir: Path, keys: set[str]) -> int:
    """Drop logged calls of episodes that have no row (a kill after the calls were written,
    before the row was), so that a resumed episode's calls are logged once. Returns how many."""

    def orphan(line: bytes) -> bool:
        try:
            episode = json.loads(line)["episode"]
        except (ValueError, KeyError, TypeError):  # a torn last line, not UTF-8 JSON
            episode = None
        return not (episode in keys and line.endswith(b"\n"))

    return _drop_lines(Path(run_dir) / CALLS_FILE, orphan)


def drop_rows(run_dir: Path, unwanted: Callable[[EpisodeResult], bool]) -> int:
    """Drop the rows for which ``unwanted(row)`` holds, so that a resume runs them again
    (episodes a dead LLM server never answered). Returns how many."""

    def drop(line: bytes) -> bool:
        try:
            return unwanted(result_of(json.loads(line)))
        except (ValueError, TypeError, ValidationError):  # not a row: scan_rows reports it
            return False

    return _drop_lines(Path(run_dir) / EPISODES_FILE, drop)


def set_aside_unreadable(run_dir: Path) -> tuple[int, ...]:
    """Move the unreadable lines of ``episodes.jsonl`` (a torn middle line, a line that is not
    a row) to ``episodes.unreadable.jsonl``, byte for byte, so that a resume runs their episodes
    again and the run can be complete. Returns their line numbers."""
    unreadable = set(scan_rows(run_dir).unreadable)
    numbers = itertools.count(1)
    _drop_lines(Path(run_dir) / EPISODES_FILE, lambda line: next(numbers) in unreadable,
                keep=Path(run_dir) / SET_ASIDE_FILE)
    return tuple(sorted(unreadable))


def _drop_lines(path: Path, drop, keep: Path | None = None) -> int:
    """Rewrite ``path`` without the lines (bytes, kept as they are) for which ``drop(line)``
    holds, in one rename (a kill leaves the old file or the new); ``keep``: append them there
    first. Returns how many were dropped."""
    if not path.exists():
        return 0
    kept, dropped = [], []
    for line in path.read_bytes().splitlines(keepends=True):
        (dropped if drop(line) else kept).append(line)
    if dropped:
        if keep is not None:
            with open(keep, "ab") as fh:
                fh.write(b"".join(line if line.endswith(b"\n") else line + b"\n"
                                  for line in dropped))
        tmp = path.with_suffix(".tmp")
        tmp.write_bytes(b"".join(kept))
        tmp.replace(path)
    return len(dropped)


def _open_append(path: Path):
    """Open for appending after dropping a torn last line left by a killed run."""
    if path.exists():
        data = path.read_bytes()
        if data and not data.endswith(b"\n"):
            with open(path, "r+b") as fh:
                fh.truncate(data.rfind(b"\n") + 1)
    return open(path, "a", encoding="utf-8")


class EpisodeWriter:
    """Appends rows to ``episodes.jsonl`` (and their LLM calls to ``llm_calls.jsonl``) durably.

    The calls are written first: a row present means its calls are too.
    """

    def __init__(self, run_dir: Path) -> None:
        self._dir = Path(run_dir)
        self._rows = _open_append(self._dir / EPISODES_FILE)
        self._calls = _open_append(self._dir / CALLS_FILE)

    def write(self, result: EpisodeResult) -> None:
        for image in {i.sha256: i for c in result.calls for m in c.messages
                      for i in m.images}.values():
            self._save(image)  # before the lines that name them
        # redact_data: the last line of defence, should a key have slipped past the client
        for call in result.calls:
            line = redact_data({"episode": result.key, **plain(call)})
            self._calls.write(json.dumps(line) + "\n")
        self._calls.flush()
        self._rows.write(json.dumps(redact_data(row_dict(result)), sort_keys=True) + "\n")
        self._rows.flush()
        os.fsync(self._calls.fileno())
        os.fsync(self._rows.fileno())

    def _save(self, image: PromptImage) -> None:
        path = self._dir / image_file(image)
        if path.exists():  # the same crop, asked again (another agent, law or resume)
            return
        path.parent.mkdir(exist_ok=True)
        tmp = path.with_suffix(".tmp")
        with open(tmp, "wb") as fh:
            fh.write(image.png)
            fh.flush()
            os.fsync(fh.fileno())
        tmp.replace(path)

    def close(self, discard: bool = False) -> None:
        """Close both files; ``discard``: after a failed write, drop what could not be flushed
        (the torn line it may leave is dropped on resume)."""
        for fh in (self._calls, self._rows):
            try:
                fh.close()
            except OSError:
                if not discard:
                    raise


def _write_json(path: Path, doc: dict[str, Any]) -> None:
    """Write ``doc`` atomically, credentials redacted (a last line of defence for run.json)."""
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(redact_data(doc), indent=2, sort_keys=True) + "\n")
    tmp.replace(path)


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
    tmp = path.with_suffix(".tmp")
    tmp.write_text("".join(f"{key}\n" for key in keys))
    tmp.replace(path)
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
