"""The Gymnasium adapter: registered on import, checked when made, passes Gymnasium's and
stable-baselines3's checkers (normalised actions, flat observations), runs vectorised."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import dfgrasp.env  # noqa: F401  (registers dfgrasp/Grasp-v0)
from dfgrasp.env import LABELS, OBSERVATIONS, PERCEIVED
from dfgrasp.errors import ConfigError, UnknownNameError
from dfgrasp.paths import REPO_ROOT
from dfgrasp.sim.episode import PHASES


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
    (dict(normalised_actions="yes"), ConfigError, "normalised_actions = \"yes\": must be true"),
])
def test_bad_arguments_are_refused_by_make_before_any_work(kwargs, error, message, tmp_path,
                                                           monkeypatch):
    monkeypatch.setenv("DFGRASP_ASSETS_DIR", str(tmp_path / "store"))
    with pytest.raises(error, match=message):
        gymnasium.make("dfgrasp/Grasp-v0", **kwargs)
    if not {"normalised_actions", "flat_observations"} & set(kwargs):  # the gym env's own
        with pytest.raises(error, match=message):
            dfgrasp.env.make(**kwargs)
    assert not (tmp_path / "store").exists()  # nothing generated, nothing rendered


def test_normalised_flat_env_passes_both_checkers_and_maps_actions_to_newtons(assets,
                                                                             monkeypatch):
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    monkeypatch.setenv("DFGRASP_ASSETS_DIR", str(assets))
    env = gymnasium.make("dfgrasp/Grasp-v0", produce="apple", record=False,
                         normalised_actions=True, flat_observations=True)
    assert env.action_space == gymnasium.spaces.Box(-1.0, 1.0, (1,), np.float32)
    width = sum(int(np.prod(s[0])) for s in {**OBSERVATIONS, **PERCEIVED}.values()
                if s[0] != ()) + len(PHASES) + len(LABELS)
    assert env.observation_space.shape == (width,)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # SB3's checker warns of anything it would not take
        sb3_checker.check_env(env, warn=True, skip_render_check=True)
    check_env(env, skip_render_check=True)
    env.reset(seed=0)
    env.step(np.array([-0.94]))  # 3 N of [0, 100]
    assert env.unwrapped.env.episode.command == pytest.approx(3.0)
    env.close()


def test_flat_observations_are_gymnasiums_flattening_of_the_dict(assets, monkeypatch):
    """The flat env's own flattening gives what `spaces.utils.flatten` gives, at every step."""
    monkeypatch.setenv("DFGRASP_ASSETS_DIR", str(assets))
    flat = gymnasium.make("dfgrasp/Grasp-v0", produce="apple", record=False,
                          flat_observations=True)
    space = flat.unwrapped.observation_space
    assert flat.observation_space == gymnasium.spaces.utils.flatten_space(space)
    obs, _ = flat.reset(seed=0)
    steps = [(obs, flat.unwrapped.env.task.get_observation(flat.unwrapped.env.physics))]
    done = False
    while not done:
        obs, _, done, _, _ = flat.step(np.array([3.0]))
        steps.append((obs, flat.unwrapped.env.task.get_observation(flat.unwrapped.env.physics)))
    for obs, dm_obs in steps:
        np.testing.assert_array_equal(obs, gymnasium.spaces.utils.flatten(space, dm_obs))
        assert obs.dtype == flat.observation_space.dtype
    assert len({obs.tobytes() for obs, _ in steps}) > len(steps) / 2  # they change
    flat.close()


def test_own_vector_env_of_one_env_and_its_refusals(assets, monkeypatch):
    """With one env the vector has no worker; a bad size or seed list is refused, named."""
    monkeypatch.setenv("DFGRASP_ASSETS_DIR", str(assets))
    with pytest.raises(ConfigError, match="num_envs must be a whole number >= 1, got 0"):
        gymnasium.make_vec("dfgrasp/Grasp-v0", num_envs=0, produce="apple")
    vec = gymnasium.make_vec("dfgrasp/Grasp-v0", num_envs=1, produce="apple", record=False,
                             flat_observations=True)
    obs, info = vec.reset(seed=0)
    assert obs.shape == (1, *vec.single_observation_space.shape) and info["_true_mass_kg"][0]
    obs, reward, terminated, truncated, info = vec.step(np.array([[3.0]]))
    assert obs.shape == (1, *vec.single_observation_space.shape) and reward.shape == (1,)
    assert not terminated[0] and info == {}  # nothing between a reset and the last step
    with pytest.raises(ConfigError, match="2 seeds for 1 envs"):
        vec.reset(seed=[0, 1])
    vec.close()


