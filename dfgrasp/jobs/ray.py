"""Tasks on Ray: a local Ray started for the run, or an existing cluster.

:class:`RayExecutor` is the second implementation of :class:`dfgrasp.jobs.executor.Executor`
(submit tasks, stream their results back, cancel): each :class:`~dfgrasp.jobs.executor.Task`
is one Ray task of one CPU, its results streamed back to the driver as they come (a Ray
streaming generator). Only the driver writes files.

What a worker needs travels through Ray's object store: each instance folder a task reads
(its ``folders``) is put there once per version and unpacked on a worker's node into a
temporary folder named by its content digest, so a worker needs the package installed but
none of the run's files. Everything else travels inside the task.

``prepare`` (the caller's) is applied to each task on the driver just before it starts: the
benchmark attaches there the Ray actors that serve its LLM models (``dfgrasp.bench.ray_models``).

A worker that dies mid-task (a crash in native code, an OOM kill, a lost node) has the task run
once more without the results that came back (``Task.remaining``); if that attempt dies too,
the task fails with the reason.
"""

from __future__ import annotations

import functools
import importlib.util
import logging
import os
import secrets
import shutil
import socket
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from dfgrasp.errors import ConfigError
from dfgrasp.jobs.executor import Task, TaskFailed, run_task
from dfgrasp.jobs.pack import InstancePack, pack_instance
from dfgrasp.provenance import git_commit

