"""Methods as policies, user policies in `bench run --policy`, and the tuning example."""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest

from dfgrasp.bench.results import read_rows
from dfgrasp.cli import main
from dfgrasp.env import HoldForce, SlipStepForce, load_policy_factory, plan_policy
from dfgrasp.env.policies import HOLDING_PHASES
from dfgrasp.errors import ConfigError
from dfgrasp.methods import METHODS
from dfgrasp.paths import REPO_ROOT
from dfgrasp.sim.episode import PHASES
from dfgrasp.sim.observe import GRIPPER
from dfgrasp.types import AdaptiveForce, GraspPlan, GraspPose

POSE = GraspPose((0.0, 0.0, 0.03), 0.0, 0.08, 0.05)
USER_POLICY = textwrap.dedent("""\
    import numpy as np

    class Firm:
        def __init__(self, volume):
            self.force = 2000.0 * 9.81 * volume  # twice water's weight of the perceived box
        def __call__(self, obs):
            return np.array([self.force])

    def make_policy(label, perception):
        assert label == perception.label and perception.grasp is not None
        return Firm(perception.box.volume_m3)
""")


def _obs(phase: str, slip: float, t: float) -> dict:
    return {"phase": np.int64(PHASES.index(phase)), "slip_speed": np.array([slip]),
            "time": np.array([t])}


def test_any_plan_becomes_a_policy_without_special_cases():
    held = plan_policy(GraspPlan("anything", 250.0, POSE, None), GRIPPER)
    assert isinstance(held, HoldForce) and held.force_n == GRIPPER.max_force_n  # the limit
    adaptive = plan_policy(GraspPlan("x", 2.0, POSE, None, adaptive=AdaptiveForce(0.4, 3.0, 0.01)),
                           GRIPPER)
    assert isinstance(adaptive, SlipStepForce)
    assert adaptive(_obs("close", 1.0, 0.5))[0] == 2.0  # slip outside holding: ignored
    assert adaptive(_obs("lift", 1.0, 1.0))[0] == pytest.approx(2.4)
    assert adaptive(_obs("lift", 1.0, 1.05))[0] == pytest.approx(2.4)  # cooling down
    assert adaptive(_obs("hold", 1.0, 1.1))[0] == pytest.approx(2.8)
    assert adaptive(_obs("hold", 0.001, 1.3))[0] == pytest.approx(2.8)  # no slip felt
    assert adaptive(_obs("shake", 1.0, 1.4))[0] == pytest.approx(3.0)  # capped
    assert HOLDING_PHASES == {PHASES.index(p) for p in ("lift", "hold", "shake")}
    # every method holds or steps its plan's force, but the controller learned in the
    # environment, which brings its own policy
    assert {m for m in METHODS.names() if METHODS.get(m).policy is not plan_policy} == \
        {"rl-grip"}


def test_a_policy_path_that_does_not_import_names_what_is_valid(tmp_path):
    with pytest.raises(ConfigError, match="MODULE:FUNCTION"):
        load_policy_factory("no_colon_here")
    with pytest.raises(ConfigError, match="'no_such_pkg.mod' does not import"):
        load_policy_factory("no_such_pkg.mod:make_policy")
    with pytest.raises(ConfigError, match="does not exist"):
        load_policy_factory(f"{tmp_path}/missing.py:make_policy")
    (tmp_path / "mine.py").write_text(USER_POLICY)
    with pytest.raises(ConfigError, match="no callable 'make_polcy'; callables there: .*make_policy"):
        load_policy_factory(f"{tmp_path}/mine.py:make_polcy")
    assert load_policy_factory(f"{tmp_path}/mine.py:make_policy").__name__ == "make_policy"


def test_cli_refuses_a_policy_that_does_not_import(capsys, tmp_path):
    assert main(["run", "--policy", "no_such_pkg.mod:make_policy", "--produce", "apple",
                 "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("bench: error:") and "does not import" in err
    assert not list(tmp_path.iterdir())  # refused before any work


def test_bench_run_scores_a_user_policy_beside_a_built_in_method(tmp_path, assets, capsys):
    (tmp_path / "mine.py").write_text(USER_POLICY)
    policy = f"{tmp_path}/mine.py:make_policy"
    code = main(["run", "--suite", "smoke", "--produce", "apple,strawberry", "--instances", "1",
                 "--methods", "oracle", "--policy", policy, "--workers", "1", "--out",
                 str(tmp_path / "runs"), "--no-progress"])
    assert code == 0
    out = capsys.readouterr().out
    assert f"policy:{policy}" in out  # its own report lines
    rows = read_rows(next((tmp_path / "runs").iterdir()))
    mine = [r for r in rows if r.method == f"policy:{policy}"]
    assert len(mine) == 2 and all(r.outcome in ("success", "slip", "crush") for r in mine)
    assert all(r.predicted_force_n == r.executed_force_n > 0 for r in mine)
    assert {r.method for r in rows} == {"oracle", f"policy:{policy}"}


def test_the_tuning_example_runs_end_to_end_at_a_tiny_size(tmp_path, monkeypatch, capsys):
    from examples import tune_grasp_policy as example

    monkeypatch.setenv("PYTHONPATH", str(REPO_ROOT))
    out = tmp_path / "runs"
    code = example.main(["--produce", "apple", "--iterations", "1", "--population", "2",
                         "--out", str(out)])
    assert code == 0
    tuned = json.loads((out / "tuned_policy.json").read_text())
    assert set(tuned) == {"a", "b"} and tuned["a"] > 0
    rows = read_rows(next(p for p in out.iterdir() if p.is_dir()))
    assert rows and all(r.method.startswith("policy:") for r in rows)
    assert "iteration 1: best reward" in capsys.readouterr().out


HANGING_POLICY = textwrap.dedent("""\
    import time

    def make_policy(label, perception):
        def policy(obs):
            if obs["phase"] >= 2:  # once closed: never returns
                while True:
                    time.sleep(0.01)
            return [5.0]
        return policy
""")


def test_a_policy_that_never_returns_ends_as_an_error_row_and_the_run_completes(
        tmp_path, assets, capsys):
    (tmp_path / "hang.py").write_text(HANGING_POLICY)
    suite = tmp_path / "hang.toml"
    suite.write_text('produce = ["strawberry"]\ninstances = 1\nepisode_limit_s = 0.5\n')
    policy = f"{tmp_path}/hang.py:make_policy"
    code = main(["run", "--suite", str(suite), "--methods", "oracle", "--policy", policy,
                 "--workers", "1", "--out",
                 str(tmp_path / "runs"), "--no-progress"])
    assert code == 1  # errored episodes
    rows = read_rows(next((tmp_path / "runs").iterdir()))
    hung = [r for r in rows if r.method == f"policy:{policy}"]
    assert len(hung) == 1 and all(r.outcome == "error" for r in hung)
    assert all("ran past its wall-clock limit of 0.5 s" in r.reason
               and "episode_limit_s" in r.reason for r in hung)
    oracle = [r for r in rows if r.method == "oracle"]  # the built-in method is unaffected
    assert len(oracle) == 1 and all(r.outcome == "success" for r in oracle)
