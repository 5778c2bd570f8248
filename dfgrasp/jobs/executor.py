"""Where tasks execute: in this process, or in worker processes it owns.

An executor takes tasks, streams back what each yields as soon as it is ready, and can be
cancelled at any moment (Ctrl-C, a full disk). A task is anything with the small
:class:`Task` protocol: ``run()`` yields its results, ``folders`` names the instance folders it
reads and ``at`` points it at copies of them (an executor whose workers do not share this
machine's disk sends the folders along). The layers above bring their own tasks: a run's
instance tasks (``dfgrasp.bench``), and the :class:`Job` of :func:`run_jobs` (one call
``fn(item)``: instance generation, reference forces, dataset building, training).
``InProcess`` runs tasks one after the other in the caller; ``ProcessPool`` runs them in
``spawn``-ed worker processes, one task at a time per worker, over one pipe each. Another
executor (a Ray cluster, ``dfgrasp.jobs.ray``) implements the same three methods.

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
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, replace
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any, Protocol

from dfgrasp.errors import DfgraspError

PR_SET_PDEATHSIG = 1  # linux/prctl.h
WATCHDOG_S = 1.0  # how often a worker checks that its parent is alive
TERMINATE_GRACE_S = 2.0  # SIGTERM, then SIGKILL after this long


class Task(Protocol):
    """What an executor runs: a picklable value whose ``run()`` yields the task's results."""

    @property
    def folders(self) -> tuple[Path, ...]:
        """The instance folders the task reads (they travel to a worker on another node)."""

    def at(self, folders: tuple[Path, ...]) -> Task:
        """The task reading ``folders`` (copies of :attr:`folders`) instead."""

    def remaining(self, done: set[str]) -> Task:
        """The task without the results whose ``key`` is in ``done`` (a retry after its
        worker died)."""

    def run(self) -> Iterator[Any]:
        """The task's results, each as soon as it is ready."""


@dataclass(frozen=True)
class TaskFailed:
    """A task ended without all its results: it could not start, or its worker died (a crash
    in native code, an OOM kill)."""

    task: Any  # the Task
    reason: str


class Executor(Protocol):
    def submit(self, task: Task) -> None:
        """Queue one task."""

    def results(self) -> Iterator[Any]:
        """What the submitted tasks yield, as it comes, until every task has ended."""

    def cancel(self) -> None:
        """Stop now: running tasks are abandoned, no worker is left behind. Idempotent."""


def run_task(task: Task) -> Iterator[Any]:
    """What a worker runs for a task: its results; a task that raises (it cannot start: its
    instance does not load) fails whole, as a :class:`TaskFailed`."""
    try:
        yield from task.run()
    except Exception as exc:  # noqa: BLE001 - reported as the task's failure
        yield TaskFailed(task, f"{type(exc).__name__}: {exc}")


# ---------------------------------------------------------------- jobs: fn(item) on a worker


@dataclass(frozen=True)
class Job:
    """One call ``fn(item)`` of :func:`run_jobs`, and its place in the order of the items.

    ``folder``: the item is an instance folder that ``fn`` reads; an executor whose workers do
    not share this machine's disk (Ray) sends the folder along and passes its copy instead.
    """

    index: int
    fn: Callable[[Any], Any]
    item: Any
    folder: bool = False

    @property
    def folders(self) -> tuple[Path, ...]:
        return (Path(self.item),) if self.folder else ()

    def at(self, folders: tuple[Path, ...]) -> Job:
        """The job reading ``folders`` (copies of :attr:`folders`) instead."""
        return replace(self, item=folders[0]) if self.folder else self

    def remaining(self, done: set[str]) -> Job:
        return self

    def run(self) -> Iterator[JobDone]:
        """The job's value, or the exception ``fn`` raised."""
        try:
            value = self.fn(self.item)
        except Exception as exc:  # noqa: BLE001 - raised again where the results are read
            yield JobDone(self.index, error=exc)
        else:
            yield JobDone(self.index, value)


@dataclass(frozen=True)
class JobDone:
    index: int
    value: Any = None
    error: BaseException | None = None  # what ``fn`` raised, raised again by the caller


def jobs_executor(workers: int, jobs: int, cluster=None) -> Executor:
    """Where :func:`run_jobs` runs ``jobs`` jobs: the Ray ``cluster`` when one is given, else
    ``workers`` worker processes (this process when one would do)."""
    if cluster is not None:
        return cluster.executor()
    if workers > 1 and jobs > 1:
        return ProcessPool(workers)
    return InProcess()


def iter_jobs(fn: Callable[[Any], Any], items: Iterable[Any], executor: Executor, bar=None,
              folder: bool = False) -> Iterator[tuple[int, Any]]:
    """``(index, fn(item))`` for each of ``items`` as it ends, on ``executor`` (made by
    :func:`jobs_executor`), ticking the tqdm ``bar``. ``fn`` and the items must pickle;
    ``folder``: each item is an instance folder ``fn`` only reads. The first exception ``fn``
    raises is raised here, a worker that died is a :class:`~dfgrasp.errors.DfgraspError`;
    either, Ctrl-C, or the caller stopping early cancels the remaining jobs and stops the
    workers."""
    items = list(items)
    for index, item in enumerate(items):
        executor.submit(Job(index, fn, item, folder))
    try:
        for done in executor.results():
            if isinstance(done, TaskFailed):
                raise DfgraspError(f"{getattr(fn, '__name__', 'a job')} of {done.task.item!r} "
                                   f"did not finish: {done.reason}")
            if done.error is not None:
                raise done.error
            if bar is not None:
                bar.update()
            yield done.index, done.value
    finally:
        executor.cancel()
        if bar is not None:
            bar.close()


def run_jobs(fn: Callable[[Any], Any], items: Iterable[Any], executor: Executor, bar=None,
             folder: bool = False) -> list[Any]:
    """``[fn(item) for item in items]``, on ``executor`` as :func:`iter_jobs` runs them."""
    items = list(items)
    values = dict(iter_jobs(fn, items, executor, bar, folder))
    return [values[i] for i in range(len(items))]


class InProcess:
    """Tasks run in the calling process, in submission order."""

    def __init__(self) -> None:
        self._tasks: list[Task] = []

    def submit(self, task: Any) -> None:
        self._tasks.append(task)

    def results(self) -> Iterator[Any]:
        while self._tasks:
            yield from run_task(self._tasks.pop(0))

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
        for item in run_task(task):
            conn.send(item)
        conn.send(None)  # the task is done


@dataclass
class _Worker:
    process: mp.process.BaseProcess
    conn: Connection
    task: Any = None


class ProcessPool:
    """Up to ``workers`` spawn-ed processes (fresh interpreters: no inherited GL or HTTP state)
    (spawn, not fork, also because coacd's OpenMP threads deadlock a forked child).

    A worker that dies mid-task is reported as :class:`TaskFailed` and replaced, so the
    remaining tasks still run. ``setup`` (picklable) runs in each worker before its first task.
    """

    def __init__(self, workers: int, setup: Callable[[], object] | None = None) -> None:
        self._size = workers
        self._setup = setup
        self._ctx = mp.get_context("spawn")
        self._pending: list[Any] = []
        self._workers: list[_Worker] = []

    def submit(self, task: Any) -> None:
        self._pending.append(task)

    def _start(self) -> _Worker:
        parent, child = self._ctx.Pipe()
        proc = self._ctx.Process(target=_worker,
                                 args=(child, os.getpid(), self._setup), daemon=True)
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

    def results(self) -> Iterator[Any]:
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
