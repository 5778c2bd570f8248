"""The executor's jobs (`run_jobs`): instance generation, reference forces and dataset building
on the process pool, and Ctrl-C during `bench assets generate` (a subprocess, as a terminal
runs it; its workers found through /proc and checked by pid)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from dfgrasp.errors import DfgraspError
from dfgrasp.jobs.executor import InProcess, ProcessPool, jobs_executor, run_jobs
from dfgrasp.jobs.pack import pack_instance
from dfgrasp.paths import REPO_ROOT
from dfgrasp.produce.generate import generate_instance
from dfgrasp.produce.store import list_instances, load_instance
from tests.bench.test_reliability import _alive, _children, _wait_for


def _square(x: int) -> int:
    if x == 3:
        raise ValueError("three is refused")
    return x * x


def _die(x: int) -> int:
    os._exit(7)


@pytest.mark.parametrize("workers", [1, 2])
def test_jobs_come_back_in_order_and_a_jobs_exception_is_raised_as_it_was(workers):
    assert run_jobs(_square, [4, 1, 2], jobs_executor(workers, 3)) == [16, 1, 4]
    with pytest.raises(ValueError, match="three is refused"):
        run_jobs(_square, [1, 2, 3, 4], jobs_executor(workers, 4))


def test_a_worker_that_dies_is_an_error_naming_the_job():
    with pytest.raises(DfgraspError, match=r"_die of 5 did not finish: worker process died "
                                           r"\(exit code 7\)"):
        run_jobs(_die, [5], ProcessPool(1))


def test_jobs_executor_runs_a_single_job_here():
    assert isinstance(jobs_executor(4, 1), InProcess)
    assert isinstance(jobs_executor(2, 2), ProcessPool)


def test_a_pack_written_twice_replaces_the_folder_whole(tmp_path):
    pack = pack_instance(generate_instance("strawberry", 0, tmp_path / "made").directory)
    target = pack.write(tmp_path / "store")
    (target / "stale.txt").write_text("from an older generator")
    assert pack.write(tmp_path / "store") == target and not (target / "stale.txt").exists()
    assert pack_instance(target) == pack
    assert [p.name for p in (tmp_path / "store").rglob("*") if p.name.startswith(".")] == []


def test_ctrl_c_stops_assets_generate_within_seconds_and_leaves_whole_instances(tmp_path):
    assets = tmp_path / "assets"
    env = {**os.environ, "PYTHONPATH": str(REPO_ROOT), "DFGRASP_ASSETS_DIR": str(assets)}
    proc = subprocess.Popen([sys.executable, "-m", "dfgrasp.cli", "assets", "generate",
                             "--produce", "strawberry,apple,banana,orange", "--instances", "3",
                             "--workers", "2"], cwd=tmp_path, env=env, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for(lambda: proc.poll() is not None or list_instances(assets), 300,
                  "a first instance")
        assert proc.poll() is None, proc.communicate()
        workers = {p for p in _children(proc.pid) if _alive(p)}
        assert len(workers) >= 2  # the pool's two workers (and multiprocessing's tracker)
        t0 = time.monotonic()
        os.killpg(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, (out, err)
    assert time.monotonic() - t0 < 10
    assert "bench: interrupted" in err and "Traceback" not in err, err
    _wait_for(lambda: not any(_alive(p) for p in workers), 5, f"workers {workers} to end")
    made = list_instances(assets)
    assert 1 <= len(made) < 12  # stopped before the end; what was made is whole
    for directory in made:
        load_instance(directory)
    assert [p for p in assets.rglob("*") if p.name.startswith(".")] == []