VECTOR_SCRIPT = """
import json
import gymnasium, numpy as np
import dfgrasp.env
from dfgrasp.types import ExecutionConfig
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv

short = ExecutionConfig(lift_s=0.3, hold_s=0.2, shake_cycles=0, release=False)
kwargs = dict(produce="lemon", record=False, cfg=short)
vec = gymnasium.make_vec("dfgrasp/Grasp-v0", num_envs=2, vectorization_mode="async", **kwargs)
obs, _ = vec.reset(seed=[0, 1])
assert obs["pad_force"].shape == (2, 2)
ended = np.zeros(2, dtype=int)
for _ in range(400):  # an episode of this schedule is ~150 control steps of 10 ms
    obs, reward, terminated, _, info = vec.step(np.array([[3.0], [0.2]]))
    ended += terminated
vec.close()
print("make_vec", json.dumps(ended.tolist()))

# "module:id" imports dfgrasp.env (which registers the id) in each worker process
sb3 = make_vec_env("dfgrasp.env:dfgrasp/Grasp-v0", n_envs=2, vec_env_cls=SubprocVecEnv,
                   env_kwargs=dict(flat_observations=True, normalised_actions=True, **kwargs))
sb3.reset()
ends = np.zeros(2, dtype=int)
for _ in range(400):
    obs, reward, done, info = sb3.step(np.full((2, 1), -0.94))
    ends += done
sb3.close()
print("SubprocVecEnv", json.dumps(ends.tolist()))

# make_vec with no mode named: the env's own vector env, each env's episodes its own
flat = dict(flat_observations=True, **kwargs)
vec = gymnasium.make_vec("dfgrasp/Grasp-v0", num_envs=2, **flat)
assert type(vec.unwrapped).__name__ == "GraspVectorEnv"
actions = [np.array([[3.0], [0.2 + 0.01 * (t % 7)]]) for t in range(400)]
steps = [vec.reset(seed=0)[0]]
for action in actions:
    steps.append(vec.step(action))
vec.close()
alone = []
for i in range(2):  # each env alone, with its seed and actions, resetting where it ended
    env = gymnasium.make("dfgrasp/Grasp-v0", **flat)
    obs, _ = env.reset(seed=i)
    same, ended, reset_next = np.array_equal(obs, steps[0][i]), 0, False
    for action, (batch, rewards, terminated, _, info) in zip(actions, steps[1:]):
        obs, reward = (env.reset()[0], 0.0) if reset_next else env.step(action[i])[:2]
        same &= np.array_equal(obs, batch[i]) and reward == rewards[i]
        reset_next = bool(terminated[i])
        if reset_next:  # the outcome in this env's info, and only there
            ended, same = ended + 1, same and bool(info["_outcome"][i])
    alone.append([bool(same), ended])
print("GraspVectorEnv", json.dumps(alone))
"""


def test_async_vector_env_and_sb3_subprocesses_run_episodes_side_by_side(assets, monkeypatch):
    """As a program would: a fresh interpreter (the vector env forks its workers); episodes
    end and reset themselves (autoreset) in both."""
    pytest.importorskip("stable_baselines3")
    monkeypatch.setenv("DFGRASP_ASSETS_DIR", str(assets))
    monkeypatch.setenv("PYTHONPATH", str(REPO_ROOT))
    done = subprocess.run([sys.executable, "-c", VECTOR_SCRIPT], capture_output=True, text=True,
                          timeout=900, cwd=REPO_ROOT)
    assert done.returncode == 0, done.stderr[-3000:]
    ended = dict(line.split(" ", 1) for line in done.stdout.splitlines())
    assert min(json.loads(ended["make_vec"])) >= 2, done.stdout
    assert min(json.loads(ended["SubprocVecEnv"])) >= 2, done.stdout
    assert [same for same, _ in json.loads(ended["GraspVectorEnv"])] == [True, True], done.stdout
    assert min(count for _, count in json.loads(ended["GraspVectorEnv"])) >= 2, done.stdout
