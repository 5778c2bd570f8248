"""One writer for every file the benchmark replaces whole: a temporary file beside it, renamed.

A reader (another process, or this one after a kill) sees the old file or the new one, never
half of either. The temporary file is unique to the writer (``mkstemp``), so two processes
writing the same path do not share one, and it is removed when the write fails.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def write_atomic(path: Path | str, data: str | bytes, durable: bool = False) -> Path:
    """Replace ``path`` with ``data`` (text is written as UTF-8) in one rename.

    ``durable``: flush the data to the disk before the rename, for files whose loss after a
    power cut would lose work (the run folder's images); the rest need only atomicity.
    """
    path = Path(path)
    blob = data.encode("utf-8") if isinstance(data, str) else data
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(blob)
            if durable:
                fh.flush()
                os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
