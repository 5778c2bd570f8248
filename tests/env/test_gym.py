"""The Gymnasium adapter: registered on import, passes check_env, runs vectorised (async)."""

from __future__ import annotations

import gymnasium
import numpy as np
from gymnasium.utils.env_checker import check_env

import dfgrasp.env  # noqa: F401  (registers dfgrasp/Grasp-v0)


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


def test_async_vector_env_runs_two_episodes_side_by_side(assets, monkeypatch):
    monkeypatch.setenv("DFGRASP_ASSETS_DIR", str(assets))
    vec = gymnasium.make_vec("dfgrasp/Grasp-v0", num_envs=2, vectorization_mode="async",
                             produce="lemon", record=False)
    try:
        obs, _ = vec.reset(seed=[0, 1])
        assert obs["pad_force"].shape == (2, 2)
        ended = np.zeros(2, dtype=bool)
        for _ in range(400):
            obs, reward, terminated, _, info = vec.step(np.array([[3.0], [0.2]]))
            ended |= terminated
            if ended.all():
                break
        assert ended.all()  # both episodes reached their end
    finally:
        vec.close()
