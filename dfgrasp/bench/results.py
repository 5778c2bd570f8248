"""A run's episode rows and LLM calls: append-only ``episodes.jsonl`` and ``llm_calls.jsonl``
(the run folder itself, ``run.json``, ``expected.txt`` and its lock: ``run_folder.py``).

``llm_calls.jsonl`` keeps every prompt and reply; an image a prompt carried is written there
as its SHA-256, size and file (``{"sha256": ..., "width": ..., "height": ...,
"file": "images/<sha256>.png"}``), and its PNG once per run under ``images/``, never inline.

Each episode row is one JSON line carrying ``schema_version``; a row is flushed and fsynced as
soon as it is written, so a run killed at any moment keeps every finished episode, and a
truncated last line (the kill landed mid-write) is dropped on resume.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import TypeAdapter, ValidationError

from dfgrasp.errors import ConfigError
from dfgrasp.readers import read_jsonl
from dfgrasp.records import EpisodeResult
from dfgrasp.redact import redact_data
from dfgrasp.types import Message, PromptImage
from dfgrasp.writers import write_atomic

SCHEMA_VERSION = 1
EPISODES_FILE = "episodes.jsonl"
CALLS_FILE = "llm_calls.jsonl"  # every prompt and reply, one line per call, keyed by episode
SET_ASIDE_FILE = "episodes.unreadable.jsonl"  # unreadable lines a resume moved out of the way
IMAGES_DIR = "images"  # the PNG of every image a prompt carried, named by its SHA-256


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
        write_atomic(path, b"".join(kept))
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
        write_atomic(path, image.png, durable=True)

    def close(self, discard: bool = False) -> None:
        """Close both files; ``discard``: after a failed write, drop what could not be flushed
        (the torn line it may leave is dropped on resume)."""
        for fh in (self._calls, self._rows):
            try:
                fh.close()
            except OSError:
                if not discard:
                    raise
