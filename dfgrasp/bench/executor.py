"""Where tasks execute: in this process, or in worker processes it owns.

An executor takes tasks, streams back what each yields as soon as it is ready, and can be
cancelled at any moment (Ctrl-C, a full disk). What a worker runs for a task is the executor's
``body``: :func:`task_results` for a run's instance tasks (their episode rows), :func:`job_results`
for the jobs of :func:`run_jobs` (instance generation, reference forces, dataset building).
``InProcess`` runs tasks one after the other in the caller; ``ProcessPool`` runs them in
``spawn``-ed worker processes, one task at a time per worker, over one pipe each. Another
executor (a Ray cluster, ``ray_executor.py``) implements the same three methods.

Worker processes never outlive the run: the parent terminates them on cancel, each worker asks
the kernel to kill it when its parent dies (Linux ``PR_SET_PDEATHSIG``), and a watchdog thread
in the worker exits when its parent process is gone (the fallback where prctl is missing).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import hashlib
import multiprocessing as mp
import os
import shutil
import signal
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, replace
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from dfgrasp.errors import DfgraspError

if TYPE_CHECKING:  # episodes imports the bench's assets, which run their jobs here
    from dfgrasp.bench.episodes import InstanceTask

PR_SET_PDEATHSIG = 1  # linux/prctl.h
WATCHDOG_S = 1.0  # how often a worker checks that its parent is alive
TERMINATE_GRACE_S = 2.0  # SIGTERM, then SIGKILL after this long


@dataclass(frozen=True)
class TaskFailed:
    """A task ended without all its results: it could not start, or its worker died (a crash
    in native code, an OOM kill)."""

    task: Any  # an InstanceTask or a Job
    reason: str


class Executor(Protocol):
    def submit(self, task: Any) -> None:
        """Queue one task (an instance's episodes, or a job)."""

    def results(self) -> Iterator[Any]:
        """What the submitted tasks yield, as it comes, until every task has ended."""

    def cancel(self) -> None:
        """Stop now: running tasks are abandoned, no worker is left behind. Idempotent."""


def task_results(task: InstanceTask) -> Iterator[Any]:
    """One instance task's rows; a task that cannot start (its instance does not load) fails
    whole, as a :class:`TaskFailed`."""
    from dfgrasp.bench.episodes import iter_instance

    try:
        yield from iter_instance(task)
    except Exception as exc:  # noqa: BLE001 - reported as the task's error rows
        yield TaskFailed(task, f"{type(exc).__name__}: {exc}")


# ---------------------------------------------------------------- instance folders as bytes


@dataclass(frozen=True)
class InstancePack:
    """An instance folder's files by name, and the digest of their contents: how an instance
    travels between this process and a worker that may not share its disk."""

    produce: str
    name: str
    files: dict[str, bytes]
    digest: str

    def write(self, root: Path, replace: bool = True) -> Path:
        """The pack as ``root/<produce>/<name>``, atomically (written aside, then renamed): a
        reader never sees half an instance. A folder already there is replaced, or with
        ``replace=False`` kept (another process of this node unpacked the same digest)."""
        target = Path(root) / self.produce / self.name
        target.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{self.name}-", dir=target.parent))
        try:
            for name, data in self.files.items():
                (staging / name).write_bytes(data)
        except BaseException:  # a full disk, Ctrl-C: no half instance is left behind
            shutil.rmtree(staging, ignore_errors=True)
            raise
        old = None
        if replace and target.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{self.name}-old-", dir=target.parent))
            target.rename(old / self.name)
        try:
            staging.rename(target)
        except OSError:
            shutil.rmtree(staging, ignore_errors=True)
            if replace:
                raise
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        return target


def pack_instance(directory: Path) -> InstancePack:
    directory = Path(directory)
    files = {p.name: p.read_bytes() for p in sorted(directory.iterdir()) if p.is_file()}
    h = hashlib.sha256()
    for name, data in files.items():
        h.update(name.encode() + b"\0" + hashlib.sha256(data).digest())
    return InstancePack(directory.parent.name, directory.name, files, h.hexdigest()[:24])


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


@dataclass(frozen=True)
class JobDone:
    index: int
    value: Any = None
    error: BaseException | None = None  # what ``fn`` raised, raised again by the caller


def job_results(job: Job) -> Iterator[JobDone]:
    """The body of a job: its value, or the exception ``fn`` raised."""
    try:
        value = job.fn(job.item)
    except Exception as exc:  # noqa: BLE001 - raised again where the results are read
        yield JobDone(job.index, error=exc)
    else:
        yield JobDone(job.index, value)


def jobs_executor(workers: int, jobs: int, cluster=None) -> Executor:
    """Where :func:`run_jobs` runs ``jobs`` jobs: the Ray ``cluster`` when one is given, else
    ``workers`` worker processes (this process when one would do)."""
    if cluster is not None:
        return cluster.executor(job_results)
    if workers > 1 and jobs > 1:
        return ProcessPool(workers, body=job_results)
    return InProcess(job_results)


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

    def __init__(self, body: Callable[[Any], Iterable] = task_results) -> None:
        self._body = body
        self._tasks: list[Any] = []

    def submit(self, task: Any) -> None:
        self._tasks.append(task)

    def results(self) -> Iterator[Any]:
        while self._tasks:
            yield from self._body(self._tasks.pop(0))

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


def _worker(conn: Connection, parent_pid: int, setup: Callable[[], object] | None,
            body: Callable[[Any], Iterable]) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when workers stop
    _die_with_parent(parent_pid)
    if setup is not None:
        setup()
    while True:
        task = conn.recv()
        if task is None:
            return
        for item in body(task):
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
    remaining tasks still run. ``setup`` (picklable) runs in each worker before its first task;
    ``body`` (picklable) is what a worker runs for a task.
    """

    def __init__(self, workers: int, setup: Callable[[], object] | None = None,
                 body: Callable[[Any], Iterable] = task_results) -> None:
        self._size = workers
        self._setup = setup
        self._body = body
        self._ctx = mp.get_context("spawn")
        self._pending: list[Any] = []
        self._workers: list[_Worker] = []

    def submit(self, task: Any) -> None:
        self._pending.append(task)

    def _start(self) -> _Worker:
        parent, child = self._ctx.Pipe()
        proc = self._ctx.Process(target=_worker,
                                 args=(child, os.getpid(), self._setup, self._body), daemon=True)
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
