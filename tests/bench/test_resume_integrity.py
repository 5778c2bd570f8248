"""A resume continues a run only under what decided its episodes, one process at a time, and a
run's completeness is counted against one recorded set of episodes (issue 22)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from dfgrasp.bench.report import write_report
from dfgrasp.bench.results import EPISODES_FILE, SET_ASIDE_FILE, read_rows
from dfgrasp.bench.run_folder import EXPECTED_FILE, RUN_FILE, locked, read_run_json
from dfgrasp.bench.run_metrics import load_run
from dfgrasp.bench.runner import run
from dfgrasp.bench.suite import Suite, suite_of_run
from dfgrasp.errors import ConfigError
from dfgrasp.learned import checkpoint
from tests.bench.hermetic import by_key, fresh_run, offline_env

# one instance, two methods, the offline model and one law: two episodes
SMALL = Suite(name="small", produce=("strawberry",), instances=1, models=("table",),
              methods=("paper", "oracle"), force_laws=("coulomb",))


@pytest.fixture(scope="module")
def fresh(tmp_path_factory, generated):
    root = tmp_path_factory.mktemp("resume")
    fresh_run(root, generated, SMALL)
    return root


@pytest.fixture
def copy(fresh, tmp_path, monkeypatch):
    offline_env(monkeypatch, tmp_path)
    run_dir = tmp_path / "run"
    shutil.copytree(fresh / "fresh", run_dir)
    return run_dir


def _resume(run_dir: Path, fresh: Path):
    return run(suite_of_run(run_dir), run_dir, progress=False, asset_root=fresh / "assets")


def _edit_run_json(run_dir: Path, edit) -> None:
    meta = json.loads((run_dir / RUN_FILE).read_text())
    edit(meta)
    (run_dir / RUN_FILE).write_text(json.dumps(meta))


def _drop_last_rows(run_dir: Path, n: int) -> None:
    lines = (run_dir / EPISODES_FILE).read_text().splitlines(keepends=True)
    (run_dir / EPISODES_FILE).write_text("".join(lines[:-n]))


def test_run_json_records_what_decides_the_episodes(copy):
    decided = read_run_json(copy)["decisions"]
    assert set(decided) == {"suite_sha256", "mujoco", "checkpoints"}
    assert set(decided["checkpoints"]) == {"volume", "grasp", "grip", "ranked"}
    assert all(len(sha) == 64 or sha == "missing" for sha in decided["checkpoints"].values())
    assert len(decided["checkpoints"]["volume"]) == 64
    assert (copy / EXPECTED_FILE).read_text().split() == [r.key for r in read_rows(copy)]


@pytest.mark.parametrize(("edit", "message"), [
    (lambda m: m["suite"].update(seed=7), "suite in run.json is not the one"),
    (lambda m: m["suite"].update(methods=["oracle"]), "suite in run.json is not the one"),
    (lambda m: m["decisions"].update(mujoco="3.0.0"), "MuJoCo 3.0.0 before"),
    (lambda m: m.pop("decisions"), "records none of what decides its episodes"),
    (lambda m: m.pop("endpoints"), "table: not recorded before"),
], ids=["seed", "methods", "mujoco", "no-decisions", "no-endpoints"])
def test_an_edited_run_json_is_refused_and_nothing_runs(copy, fresh, edit, message):
    _drop_last_rows(copy, 1)
    _edit_run_json(copy, edit)
    before = (copy / EPISODES_FILE).read_bytes()
    with pytest.raises(ConfigError, match=message):
        _resume(copy, fresh)
    assert (copy / EPISODES_FILE).read_bytes() == before


def test_a_resume_with_another_checkpoint_is_refused(copy, fresh, tmp_path, monkeypatch):
    other = tmp_path / "other.pt"
    other.write_bytes(checkpoint.PACKAGED.read_bytes() + b"\0")
    monkeypatch.setenv(checkpoint.ENV, str(other))
    _drop_last_rows(copy, 1)
    with pytest.raises(ConfigError, match="the volume checkpoint: [0-9a-f]{12} before"):
        _resume(copy, fresh)
    monkeypatch.delenv(checkpoint.ENV)  # the run's own checkpoint again: the resume completes
    assert _resume(copy, fresh).written == 1


def test_a_torn_middle_line_is_set_aside_and_the_resumed_run_is_complete(copy, fresh):
    lines = (copy / EPISODES_FILE).read_text().splitlines(keepends=True)
    torn = lines[1][: len(lines[1]) // 2] + "\n"
    (copy / EPISODES_FILE).write_text(lines[0] + torn + "".join(lines[2:]))
    assert load_run(copy).gaps()  # missing one episode, one unreadable line
    outcome = _resume(copy, fresh)
    assert (outcome.written, outcome.skipped) == (1, len(lines) - 1)
    assert (copy / SET_ASIDE_FILE).read_text() == torn  # kept, byte for byte
    assert by_key(read_rows(copy)) == by_key(read_rows(fresh / "fresh"))
    rm = load_run(copy)
    summary = write_report(copy).summary_text
    assert rm.gaps() == [] and f"complete: {len(lines)} of {len(lines)}" in summary


def test_rows_of_episodes_the_run_does_not_expect_are_named_and_left_out(copy):
    keys = (copy / EXPECTED_FILE).read_text().split()
    (copy / EXPECTED_FILE).write_text("\n".join(keys[:-1]) + "\n")
    rm = load_run(copy)
    assert len(rm.rows) == len(keys) - 1 and rm.foreign == 1
    assert any("1 row(s) of episodes expected.txt does not list" in g for g in rm.gaps())


def test_a_second_writer_of_a_run_folder_is_refused(copy, fresh):
    _drop_last_rows(copy, 1)
    with locked(copy):  # another bench run holds the folder
        with pytest.raises(ConfigError, match=r"being written by another bench run \(process "
                                              r"\d+\)"):
            _resume(copy, fresh)
    assert len(read_rows(copy)) == 1  # the refused resume wrote nothing
    assert _resume(copy, fresh).written == 1  # released: the resume runs
