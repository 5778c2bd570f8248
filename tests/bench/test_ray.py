"""`--executor ray`: the process pool's rows, instances and datasets from Ray workers; retries,
Ctrl-C, resume.

One local Ray for the module (starting one costs seconds and ~470 MB), bound to 127.0.0.1 with
usage statistics off and its own auth token, stopped at the end by ``ray.shutdown()``. Each run
below connects to it (a connected process keeps its Ray) instead of starting its own.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, replace
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

ray = pytest.importorskip("ray", reason="Ray is the optional extra: pip install -e '.[ray]'")

from dfgrasp.jobs import ray as ray_executor  # noqa: E402
from dfgrasp.jobs.executor import TaskFailed, iter_jobs, jobs_executor  # noqa: E402
from dfgrasp.jobs.ray import ASSET_CACHE, RayCluster, RayExecutor  # noqa: E402
from dfgrasp.bench.results import EPISODES_FILE, read_calls, read_rows  # noqa: E402
from dfgrasp.bench.runner import run  # noqa: E402
from dfgrasp.bench.suite import Suite, load_suite  # noqa: E402
from dfgrasp.cli import main  # noqa: E402
from dfgrasp.errors import ConfigError  # noqa: E402
from dfgrasp.produce.generate import generate_set  # noqa: E402
from dfgrasp.produce.store import read_meta  # noqa: E402
from tests.bench.hermetic import by_key, calls_by_episode, offline_env  # noqa: E402
from tests.reasoning.conftest import FakeServer  # noqa: E402

TYPES = ("strawberry", "apple")
SMALL = Suite(name="small", produce=TYPES, instances=1, models=("table",),
              methods=("paper", "deligrasp", "fixed-force", "oracle"),
              force_laws=("coulomb",))
N_EPISODES = len(TYPES) * len(SMALL.methods)
# the default suite over TYPES: every method and force law, its perception and settings
DEFAULT_LIKE = load_suite("default").replace(produce=TYPES, categories=(), instances=1)


@pytest.fixture(scope="module")
def cluster():
    """The module's local Ray: loopback only, no usage statistics, stopped by its handle."""
    if ray.is_initialized():
        pytest.fail("a Ray connection exists before the module's own")
    with RayCluster(num_cpus=2) as c:
        c.start()
        ctx = ray.get_runtime_context()
        assert ray.nodes()[0]["NodeManagerAddress"] == "127.0.0.1"
        assert os.environ["RAY_USAGE_STATS_ENABLED"] == "0" and ctx.get_node_id()
        yield c
    assert not ray.is_initialized()


@pytest.fixture(scope="module")
def pool(tmp_path_factory, cluster):
    """Fresh instances and the 2-process pool's run of SMALL over them, the reference."""
    root = tmp_path_factory.mktemp("ray")
    with pytest.MonkeyPatch.context() as mp:
        offline_env(mp, root)
        generate_set(list(TYPES), [0], root / "made", workers=1, progress=False)
        shutil.copytree(root / "made", root / "pool-assets")
        run(SMALL, root / "pool", workers=2, progress=False, asset_root=root / "pool-assets")
    return SimpleNamespace(root=root, rows=by_key(read_rows(root / "pool")),
                           calls=calls_by_episode(read_calls(root / "pool")))


@pytest.fixture(autouse=True)
def env(monkeypatch, tmp_path):
    offline_env(monkeypatch, tmp_path)


def _assets(pool, tmp_path: Path, measured: bool = True) -> Path:
    """A copy of the pool's instances, or of them as generated (no reference force yet)."""
    source = pool.root / ("pool-assets" if measured else "made")
    return Path(shutil.copytree(source, tmp_path / "assets"))


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}


