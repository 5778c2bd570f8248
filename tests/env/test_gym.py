"""The Gymnasium adapter: registered on import, checked when made, passes check_env, runs
vectorised (async)."""

from __future__ import annotations

import subprocess
import sys

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import dfgrasp.env  # noqa: F401  (registers dfgrasp/Grasp-v0)
from dfgrasp.errors import ConfigError, UnknownNameError
from dfgrasp.paths import REPO_ROOT


def test_registered_env_passes_the_gymnasium_checker(assets, monkeypatch):
    monkeypatch.setenv("DFGRASP_ASSETS_DIR", str(assets))
    env = gymnasium.make("dfgrasp/Grasp-v0", produce="apple", record=False)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert obs in env.observation_space and "true_mass_kg" in info
    done, reward = False, 0.0
    while not done:
        obs, reward, done, truncated, info = env.step(np.array([3.0]))
        assert not truncated
    assert reward == 1.0 and info["outcome"] == "success"
    env.close()


@pytest.mark.parametrize(("kwargs", "error", "message"), [
    (dict(produce="appel"), UnknownNameError,
     "produce = \"appel\": unknown produce type 'appel'; known: grape, .*apple"),
    (dict(colour="red"), ConfigError, "colour = \"red\": unknown key; valid keys: produce, "),
    (dict(instance=-2), ConfigError, "instance = -2: must be >= 0"),
    (dict(width=2000), ConfigError, "width = 2000: must be >= 1 and <= 1280"),
    (dict(reward="dense"), UnknownNameError, "reward = \"dense\": unknown name; known: outcome"),
    (dict(scene="kitchen"), UnknownNameError, "unknown scene 'kitchen'; known: tabletop"),
    (dict(distractors=("apple", "pear")), UnknownNameError,
     r"distractors\[1\] = \"pear\": unknown produce type"),
    (dict(control_timestep=0.003), ConfigError, "must be a whole multiple"),
])
def test_bad_arguments_are_refused_by_make_before_any_work(kwargs, error, message, tmp_path,
                                                           monkeypatch):
    monkeypatch.setenv("DFGRASP_ASSETS_DIR", str(tmp_path / "store"))
    with pytest.raises(error, match=message):
        gymnasium.make("dfgrasp/Grasp-v0", **kwargs)
    with pytest.raises(error, match=message):
        dfgrasp.env.make(**kwargs)
    assert not (tmp_path / "store").exists()  # nothing generated, nothing rendered


VECTOR_SCRIPT = """
import gymnasium, numpy as np
import dfgrasp.env
vec = gymnasium.make_vec("dfgrasp/Grasp-v0", num_envs=2, vectorization_mode="async",
                         produce="lemon", record=False)
obs, _ = vec.reset(seed=[0, 1])
assert obs["pad_force"].shape == (2, 2)
ended = np.zeros(2, dtype=bool)
for _ in range(700):  # an episode is ~630 control steps of 10 ms
    obs, reward, terminated, _, info = vec.step(np.array([[3.0], [0.2]]))
    ended |= terminated
    if ended.all():
        break
vec.close()
print("ended", ended.tolist())
"""


def test_async_vector_env_runs_two_episodes_side_by_side(assets, monkeypatch):
    """As a program would: a fresh interpreter (the vector env forks its workers)."""
    monkeypatch.setenv("DFGRASP_ASSETS_DIR", str(assets))
    monkeypatch.setenv("PYTHONPATH", str(REPO_ROOT))
    done = subprocess.run([sys.executable, "-c", VECTOR_SCRIPT], capture_output=True, text=True,
                          timeout=900, cwd=REPO_ROOT)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "ended [True, True]" in done.stdout  # both episodes reached their end
