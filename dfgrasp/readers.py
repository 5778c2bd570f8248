"""One reader for every file the benchmark reads back: JSON, JSON lines, NumPy archives, pickles.

Each turns whatever a damaged file does (missing, unreadable, truncated, binary, not UTF-8,
not the expected type, lacking keys or arrays, arrays of the wrong shape) into one ``error``
(a :class:`~dfgrasp.errors.DfgraspError` subclass, :class:`ConfigError` unless told) whose
message names the file (:func:`shown`: relative to the current folder where it lies under it)
and what was expected.
"""

from __future__ import annotations

import json
import pickle
import zipfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from dfgrasp.errors import ConfigError, DfgraspError

Error = type[DfgraspError]


def shown(path: Path | str) -> str:
    """``path`` as a message shows it: relative to the current folder when it lies under it."""
    path = Path(path)
    try:
        return str(path.absolute().relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def read_bytes(path: Path | str, what: str, error: Error = ConfigError) -> bytes:
    try:
        return Path(path).read_bytes()
    except FileNotFoundError:
        raise error(f"{what} {shown(path)} does not exist") from None
    except OSError as exc:
        raise error(f"cannot read {what} {shown(path)}: {exc.strerror or exc}") from None


def read_text(path: Path | str, what: str, error: Error = ConfigError,
              encoding: str = "utf-8") -> str:
    """UTF-8 text (``utf-8-sig`` drops a byte-order mark)."""
    try:
        return read_bytes(path, what, error).decode(encoding)
    except UnicodeDecodeError:
        raise error(f"{what} {shown(path)} is not UTF-8 text (binary?)") from None


def _check_keys(doc: Any, keys: Iterable[str], path: Path | str, what: str, error: Error) -> None:
    missing = [k for k in keys if k not in doc]
    if missing:
        raise error(f"{what} {shown(path)} lacks key(s) {', '.join(missing)}")


def read_json(path: Path | str, what: str, error: Error = ConfigError,
              expect: type = dict, keys: Iterable[str] = ()) -> Any:
    """A JSON document of type ``expect`` (an object unless told) holding ``keys``."""
    try:
        doc = json.loads(read_text(path, what, error))
    except json.JSONDecodeError as exc:
        raise error(f"{what} {shown(path)} is not valid JSON: {exc}") from None
    if not isinstance(doc, expect):
        expected = "a JSON object" if expect is dict else f"a JSON {expect.__name__}"
        raise error(f"{what} {shown(path)} must hold {expected}, got {type(doc).__name__}")
    _check_keys(doc, keys, path, what, error)
    return doc


def read_jsonl(path: Path | str, what: str, error: Error = ConfigError) -> list[tuple[int, Any]]:
    """Each line (1-based) with its JSON value, ``None`` for a line that is not UTF-8 JSON (a
    torn last line); a file none of whose lines is JSON (binary, another format) is refused."""
    lines = read_bytes(path, what, error).splitlines()
    out: list[tuple[int, Any]] = []
    for number, line in enumerate(lines, start=1):
        try:
            out.append((number, json.loads(line.decode("utf-8"))))
        except (UnicodeDecodeError, json.JSONDecodeError):
            out.append((number, None))
    if lines and all(value is None for _, value in out):
        raise error(f"{what} {shown(path)} is not a JSON lines file: none of its {len(lines)} "
                    "line(s) is UTF-8 JSON (binary, or another format?)")
    return out


def read_npz(path: Path | str, what: str, error: Error = ConfigError,
             arrays: Mapping[str, tuple[int | None, ...]] = {}) -> dict[str, np.ndarray]:
    """Every array of a NumPy ``.npz`` archive; ``arrays`` names those required, each with
    its shape (``None``: any size along that axis)."""
    try:
        with np.load(Path(path), allow_pickle=False) as data:
            out = {k: data[k] for k in data.files}
    except FileNotFoundError:
        raise error(f"{what} {shown(path)} does not exist") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:  # truncated, foreign
        raise error(f"{what} {shown(path)} is not a readable NumPy .npz archive "
                    f"(truncated?): {exc}") from None
    missing = [k for k in arrays if k not in out]
    if missing:
        raise error(f"{what} {shown(path)} lacks array(s) {', '.join(missing)}")
    wrong = [f"{k} has shape {out[k].shape}, expected {_shape(shape)}"
             for k, shape in arrays.items() if not _fits(out[k].shape, shape)]
    if wrong:
        raise error(f"{what} {shown(path)} is malformed: {'; '.join(wrong)}")
    return out


def _fits(shape: tuple[int, ...], expected: tuple[int | None, ...]) -> bool:
    return len(shape) == len(expected) and all(e is None or e == n for n, e in zip(shape, expected))


def _shape(expected: tuple[int | None, ...]) -> str:
    return "(" + ", ".join("any" if e is None else str(e) for e in expected) + ")"


def read_pickle(path: Path | str, what: str, error: Error = ConfigError,
                expect: type = object) -> Any:
    """A pickled value of type ``expect`` (only for files this package wrote itself)."""
    try:
        value = pickle.loads(read_bytes(path, what, error))
    except Exception as exc:  # unpickling a truncated file raises many types
        raise error(f"{what} {shown(path)} cannot be read (truncated?): "
                    f"{type(exc).__name__}: {exc}") from None
    if not isinstance(value, expect):
        raise error(f"{what} {shown(path)} holds a {type(value).__name__}, expected "
                    f"{expect.__name__}")
    return value