def test_ray_gives_the_process_pools_rows_and_reference_forces(pool, tmp_path):
    """The default suite's methods and laws; the reference forces measured on each executor."""
    runs = {}
    for kind in ("process", "ray"):
        assets = Path(shutil.copytree(pool.root / "made", tmp_path / kind / "assets"))
        outcome = run(DEFAULT_LIKE, tmp_path / kind / "run", workers=2, progress=False,
                      asset_root=assets, executor=kind)
        runs[kind] = (outcome, by_key(read_rows(tmp_path / kind / "run")),
                      calls_by_episode(read_calls(tmp_path / kind / "run")), _files(assets))
    (outcome, rows, calls, files), pool_run = runs["ray"], runs["process"]
    assert (outcome.written, outcome.skipped, outcome.interrupted) == (len(rows), 0, 0)
    assert {r["method"] for r in rows.values()} == set(DEFAULT_LIKE.methods)
    assert {r["force_law"] for r in rows.values()} >= set(DEFAULT_LIKE.force_laws)
    assert len(rows) == pool_run[0].written > N_EPISODES
    assert rows == pool_run[1] and calls == pool_run[2]
    assert files == pool_run[3]  # meta.json with its reference force, byte for byte
    for t in TYPES:
        assert read_meta(tmp_path / "ray" / "assets" / t / f"{t}-000")["reference_force"][
            "force_n"] > 0


@dataclass(frozen=True)
class _WhereItRan:
    """A task that reports where the worker found its folder (as its failure reason)."""

    folder: Path

    @property
    def folders(self):
        return (self.folder,)

    def at(self, folders):
        return _WhereItRan(folders[0])

    def remaining(self, done):
        return self

    def run(self):
        files = sorted(p.name for p in self.folder.iterdir())
        yield TaskFailed(self, f"{self.folder}|{','.join(files)}")


def test_instances_reach_the_workers_through_the_object_store(cluster, pool, tmp_path):
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    source = pool.root / "made" / "apple" / "apple-000"
    executor = cluster.executor()
    executor.submit(_WhereItRan(source))
    (failed,) = list(executor.results())
    where, files = failed.reason.split("|")
    where = Path(where)
    assert where != source and where.is_relative_to(Path(tempfile.gettempdir()) / ASSET_CACHE)
    assert files.split(",") == sorted(p.name for p in source.iterdir())
    assert all((where / p.name).read_bytes() == p.read_bytes() for p in source.iterdir())


@dataclass(frozen=True)
class _Dying:
    """An instance task whose worker dies after its first row, ``deaths`` times."""

    task: Any
    marks: Path
    deaths: int

    @property
    def folders(self):
        return self.task.folders

    def at(self, folders):
        return replace(self, task=self.task.at(folders))

    def remaining(self, done):
        return replace(self, task=self.task.remaining(done))

    def run(self):
        name = self.task.specs[0].instance
        for k, item in enumerate(self.task.run()):
            yield item
            died = len(list(self.marks.glob(f"{name}-*")))
            if k == 0 and died < self.deaths:
                (self.marks / f"{name}-{died}").touch()
                time.sleep(0.5)  # the row reaches the driver first
                os._exit(9)


@pytest.mark.parametrize("deaths", [1, 2], ids=["dies-once", "dies-twice"])
def test_a_dead_worker_retries_its_instance_once_then_gives_error_rows(
        pool, tmp_path, monkeypatch, deaths):
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    marks = tmp_path / "marks"
    marks.mkdir()
    monkeypatch.setattr(RayCluster, "executor", lambda self, prepare=None: RayExecutor(
        self, lambda task: _Dying(prepare(task) if prepare else task, marks, deaths)))
    outcome = run(SMALL, tmp_path / "run", workers=2, progress=False,
                  asset_root=_assets(pool, tmp_path), executor="ray")
    rows = by_key(read_rows(tmp_path / "run"))
    assert outcome.written == len(rows) == N_EPISODES  # every episode once, none repeated
    assert len(list(marks.iterdir())) == len(TYPES) * deaths
    if deaths == 1:  # the retry ran the episodes the dead worker had not finished
        assert rows == pool.rows
        return
    for inst in (f"{t}-000" for t in TYPES):
        mine = [r for r in rows.values() if r["instance"] == inst]
        good = [r for r in mine if r["outcome"] != "error"]
        assert [pool.rows[r["key"]] for r in good] == good and len(good) == 2  # one per attempt
        for r in (r for r in mine if r["outcome"] == "error"):
            assert r["reason"].startswith("Ray worker died 2 times running this task")


