"""Circuit breakers: after N consecutive failures of one model, stop sending to it.

A failure is an attempt that got no HTTP answer (a timeout, a refused or dropped connection)
or a 5xx, or a request that gave up on a 429 (the client decides, ``client.py``); an answer a
request can end with (a reply, a 4xx other than the retried 408, 409 and 429) resets the
count. Once a model's breaker is open, every further request of it fails at once with
:class:`ModelUnreachableError` and the reason, so the remaining episodes of a dead server end
in moments instead of each waiting through its own timeouts and retries.

Failures are counted per process. An open breaker is shared by every process of a run through
a folder (one small file per model), so that worker processes stop sending to a model as soon
as one of them has given up on it: the runner makes a :class:`Breakers` over a fresh folder for
each run and activates it in the parent and (:func:`join`) in every worker.
"""

from __future__ import annotations

import hashlib
import json
import tempfile
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from dfgrasp.errors import ModelUnreachableError
from dfgrasp.writers import write_atomic


class Breakers:
    def __init__(self, folder: Path | None = None) -> None:
        self.folder = Path(folder) if folder is not None else None
        self._failures: dict[str, int] = {}
        self._open: dict[str, str] = {}  # model -> reason, when there is no folder
        self._lock = threading.Lock()

    def check(self, model: str) -> None:
        """Raise ModelUnreachableError if ``model``'s breaker is open (in any process)."""
        reason = self._reason(model)
        if reason is not None:
            raise ModelUnreachableError(f"{reason}; no request was sent")

    def failure(self, model: str, why: str, threshold: int) -> str | None:
        """Count a failure; the reason when it opened the breaker, else None."""
        with self._lock:
            count = self._failures.get(model, 0) + 1
            self._failures[model] = count
        if count < threshold:
            return None
        reason = f"{model} unreachable: {count} consecutive failures, the last: {why}"
        self._trip(model, reason)
        return reason

    def success(self, model: str) -> None:
        """The server answered: the count starts again (an open breaker stays open)."""
        with self._lock:
            self._failures[model] = 0

    def opened(self) -> dict[str, str]:
        """Every model whose breaker is open, with the reason."""
        if self.folder is None:
            with self._lock:
                return dict(self._open)
        out = {}
        for path in sorted(self.folder.glob("*.json")):
            entry = json.loads(path.read_text(encoding="utf-8"))
            out[entry["model"]] = entry["reason"]
        return out

    def _path(self, model: str) -> Path:
        assert self.folder is not None
        return self.folder / f"{hashlib.sha256(model.encode()).hexdigest()[:16]}.json"

    def _reason(self, model: str) -> str | None:
        if self.folder is None:
            with self._lock:
                return self._open.get(model)
        try:
            return json.loads(self._path(model).read_text(encoding="utf-8"))["reason"]
        except FileNotFoundError:
            return None

    def _trip(self, model: str, reason: str) -> None:
        if self.folder is None:
            with self._lock:
                self._open.setdefault(model, reason)
            return
        path = self._path(model)
        if path.exists():
            return  # another process opened it first; its reason stands
        # Atomic, so another process never reads half of it.
        write_atomic(path, json.dumps({"model": model, "reason": reason}))


_active = Breakers()


def active() -> Breakers:
    """The breakers every client of this process consults."""
    return _active


def activate(breakers: Breakers) -> Breakers:
    """Make ``breakers`` the active ones; returns those it replaces."""
    global _active
    previous, _active = _active, breakers
    return previous


def join(folder: Path) -> None:
    """Activate the breakers a run shares through ``folder`` (in a worker process or actor);
    on a node that cannot see the folder (a remote Ray node) the breakers are this process's."""
    activate(Breakers(folder if Path(folder).is_dir() else None))


@contextmanager
def run_scope() -> Iterator[Breakers]:
    """Fresh breakers for one run, shared through a temporary folder and active meanwhile."""
    with tempfile.TemporaryDirectory(prefix="dfgrasp-breakers-") as folder:
        breakers = Breakers(Path(folder))
        previous = activate(breakers)
        try:
            yield breakers
        finally:
            activate(previous)