# Ray on a machine with only loopback: no usage statistics, and every listener on 127.0.0.1
# (without the second variable Ray swaps 127.0.0.1 for the machine's network address).
LOCAL_ENV = {"RAY_USAGE_STATS_ENABLED": "0", "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}
AUTH_VARS = ("RAY_AUTH_MODE", "RAY_AUTH_TOKEN", "RAY_AUTH_TOKEN_PATH")
CONNECT_TIMEOUT_S = 5.0  # an unreachable --ray-address fails after this long
WAIT_S = 0.2  # how often the driver's loop returns to Python (Ctrl-C is handled there)
RETRIES = 1  # extra attempts of a task whose worker died
ASSET_CACHE = "dfgrasp-ray-assets"  # under the worker node's temp folder


# ---------------------------------------------------------------- instance folders as objects


def unpack_instance(pack: InstancePack) -> Path:
    """The pack's folder on this node, written once per node and digest."""
    root = Path(tempfile.gettempdir()) / ASSET_CACHE / pack.digest
    target = root / pack.produce / pack.name
    return target if target.exists() else pack.write(root, replace=False)


# ---------------------------------------------------------------- what runs on a worker


@dataclass(frozen=True)
class _Versions:
    """What must match between driver and worker for the worker's rows to be the driver's."""

    dfgrasp: str
    mujoco: str
    numpy: str
    commit: str | None = None  # of the dfgrasp checkout; None where it is not a git checkout

    @classmethod
    @functools.cache
    def here(cls) -> _Versions:
        import mujoco
        import numpy

        import dfgrasp

        commit = git_commit()
        return cls(dfgrasp.__version__, mujoco.__version__, numpy.__version__,
                   commit.removesuffix("-dirty") if commit else None)

    def __str__(self) -> str:
        return (f"dfgrasp {self.dfgrasp} (commit {self.commit or 'unknown'}), "
                f"mujoco {self.mujoco}, numpy {self.numpy}")

    def check(self) -> None:
        mine = self.here()
        commits = (mine.commit, self.commit)
        if None in commits:  # a copy that is not a git checkout: its versions must do
            mine = replace(mine, commit=self.commit)
        if mine != self:
            raise ConfigError(f"this Ray worker has {mine}, the driver {self}: install the "
                              "driver's versions on every node")


def _run_on_worker(versions: _Versions, task: Task, *packs: InstancePack) -> Iterator:
    """A task's results, from its folders unpacked on this node (a Ray streaming generator's
    body)."""
    versions.check()
    for item in run_task(task.at(tuple(unpack_instance(p) for p in packs))):
        yield item.reason if isinstance(item, TaskFailed) else item


# ---------------------------------------------------------------- the driver side


@dataclass
class _Attempt:
    task: Task
    attempt: int = 0
    written: set[str] = field(default_factory=set)  # keys of the results that came back


class RayExecutor:
    """Tasks as Ray tasks of one CPU each, on the Ray this process is connected to.

    ``prepare``: applied to each task on the driver as it starts (``None``: as submitted).
    """

    def __init__(self, cluster: RayCluster,
                 prepare: Callable[[Task], Task] | None = None) -> None:
        self._cluster = cluster
        self._prepare = prepare
        self._pending: list[Task] = []
        self._running: dict[Any, _Attempt] = {}  # streaming generator -> its attempt

    def submit(self, task: Task) -> None:
        self._pending.append(task)

    def _start(self, job: _Attempt) -> None:
        task = job.task.remaining(job.written)  # a retry runs only what did not come back
        if self._prepare is not None:
            task = self._prepare(task)
        refs = [self._cluster.put_instance(d) for d in task.folders]
        gen = self._cluster.remote_run.remote(self._cluster.versions, task, *refs)
        self._running[gen] = job

    def results(self) -> Iterator[Any]:
        if self._pending:
            self._cluster.start()
        ray = self._cluster.ray
        while self._pending:
            self._start(_Attempt(self._pending.pop(0)))
        while self._running:
            ready, _ = ray.wait(list(self._running), num_returns=1, timeout=WAIT_S)
            for gen in ready:
                job = self._running[gen]
                try:
                    item = ray.get(next(gen))
                except StopIteration:
                    del self._running[gen]
                    continue
                except _died(ray) as exc:
                    del self._running[gen]
                    if job.attempt < RETRIES:
                        job.attempt += 1
                        self._start(job)
                    else:
                        yield TaskFailed(job.task, f"Ray worker died {job.attempt + 1} times "
                                                   f"running this task: {_cause(exc)}")
                    continue
                except ray.exceptions.RayError as exc:  # raised by our code, or the task
                    del self._running[gen]  # could not start (an import failed): no retry
                    yield TaskFailed(job.task, _cause(exc))
                    continue
                if isinstance(item, str):  # the task could not start on the worker
                    del self._running[gen]
                    yield TaskFailed(job.task, item)
                    continue
                key = getattr(item, "key", None)
                if key is not None:
                    job.written.add(key)
                yield item

    def cancel(self) -> None:
        self._pending.clear()
        running, self._running = self._running, {}
        for gen in running:
            self._cluster.ray.cancel(gen, force=True)


def _died(ray) -> tuple[type[Exception], ...]:
    """Ray's errors for a task whose worker process or node went away."""
    e = ray.exceptions
    return (e.WorkerCrashedError, e.NodeDiedError, e.LocalRayletDiedError,
            e.OutOfMemoryError, e.ObjectLostError)


def _cause(exc: BaseException) -> str:
    cause = getattr(exc, "cause", None)
    if cause is not None:
        return f"{type(cause).__name__}: {cause}"
    return f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"


class RayCluster:
    """The Ray a run uses: ``address`` names a cluster to connect to; None starts a local Ray
    of ``num_cpus`` CPUs bound to 127.0.0.1, which :meth:`close` stops. Ray starts on first
    use, so a run that needs no work starts none. A process already connected to Ray (a
    notebook, the tests) keeps its connection and its Ray is left running."""

    def __init__(self, address: str | None = None, num_cpus: int = 1) -> None:
        if importlib.util.find_spec("ray") is None:
            raise ConfigError("--executor ray needs Ray: pip install -e '.[ray]'")
        if address is not None:
            check_address(address)
        self.address = address
        self.num_cpus = num_cpus
        self._started = False
        self._env: dict[str, str | None] = {}
        self._token_dir: str | None = None
        self.ray: Any = None  # the ray module, once started
        self._packs: dict[tuple[Path, int], Any] = {}
        self.versions = _Versions.here()
        self.remote_run: Any = None  # the Ray remote function of a task, made once Ray runs

    def __enter__(self) -> RayCluster:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> None:
        if self.remote_run is not None:
            return
        if self.address is None:  # Ray reads these when it is imported
            for key, value in LOCAL_ENV.items():
                self._setenv(key, os.environ.get(key, value))
        import ray

        self.ray = ray
        if not ray.is_initialized():
            options: dict[str, Any] = dict(include_dashboard=False, log_to_driver=False,
                                           logging_level=logging.WARNING,
                                           configure_logging=False)
            if self.address is None:
                if not any(os.environ.get(v) for v in AUTH_VARS):
                    # Ray requires a token; one made for this run keeps ~/.ray untouched
                    self._token_dir = tempfile.mkdtemp(prefix="dfgrasp-ray-")
                    token = Path(self._token_dir) / "auth_token"
                    token.write_text(secrets.token_hex(32))
                    token.chmod(0o600)
                    self._setenv("RAY_AUTH_TOKEN_PATH", str(token))
                options.update(num_cpus=self.num_cpus, _node_ip_address="127.0.0.1")
            else:
                options["address"] = self.address
            try:
                with _loopback_only(self.address is None):
                    ray.init(**options)
            except Exception as exc:
                self.close()
                where = f"the Ray cluster at {self.address}" if self.address else "a local Ray"
                raise ConfigError(f"cannot start {where}: {type(exc).__name__}: {exc}") from None
            self._started = True
        self.remote_run = ray.remote(num_cpus=1, max_retries=0)(_run_on_worker)

    def _setenv(self, key: str, value: str) -> None:
        self._env.setdefault(key, os.environ.get(key))
        os.environ[key] = value

    def put_instance(self, directory: Path) -> Any:
        """The instance folder in the object store, put there once per version of its files
        (the driver rewrites ``meta.json`` after measuring a reference force)."""
        directory = Path(directory)
        key = (directory, max(p.stat().st_mtime_ns for p in directory.iterdir()))
        if key not in self._packs:
            self._packs[key] = self.ray.put(pack_instance(directory))
        return self._packs[key]

    def executor(self, prepare: Callable[[Task], Task] | None = None) -> RayExecutor:
        return RayExecutor(self, prepare)

    def close(self) -> None:
        """Stop the Ray this object started (by its own handle, never ``ray stop``)."""
        self._packs.clear()
        self.remote_run = None
        if self._started:
            self.ray.shutdown()
            self._started = False
        for key, value in self._env.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
        self._env.clear()
        if self._token_dir is not None:
            shutil.rmtree(self._token_dir, ignore_errors=True)
            self._token_dir = None


@contextmanager
def _loopback_only(local: bool) -> Iterator[None]:
    """A local Ray keeps every listener on 127.0.0.1, also where Ray was imported before
    ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0`` was set (it reads the variable on import)."""
    from ray._private import ray_constants

    before = ray_constants.ENABLE_RAY_CLUSTER
    if local:
        ray_constants.ENABLE_RAY_CLUSTER = False
    try:
        yield
    finally:
        ray_constants.ENABLE_RAY_CLUSTER = before


def check_address(address: str) -> None:
    """A cluster address must answer a TCP connection within seconds (``auto`` is Ray's)."""
    if address == "auto":
        return
    hostport = address.removeprefix("ray://")
    host, sep, port = hostport.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise ConfigError(f"--ray-address {address!r} is not HOST:PORT, ray://HOST:PORT or auto")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as exc:
        raise ConfigError(f"cannot reach the Ray cluster at {address} within "
                          f"{CONNECT_TIMEOUT_S:g} s: {exc.strerror or exc}") from None