def test_ctrl_c_cancels_the_tasks_and_resume_completes(pool, tmp_path):
    run_dir = tmp_path / "run"
    assets = _assets(pool, tmp_path)
    sent = {}

    def interrupt_after_first_row():
        while not (run_dir / EPISODES_FILE).exists() or not (run_dir / EPISODES_FILE).read_text():
            time.sleep(0.05)
        sent["at"] = time.monotonic()
        os.kill(os.getpid(), signal.SIGINT)

    threading.Thread(target=interrupt_after_first_row, daemon=True).start()
    outcome = run(SMALL, run_dir, workers=2, progress=False, asset_root=assets, executor="ray")
    stopped_s = time.monotonic() - sent["at"]
    kept = len(read_rows(run_dir))
    assert outcome.interrupted == signal.SIGINT and 1 <= kept < N_EPISODES, (outcome, kept)
    assert outcome.written == kept  # a row written is a row counted
    assert stopped_s < 10, stopped_s  # "within seconds", not after the remaining episodes
    deadline = time.monotonic() + 10  # the cancelled tasks' workers were killed: CPUs free
    while ray.available_resources().get("CPU", 0) < 2 and time.monotonic() < deadline:
        time.sleep(0.1)
    assert ray.available_resources().get("CPU", 0) == 2
    again = run(SMALL, run_dir, workers=2, progress=False, asset_root=assets, executor="ray")
    assert (again.written, again.skipped) == (N_EPISODES - kept, kept)
    assert by_key(read_rows(run_dir)) == pool.rows


def test_a_remote_model_is_served_by_one_client_on_the_driver(pool, tmp_path, monkeypatch):
    """The workers started before the key was set: only the driver's actor has it. Its cache
    is the driver's: a second run asks the server nothing."""
    server = FakeServer("openai")
    suite = SMALL.replace(models=("gpt4o",))
    try:
        monkeypatch.setenv("DFGRASP_GPT4O_BASE_URL", server.url)
        monkeypatch.setenv("DFGRASP_GPT4O_API_KEY", "test-key")
        assets = _assets(pool, tmp_path)
        run(suite, tmp_path / "pool", workers=2, progress=False, asset_root=assets)
        asked = len(server.requests)
        monkeypatch.setenv("DFGRASP_CACHE_DIR", str(tmp_path / "ray-cache"))
        run(suite, tmp_path / "ray", workers=2, progress=False, asset_root=assets,
            executor="ray")
        assert len(server.requests) == 2 * asked > 0  # an empty cache: asked again, as often
        run(suite, tmp_path / "ray-again", workers=2, progress=False, asset_root=assets,
            executor="ray")
        assert len(server.requests) == 2 * asked  # the actor's cache answered everything
    finally:
        server.close()
    rows = by_key(read_rows(tmp_path / "ray"))
    assert all(r["outcome"] != "error" for r in rows.values())
    assert rows == by_key(read_rows(tmp_path / "pool"))
    assert calls_by_episode(read_calls(tmp_path / "ray")) == \
        calls_by_episode(read_calls(tmp_path / "pool"))


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_an_unreachable_cluster_fails_fast_naming_the_address(tmp_path, capsys):
    address = f"127.0.0.1:{_closed_port()}"
    t0 = time.monotonic()
    assert main(["run", "--suite", "smoke", "--executor", "ray", "--ray-address", address,
                 "--out", str(tmp_path / "runs"), "--no-progress"]) == 2
    assert time.monotonic() - t0 < ray_executor.CONNECT_TIMEOUT_S + 5
    err = capsys.readouterr().err
    assert f"bench: error: cannot reach the Ray cluster at {address}" in err
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize(("args", "message"), [
    (["--ray-address", "127.0.0.1:6379"], "needs the ray executor"),
    (["--executor", "ray", "--ray-address", "nowhere"], "is not HOST:PORT"),
])
def test_bad_executor_options_are_errors(tmp_path, capsys, args, message):
    assert main(["run", "--suite", "smoke", *args, "--out", str(tmp_path / "runs"),
                 "--no-progress"]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "runs").exists()


def test_a_suite_file_names_its_executor(tmp_path, capsys):
    from dfgrasp.bench.suite import load_suite

    path = tmp_path / "s.toml"
    path.write_text('produce = ["apple"]\n[executor]\nkind = "ray"\n')
    assert load_suite(str(path)).executor.kind == "ray"
    path.write_text('produce = ["apple"]\n[executor]\nkind = "dask"\n')
    assert main(["run", "--suite", str(path), "--out", str(tmp_path / "runs")]) == 2
    assert "[executor] kind = \"dask\": unknown name; known: process, ray" in capsys.readouterr().err


