"""`bench run` end to end on a tiny suite: rows, run.json, resume, determinism, workers, failures.

Two produce types x one instance x all five methods, the offline `table` model and the coulomb
law: ten episodes. The fresh run is made once per module; every other run is compared with it.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path
from types import SimpleNamespace

import mujoco
import numpy
import pytest

import dfgrasp
from dfgrasp.bench import runner
from dfgrasp.bench.results import CALLS_FILE, EPISODES_FILE, read_calls, read_rows
from dfgrasp.bench.run_folder import read_run_json
from dfgrasp.bench.runner import episode_specs, run
from dfgrasp.bench.suite import ALL_METHODS, Suite, suite_of_run
from dfgrasp.cli import main
from dfgrasp.errors import CredentialsError
from dfgrasp.paths import REPO_ROOT
from dfgrasp.produce.store import load_instance
from tests.bench.hermetic import by_key, calls_by_episode, fresh_run, offline_env
from tests.reasoning.conftest import FakeServer, Scripted

TINY = Suite(name="tiny", produce=("strawberry", "apple"), instances=1, models=("table",),
             methods=ALL_METHODS, force_laws=("coulomb",))
TINY_TOML = """\
produce = ["strawberry", "apple"]
instances = 1
models = ["table"]
methods = ["paper", "reasoning-only", "deligrasp", "learned", "fixed-force", "oracle"]
force_laws = ["coulomb"]
"""
# (model, method, force law) of every episode of an instance; deligrasp keeps its own law and
# fixed-force has none, the others take the suite's
SERIES = {("table", "paper", "coulomb"), ("table", "reasoning-only", "coulomb"),
          ("table", "deligrasp", "deligrasp"), ("table", "learned", "coulomb"),
          ("-", "fixed-force", None), ("-", "oracle", "coulomb")}
LLM_METHODS = {"paper", "reasoning-only", "deligrasp", "learned"}
EXECUTED = {"success", "slip", "crush"}


@pytest.fixture(scope="module")
def workspace(tmp_path_factory, generated):
    root = tmp_path_factory.mktemp("runner")
    outcome = fresh_run(root, generated, TINY, workers=1)
    return SimpleNamespace(assets=root / "assets", fresh=root / "fresh", outcome=outcome,
                           rows=read_rows(root / "fresh"), calls=read_calls(root / "fresh"))


@pytest.fixture(autouse=True)
def env(monkeypatch, tmp_path):
    offline_env(monkeypatch, tmp_path)


def _instances(assets: Path):
    return [load_instance(assets / t / f"{t}-000") for t in TINY.produce]


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def test_fresh_run_writes_every_episode_once(workspace):
    specs = episode_specs(TINY, _instances(workspace.assets))
    assert len(specs) == 2 * len(SERIES)
    rows = workspace.rows
    assert [r.key for r in rows] == [s.key for s in specs]  # one worker: the spec order
    assert len(by_key(rows)) == len(specs)
    assert {(r.model, r.method, r.force_law) for r in rows} == SERIES
    lines = (workspace.fresh / EPISODES_FILE).read_text().splitlines()
    assert all(json.loads(line)["schema_version"] == 1 for line in lines)
    bad = [(r.key, r.outcome, r.reason) for r in rows if r.outcome not in EXECUTED]
    assert not bad, bad  # every episode of these graspable items was executed and scored
    assert all(r.reason and r.predicted_force_n > 0 for r in rows)
    assert workspace.outcome.written == len(specs) and workspace.outcome.skipped == 0
    assert not workspace.outcome.interrupted


def test_rows_carry_the_measured_reference_force_and_their_calls(workspace):
    truth = {i.name: i for i in _instances(workspace.assets)}
    assert all(i.ref_force_n is not None and i.ref_force_n > 0 for i in truth.values())
    logged = calls_by_episode(workspace.calls)
    for r in workspace.rows:
        inst = truth[r.instance]
        assert r.ref_force_n == inst.ref_force_n and r.true_mass_kg == inst.mass_kg
        if r.method in LLM_METHODS:
            assert r.llm_calls > 0 and len(logged[r.key]) == r.llm_calls
        else:
            assert r.llm_calls == 0 and r.key not in logged


def test_run_json_records_suite_versions_and_commit(workspace):
    meta = read_run_json(workspace.fresh)
    assert suite_of_run(workspace.fresh) == TINY
    v = meta["versions"]
    assert (v["dfgrasp"], v["mujoco"], v["numpy"]) == \
        (dfgrasp.__version__, mujoco.__version__, numpy.__version__)
    git = subprocess.run(["git", "-C", str(REPO_ROOT), "rev-parse", "HEAD"],
                         capture_output=True, text=True)
    if git.returncode == 0:
        assert re.fullmatch(rf"{git.stdout.strip()}(-dirty)?", meta["git_commit"])
    else:  # not a git checkout: recorded as unknown, not invented
        assert meta["git_commit"] is None
    assert "resumed" not in meta


def _lines(path: Path) -> list[str]:
    return path.read_text().splitlines(keepends=True)


def test_resume_after_a_kill_writes_exactly_the_missing_rows(workspace, tmp_path):
    run_dir = _copy(workspace.fresh, tmp_path / "killed")
    rows, k = _lines(run_dir / EPISODES_FILE), 2
    assert json.loads(rows[k])["method"] == "deligrasp"  # an episode with logged calls
    # Killed while writing row k: its calls were already logged (the writer logs calls first),
    # half of its row reached the disk, nothing after it did.
    (run_dir / EPISODES_FILE).write_text("".join(rows[:k]) + rows[k][: len(rows[k]) // 2])
    kept_keys = {json.loads(line)["key"] for line in rows[: k + 1]}
    calls = [c for c in _lines(run_dir / CALLS_FILE) if json.loads(c)["episode"] in kept_keys]
    (run_dir / CALLS_FILE).write_text("".join(calls))

    outcome = run(suite_of_run(run_dir), run_dir, workers=1, progress=False,
                  asset_root=workspace.assets)

    assert (outcome.written, outcome.skipped) == (len(rows) - k, k)
    after = _lines(run_dir / EPISODES_FILE)
    assert after[:k] == rows[:k]  # the rows before the kill, byte for byte
    assert len(after) == len(rows) and all(json.loads(line) for line in after)  # no torn line
    assert by_key(read_rows(run_dir)) == by_key(workspace.rows)
    # each episode's calls logged once, the torn episode's included
    assert calls_by_episode(read_calls(run_dir)) == calls_by_episode(workspace.calls)
    assert len(read_run_json(run_dir)["resumed"]) == 1


def test_resume_of_a_complete_run_writes_nothing(workspace, tmp_path):
    run_dir = _copy(workspace.fresh, tmp_path / "done")
    before = {f: (run_dir / f).read_bytes() for f in (EPISODES_FILE, CALLS_FILE)}
    outcome = run(suite_of_run(run_dir), run_dir, workers=1, progress=False,
                  asset_root=workspace.assets)
    assert (outcome.written, outcome.skipped) == (0, len(workspace.rows))
    assert {f: (run_dir / f).read_bytes() for f in before} == before
    meta = read_run_json(run_dir)
    assert meta["created"] == read_run_json(workspace.fresh)["created"]
    assert len(meta["resumed"]) == 1


def test_same_suite_gives_the_same_rows(workspace, tmp_path):
    run(TINY, tmp_path / "again", workers=1, progress=False, asset_root=workspace.assets)
    assert by_key(read_rows(tmp_path / "again")) == by_key(workspace.rows)
    assert calls_by_episode(read_calls(tmp_path / "again")) == calls_by_episode(workspace.calls)


def test_two_workers_give_the_serial_rows(workspace, tmp_path, monkeypatch):
    used = []
    executor_for = runner.executor_for

    def spy(*args, **kwargs):
        used.append(type(executor := executor_for(*args, **kwargs)).__name__)
        return executor

    monkeypatch.setattr(runner, "executor_for", spy)
    run(TINY, tmp_path / "parallel", workers=2, progress=False, asset_root=workspace.assets)
    assert used == ["ProcessPool"]  # the worker pool ran, not the in-process loop
    assert by_key(read_rows(tmp_path / "parallel")) == by_key(workspace.rows)
    assert calls_by_episode(read_calls(tmp_path / "parallel")) == \
        calls_by_episode(workspace.calls)


class AlwaysServer(FakeServer):
    """An OpenAI-style loopback server that answers every request with the same step."""

    def __init__(self, **step: object) -> None:
        super().__init__("openai")
        self.step = Scripted(**step)  # type: ignore[arg-type]

    def respond(self, body: dict):
        with self._lock:
            self.script.insert(0, self.step)
        return super().respond(body)


REFUSAL = "I'm sorry, but I can't help with estimating properties of food items."
GARBAGE = '{"friction": "quite grippy", "mass": "about an apple", "verdict": [1, 2}'


@pytest.mark.parametrize(("step", "raw"), [
    ({"reply": REFUSAL}, REFUSAL),
    ({"reply": GARBAGE}, GARBAGE),
    ({"status": 400}, '{"error": "scripted"}'),  # FakeServer's body for any error status
], ids=["refusal", "garbage", "http-400"])
def test_a_failing_model_gives_error_rows_and_spares_the_other_methods(
        workspace, tmp_path, monkeypatch, step, raw):
    server = AlwaysServer(**step)
    try:
        monkeypatch.setenv("DFGRASP_GPT4O_BASE_URL", server.url)
        monkeypatch.setenv("DFGRASP_GPT4O_API_KEY", "test-key")
        outcome = run(TINY.replace(models=("gpt4o",)), tmp_path / "run", workers=1,
                      progress=False, asset_root=workspace.assets)
    finally:
        server.close()
    rows = read_rows(tmp_path / "run")
    assert outcome.written == len(rows) == len(workspace.rows) and not outcome.interrupted
    assert server.requests and all(r["json"]["model"] == "gpt-4o" for r in server.requests)
    llm = [r for r in rows if r.method in LLM_METHODS]
    assert len(llm) == 2 * len(LLM_METHODS) and all(r.model == "gpt4o" for r in llm)
    for r in llm:
        assert r.outcome == "error" and raw in r.error, r.key
        assert r.predicted_force_n is None and r.executed_force_n is None
    fresh = by_key(workspace.rows)
    others = by_key([r for r in rows if r.method not in LLM_METHODS])
    assert others == {k: fresh[k] for k in others} and len(others) == 4


def _suite_file(tmp_path: Path) -> Path:
    path = tmp_path / "tiny.toml"
    path.write_text(TINY_TOML)
    return path


def test_cli_limit_writes_n_rows_and_resume_completes(workspace, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("DFGRASP_ASSETS_DIR", str(workspace.assets))
    out = tmp_path / "runs"
    args = ["--workers", "1", "--no-progress"]
    assert main(["run", "--suite", str(_suite_file(tmp_path)), "--limit", "3", "--out", str(out),
                 *args]) == 0
    (run_dir,) = out.iterdir()
    assert "3 episodes written, 0 already done" in capsys.readouterr().out
    fresh = by_key(workspace.rows)
    assert list(by_key(read_rows(run_dir)).values()) == list(fresh.values())[:3]
    assert main(["run", "--resume", str(run_dir), *args]) == 0
    assert "9 episodes written, 3 already done" in capsys.readouterr().out
    assert by_key(read_rows(run_dir)) == fresh


def test_missing_api_key_fails_before_any_work(tmp_path, capsys):
    out = tmp_path / "runs"
    assert main(["run", "--suite", str(_suite_file(tmp_path)), "--models", "gpt4o",
                 "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "gpt4o needs an API key" in err and "DFGRASP_GPT4O_API_KEY" in err
    assert not out.exists()
    assert not (tmp_path / "default-assets").exists()  # no instance was generated either
    with pytest.raises(CredentialsError, match="DFGRASP_GPT4O_API_KEY or OPENAI_API_KEY"):
        run(TINY.replace(models=("gpt4o",)), tmp_path / "run", progress=False,
            asset_root=tmp_path / "assets")
    assert not (tmp_path / "run").exists() and not (tmp_path / "assets").exists()


@pytest.mark.parametrize(("fraction", "n", "n_cal"),
                         [(0.34, 3, 1), (1 / 3, 3, 1), (0.5, 2, 1), (0.5, 4, 2), (0.1, 3, 1),
                          (0.9, 3, 2), (0.5, 1, 0), (0.0, 3, 0)])
def test_calibration_split_takes_the_nearest_count_and_keeps_a_test_instance(fraction, n, n_cal):
    items = [SimpleNamespace(produce="apple", seed=s, name=f"apple-s{s:04d}") for s in reversed(range(n))]
    split = runner.splits(items, fraction)
    assert sorted(k for k, v in split.items() if v == "calibration") == [f"apple-s{s:04d}" for s in range(n_cal)]
    assert len(split) == n
