"""Tasks on Ray: a local Ray started for the run, or an existing cluster.

:class:`RayExecutor` is the second implementation of :class:`dfgrasp.bench.executor.Executor`
(submit tasks, stream their results back, cancel). A run's task is one instance, as with the
process pool: its scene compiled once, its episodes in sequence, each row streamed back to the
driver as its episode ends (a Ray streaming generator). Only the driver writes the run's files.
The jobs of ``executor.run_jobs`` (instance generation, reference forces, dataset building)
run the same way, one Ray task each.

What a worker needs travels through Ray's object store: each instance folder (``meta.json``
and its meshes) is put there once per version and unpacked on a worker's node into a temporary
folder named by its content digest, so a worker needs the package installed but none of the
run's files. The suite travels inside the task; a generated instance comes back as bytes.

LLM calls: a model with a remote endpoint is served by one Ray actor on the driver's node
that owns the model's only client, so its response cache, its concurrency limit and its
retry backoff are shared by every worker, and the API key goes to that actor only (when the
driver is not a cluster node, the actor runs on another node).
Offline models (``table``, ``naive``) have no cache, limit or key to share and are answered
inside the worker.

A worker that dies mid-instance (a crash in native code, an OOM kill, a lost node) has the
instance's unfinished episodes run once more; if that attempt dies too, they become error
rows with the reason.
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
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from dfgrasp.bench.episodes import InstanceTask
from dfgrasp.bench.executor import InstancePack, Job, TaskFailed, pack_instance, task_results
from dfgrasp.errors import ConfigError
from dfgrasp.types import EpisodeResult

# Ray on a machine with only loopback: no usage statistics, and every listener on 127.0.0.1
# (without the second variable Ray swaps 127.0.0.1 for the machine's network address).
LOCAL_ENV = {"RAY_USAGE_STATS_ENABLED": "0", "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}
AUTH_VARS = ("RAY_AUTH_MODE", "RAY_AUTH_TOKEN", "RAY_AUTH_TOKEN_PATH")
CONNECT_TIMEOUT_S = 5.0  # an unreachable --ray-address fails after this long
WAIT_S = 0.2  # how often the driver's loop returns to Python (Ctrl-C is handled there)
RETRIES = 1  # extra attempts of an instance whose worker died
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
        from dfgrasp.bench.results import git_commit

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


class ServedClient:
    """A worker's stand-in for an LLM client: every call goes to the model's one actor."""

    def __init__(self, name: str, actor: Any) -> None:
        self.name = name
        self._actor = actor

    def complete(self, messages, **kwargs):
        import ray

        return ray.get(self._actor.complete.remote(messages, **kwargs))

    def close(self) -> None:
        pass


class ModelServer:
    """Owns a model's client (cache, concurrency limit, backoff, circuit breaker); runs as a
    Ray actor. ``setup`` joins the run's shared breakers where their folder is reachable."""

    def __init__(self, model: str, settings: Any, setup: Callable[[], object] | None) -> None:
        from dfgrasp.reasoning.models import shared_client

        if setup is not None:
            setup()
        self._client = shared_client(model, settings)

    def complete(self, messages, **kwargs):
        return self._client.complete(messages, **kwargs)


def _folders(task: InstanceTask | Job) -> tuple[Path, ...]:
    """The instance folders a task reads (they travel to its worker)."""
    if isinstance(task, Job):
        return task.folders
    return (task.instance_dir, *task.distractor_dirs)


def _at(task: InstanceTask | Job, folders: tuple[Path, ...]) -> InstanceTask | Job:
    """The task reading ``folders``, its folders' copies on the worker's node."""
    if isinstance(task, Job):
        return task.at(folders)
    return replace(task, instance_dir=folders[0], distractor_dirs=folders[1:])


def _run_on_worker(body: Callable[[Any], Iterable], versions: _Versions,
                   servers: dict[str, tuple[str, Any]], task: InstanceTask | Job,
                   *packs: InstancePack) -> Iterator:
    """A task's results, from its folders unpacked on this node (a Ray streaming generator's
    body)."""
    versions.check()
    from dfgrasp.reasoning.models import serve_clients

    serve_clients({model: ServedClient(name, actor) for model, (name, actor) in servers.items()})
    for item in body(_at(task, tuple(unpack_instance(p) for p in packs))):
        yield item.reason if isinstance(item, TaskFailed) else item


