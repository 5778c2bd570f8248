"""Where a run's instance tasks execute: in this process, or in worker processes it owns.

An executor takes instance tasks, streams back each episode row as soon as it ends, and can be
cancelled at any moment (Ctrl-C, a full disk). ``InProcess`` runs tasks one after the other in
the caller; ``ProcessPool`` runs them in ``spawn``-ed worker processes, one task at a time per
worker, over one pipe each. Another executor (a cluster) implements the same three methods.

Worker processes never outlive the run: the parent terminates them on cancel, each worker asks
the kernel to kill it when its parent dies (Linux ``PR_SET_PDEATHSIG``), and a watchdog thread
in the worker exits when its parent process is gone (the fallback where prctl is missing).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import multiprocessing as mp
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from typing import Protocol

from dfgrasp.bench.episodes import InstanceTask, iter_instance
from dfgrasp.types import EpisodeResult

PR_SET_PDEATHSIG = 1  # linux/prctl.h
WATCHDOG_S = 1.0  # how often a worker checks that its parent is alive
TERMINATE_GRACE_S = 2.0  # SIGTERM, then SIGKILL after this long


@dataclass(frozen=True)
class TaskFailed:
    """A task ended without all its rows: its worker died (a crash in native code, OOM kill)."""

    task: InstanceTask
    reason: str


class Executor(Protocol):
    def submit(self, task: InstanceTask) -> None:
        """Queue one instance's episodes."""

    def results(self) -> Iterator[EpisodeResult | TaskFailed]:
        """Rows of the submitted tasks as their episodes end, until every task has ended."""

    def cancel(self) -> None:
        """Stop now: running episodes are abandoned, no worker is left behind. Idempotent."""


def task_results(task: InstanceTask) -> Iterator[EpisodeResult | TaskFailed]:
    """One task's rows; a task that cannot start (its instance does not load) fails whole."""
    try:
        yield from iter_instance(task)
    except Exception as exc:  # noqa: BLE001 - reported as the task's error rows
        yield TaskFailed(task, f"{type(exc).__name__}: {exc}")


class InProcess:
    """Tasks run in the calling process, in submission order."""

    def __init__(self) -> None:
        self._tasks: list[InstanceTask] = []

    def submit(self, task: InstanceTask) -> None:
        self._tasks.append(task)

    def results(self) -> Iterator[EpisodeResult | TaskFailed]:
        while self._tasks:
            yield from task_results(self._tasks.pop(0))

    def cancel(self) -> None:
        self._tasks.clear()


def _die_with_parent(parent_pid: int) -> None:
    """Make this process end when ``parent_pid`` does, however the parent ends."""
    libc_name = ctypes.util.find_library("c")
    if libc_name:
        try:
            ctypes.CDLL(libc_name, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
        except AttributeError:  # not Linux: the watchdog below does it
            pass
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)

    def watchdog() -> None:
        while os.getppid() == parent_pid:
            time.sleep(WATCHDOG_S)
        os._exit(1)

    threading.Thread(target=watchdog, name="parent-watchdog", daemon=True).start()


def _worker(conn: Connection, parent_pid: int, setup: Callable[[], object] | None) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when workers stop
    _die_with_parent(parent_pid)
    if setup is not None:
        setup()
    while True:
        task = conn.recv()
        if task is None:
            return
        for item in task_results(task):
            conn.send(item)
        conn.send(None)  # the task is done


@dataclass
class _Worker:
    process: mp.process.BaseProcess
    conn: Connection
    task: InstanceTask | None = None


class ProcessPool:
    """Up to ``workers`` spawn-ed processes (fresh interpreters: no inherited GL or HTTP state).

    A worker that dies mid-task is reported as :class:`TaskFailed` and replaced, so the
    remaining tasks still run. ``setup`` (picklable) runs in each worker before its first task.
    """

    def __init__(self, workers: int, setup: Callable[[], object] | None = None) -> None:
        self._size = workers
        self._setup = setup
        self._ctx = mp.get_context("spawn")
        self._pending: list[InstanceTask] = []
        self._workers: list[_Worker] = []

    def submit(self, task: InstanceTask) -> None:
        self._pending.append(task)

    def _start(self) -> _Worker:
        parent, child = self._ctx.Pipe()
        proc = self._ctx.Process(target=_worker, args=(child, os.getpid(), self._setup),
                                 daemon=True)
        # SIGINT blocked while starting: the child inherits the mask, so a Ctrl-C during its
        # start-up cannot print a traceback there; here it is delivered once unblocked.
        old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            proc.start()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
        child.close()
        worker = _Worker(proc, parent)
        self._workers.append(worker)
        return worker

    def _assign(self, worker: _Worker) -> None:
        worker.task = self._pending.pop(0) if self._pending else None
        try:
            worker.conn.send(worker.task)  # None: no more work, the worker exits
        except OSError:  # it died meanwhile: its sentinel reports the task as failed
            pass

    def results(self) -> Iterator[EpisodeResult | TaskFailed]:
        for _ in range(min(self._size, len(self._pending))):
            self._assign(self._start())
        while any(w.task is not None for w in self._workers):
            busy = [w for w in self._workers if w.task is not None]
            ready = wait([w.conn for w in busy] + [w.process.sentinel for w in busy])
            for worker in busy:
                died = worker.process.sentinel in ready
                if worker.conn in ready:
                    try:
                        message = worker.conn.recv()
                    except EOFError:
                        died = True
                    else:  # what a dead worker sent before it died is read first
                        if message is None:
                            self._assign(worker)
                        else:
                            yield message
                        continue
                if died:
                    worker.process.join()
                    yield TaskFailed(worker.task, "worker process died (exit code "
                                                  f"{worker.process.exitcode})")
                    worker.conn.close()
                    self._workers.remove(worker)
                    if self._pending:
                        self._assign(self._start())
        for worker in self._workers:
            worker.process.join(TERMINATE_GRACE_S)
        self.cancel()

    def cancel(self) -> None:
        self._pending.clear()
        workers, self._workers = self._workers, []
        for worker in workers:
            if worker.process.is_alive():
                worker.process.terminate()
        deadline = time.monotonic() + TERMINATE_GRACE_S
        for worker in workers:
            worker.process.join(max(0.0, deadline - time.monotonic()))
            if worker.process.is_alive():
                worker.process.kill()
                worker.process.join()
            worker.conn.close()