def _ray_jobs(monkeypatch) -> list[str]:
    """The names of the functions whose jobs go to Ray, as they are submitted."""
    names: list[str] = []
    submit = RayExecutor.submit

    def spy(self, task):
        fn = getattr(task, "fn", None)
        if fn is not None:
            names.append(getattr(fn, "func", fn).__name__)
        submit(self, task)

    monkeypatch.setattr(RayExecutor, "submit", spy)
    return names


def test_assets_generate_makes_and_measures_instances_on_ray(pool, tmp_path, monkeypatch,
                                                               capsys):
    """Generated and measured by Ray workers, written here: the files the pool's run made."""
    assets = tmp_path / "assets"
    monkeypatch.setenv("DFGRASP_ASSETS_DIR", str(assets))
    jobs = _ray_jobs(monkeypatch)
    assert main(["assets", "generate", "--produce", ",".join(TYPES), "--instances", "1",
                 "--executor", "ray", "--workers", "2"]) == 0
    assert jobs == ["_generate_pack"] * 2 + ["reference_details"] * 2
    assert _files(assets) == _files(pool.root / "pool-assets")
    assert "apple-000" in capsys.readouterr().out


def _dataset_arrays(folder: Path) -> dict[str, np.ndarray]:
    (data,) = folder.glob("*.npz")
    with np.load(data) as arrays:
        return dict(arrays)


@pytest.mark.parametrize("kind", ["volume", "grasp"])
def test_a_dataset_built_on_ray_is_the_process_pools(cluster, tmp_path, monkeypatch, kind):
    args = {"volume": ["--seeds", "2", "--placements", "1"],
            "grasp": ["--seeds", "2", "--scenes", "tabletop", "--candidates", "4"]}[kind]
    jobs = _ray_jobs(monkeypatch)
    built = {}
    for executor in ("process", "ray"):
        assert main(["dataset", kind, "--out", str(tmp_path / executor), "--produce", "apple",
                     *args, "--workers", "2", "--executor", executor, "--no-progress"]) == 0
        built[executor] = _dataset_arrays(tmp_path / executor)
        assert len(jobs) == {"process": 0, "ray": 2 if kind == "volume" else 4}[executor], jobs
    pool_arrays, ray_arrays = built["process"], built["ray"]
    assert pool_arrays.keys() == ray_arrays.keys() and len(pool_arrays["seed"]) == 2
    for name, value in pool_arrays.items():
        np.testing.assert_array_equal(ray_arrays[name], value, err_msg=name)


def _sleep(seconds: float) -> float:
    time.sleep(seconds)
    return seconds


def test_ctrl_c_cancels_the_remaining_ray_jobs(cluster):
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    got = []
    with pytest.raises(KeyboardInterrupt):
        for item in iter_jobs(_sleep, [0.1] + [60.0] * 4, jobs_executor(2, 5, cluster)):
            got.append(item)
            t0 = time.monotonic()  # Ctrl-C while the driver waits for the long jobs
            threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT)).start()
    assert time.monotonic() - t0 < 10  # not after the sleeps
    assert got == [(0, 0.1)]
    deadline = time.monotonic() + 10  # the cancelled jobs' workers were killed: CPUs free
    while ray.available_resources().get("CPU", 0) < 2 and time.monotonic() < deadline:
        time.sleep(0.1)
    assert ray.available_resources().get("CPU", 0) == 2


def test_a_worker_with_other_versions_refuses_the_task():
    import mujoco

    here = ray_executor._Versions.here()
    driver = ray_executor._Versions("0.0.1", "3.0.0", "1.0.0")
    with pytest.raises(ConfigError, match=rf"this Ray worker has dfgrasp .*, mujoco "
                       rf"{mujoco.__version__}, .*, the driver dfgrasp 0.0.1 .*, mujoco 3.0.0"):
        driver.check()
    other_checkout = ray_executor.replace(here, commit="0" * 40)
    if here.commit is not None:  # same versions from another commit: refused too
        with pytest.raises(ConfigError, match=f"commit {'0' * 40}"):
            other_checkout.check()
    here.check()  # the same versions pass