# ---------------------------------------------------------------- the driver side


@dataclass
class _Attempt:
    task: InstanceTask | Job
    attempt: int = 0
    written: set[str] = field(default_factory=set)  # keys of the episode rows that came back


class RayExecutor:
    """Tasks as Ray tasks of one CPU each, on the Ray this process is connected to.

    ``body`` is what a worker runs for a task: ``task_results`` (an instance task's rows, or
    the reason it could not start) or ``job_results`` (a job of ``run_jobs``).
    """

    def __init__(self, cluster: RayCluster, body: Callable[[Any], Iterable] = task_results,
                 setup: Callable[[], object] | None = None) -> None:
        self._cluster = cluster
        self._body = body
        self._setup = setup  # for the model actors: the run's shared circuit breakers
        self._pending: list[InstanceTask | Job] = []
        self._running: dict[Any, _Attempt] = {}  # streaming generator -> its attempt

    def submit(self, task: InstanceTask | Job) -> None:
        self._pending.append(task)

    def _start(self, job: _Attempt) -> None:
        task, servers = job.task, {}
        if job.written:  # a retry runs only the episodes the dead worker did not finish
            task = replace(task, specs=tuple(s for s in task.specs if s.key not in job.written))
        if not isinstance(task, Job):
            servers = self._cluster.model_servers(task.suite, self._setup)
        refs = [self._cluster.put_instance(d) for d in _folders(task)]
        gen = self._cluster.remote_run.remote(self._body, self._cluster.versions, servers,
                                              task, *refs)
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
                                                   f"running this instance: {_cause(exc)}")
                    continue
                except ray.exceptions.RayError as exc:  # raised by our code, or the task
                    del self._running[gen]  # could not start (an import failed): no retry
                    yield TaskFailed(job.task, _cause(exc))
                    continue
                if isinstance(item, str):  # the task could not start on the worker
                    del self._running[gen]
                    yield TaskFailed(job.task, item)
                    continue
                if isinstance(item, EpisodeResult):
                    job.written.add(item.key)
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
        self._servers: dict[str, tuple[str, Any]] = {}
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
        """The instance folder in the object store, put there once per version of its
        ``meta.json`` (which the driver rewrites after measuring a reference force)."""
        from dfgrasp.produce.store import META_FILE

        key = (Path(directory), (Path(directory) / META_FILE).stat().st_mtime_ns)
        if key not in self._packs:
            self._packs[key] = self.ray.put(pack_instance(directory))
        return self._packs[key]

    def model_servers(self, suite, setup: Callable[[], object] | None = None
                      ) -> dict[str, tuple[str, Any]]:
        """The actor of every remote model the suite asks, made on first need."""
        from dfgrasp.methods import METHODS
        from dfgrasp.reasoning.models.registry import resolve

        if not any(METHODS.get(m).uses_model for m in suite.methods):
            return {}
        for model in suite.models:
            endpoint = resolve(model)
            if endpoint.spec.offline or model in self._servers:
                continue
            self._servers[model] = (endpoint.name,
                                    self._model_actor(model, endpoint, suite.llm, setup))
        return {m: self._servers[m] for m in suite.models if m in self._servers}

    def _model_actor(self, model: str, endpoint, settings: Any,
                     setup: Callable[[], object] | None) -> Any:
        from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

        ray = self.ray
        names = {v for v in os.environ if v.startswith("DFGRASP_")}
        if endpoint.key_source:
            names.add(endpoint.key_source)
        env = {v: os.environ[v] for v in names}
        here = ray.get_runtime_context().get_node_id()
        actor = ray.remote(num_cpus=0, max_concurrency=32)(ModelServer)
        return actor.options(
            runtime_env={"env_vars": env},
            scheduling_strategy=NodeAffinitySchedulingStrategy(here, soft=True),
        ).remote(model, settings, setup)

    def executor(self, body: Callable[[Any], Iterable] = task_results,
                 setup: Callable[[], object] | None = None) -> RayExecutor:
        return RayExecutor(self, body, setup)

    def close(self) -> None:
        """Stop the Ray this object started (by its own handle, never ``ray stop``)."""
        self._packs.clear()
        for _, actor in self._servers.values():  # on a cluster they would outlive the run
            self.ray.kill(actor)
        self._servers.clear()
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
