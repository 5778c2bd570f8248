"""The env's own vector env (`dfgrasp.env.vector.GraspVectorEnv`) over small envs of known
behaviour: Gymnasium's conventions (seeds, next-step autoreset, info masks, new arrays), Dict
observations, and a worker's error or death named in the main process. The grasp env itself
through it: `tests/env/test_gym.py`."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium import spaces

from dfgrasp.env.vector import GraspVectorEnv
from dfgrasp.errors import SimulationError


class Counter(gymnasium.Env):
    """Observes its seed and step count; ends after 3 steps with an outcome in its info;
    raises on an action above 100."""

    observation_space = spaces.Dict({"x": spaces.Box(-1e6, 1e6, (2,), np.float64),
                                     "phase": spaces.Discrete(4)})
    action_space = spaces.Box(-1e3, 1e3, (1,), np.float64)

    def __init__(self) -> None:
        self.seed, self.t = -1, 0

    def _obs(self):
        return {"x": np.array([self.seed, self.t], np.float64), "phase": self.t}

    def reset(self, *, seed=None, options=None):
        self.seed = self.seed if seed is None else seed
        self.t = 0
        return self._obs(), {"seed": self.seed}

    def step(self, action):
        if action[0] > 100:
            raise ValueError(f"action {action[0]} above 100")
        self.t += 1
        return self._obs(), float(action[0]) * self.t, self.t == 3, False, (
            {"outcome": "done"} if self.t == 3 else {})


class FailsInAWorker(Counter):
    """Made in the test's process, refused in any other."""

    PARENT = os.getpid()

    def __init__(self) -> None:
        if os.getpid() != self.PARENT:
            raise RuntimeError("no env in this process")
        super().__init__()


def vector(n: int, context: str | None = None) -> GraspVectorEnv:
    return GraspVectorEnv([Counter] * n, context=context)


@pytest.mark.parametrize("n, context", [(1, None), (3, None), (2, "spawn")])
def test_seeds_rewards_autoreset_and_info_masks_follow_gymnasium(n, context):
    vec = vector(n, context)
    try:
        obs, info = vec.reset(seed=10)
        np.testing.assert_array_equal(obs["x"][:, 0], 10 + np.arange(n))  # env i gets 10 + i
        assert obs["phase"].shape == (n,) and list(info["seed"]) == list(10 + np.arange(n))
        actions = np.arange(1, n + 1, dtype=np.float64)[:, None]
        for t in (1, 2, 3):
            before = obs["x"]
            obs, reward, terminated, truncated, info = vec.step(actions)
            np.testing.assert_array_equal(obs["x"][:, 1], t)
            np.testing.assert_array_equal(reward, actions[:, 0] * t)
            assert list(terminated) == [t == 3] * n and not truncated.any()
            assert before[0, 1] == t - 1  # the last step's arrays are not overwritten
        assert list(info["outcome"]) == ["done"] * n and info["_outcome"].all()
        obs, reward, terminated, _, info = vec.step(actions)  # the next step resets each env
        np.testing.assert_array_equal(obs["x"], np.c_[10 + np.arange(n), np.zeros(n)])
        assert not reward.any() and not terminated.any() and list(info["seed"]) == list(
            10 + np.arange(n))
        obs, _, _, _, info = vec.step(actions)
        assert info == {} and (obs["x"][:, 1] == 1).all()  # nothing between reset and the end
    finally:
        vec.close()


def test_an_error_in_a_worker_is_raised_in_the_main_process_naming_the_env():
    vec = vector(3)
    try:
        vec.reset(seed=0)
        with pytest.raises(SimulationError, match=r"vector env 2 failed in its worker process: "
                                                  r"ValueError: action 500.0 above 100"):
            vec.step(np.array([[1.0], [1.0], [500.0]]))
    finally:
        vec.close()


def test_an_env_that_cannot_be_made_in_its_worker_is_named_with_its_error():
    vec = GraspVectorEnv([Counter, FailsInAWorker])
    try:
        with pytest.raises(SimulationError, match=r"vector env 1 failed in its worker process: "
                                                  r"RuntimeError: no env in this process"):
            vec.reset(seed=0)
    finally:
        vec.close()


def test_a_worker_that_died_is_named_with_its_exit_code():
    vec = vector(2)
    try:
        vec.reset(seed=0)
        process = vec.remote.processes[0]
        os.kill(process.pid, signal.SIGKILL)
        process.join(5)
        with pytest.raises(SimulationError, match=r"vector env 1's worker process ended without "
                                                  r"an answer \(exit code -9\)"):
            vec.step(np.ones((2, 1)))
    finally:
        vec.close()
    assert not process.is_alive()


def test_the_workers_end_when_the_main_process_is_killed(tmp_path):
    """A main process killed outright (no close, no exception) leaves no worker behind: a
    sleeping worker wakes every WATCH_S and sees its parent gone."""
    script = ("import sys, time\n"
              "from dfgrasp.env.vector import GraspVectorEnv\n"
              "from tests.env.test_vector import Counter\n"
              "vec = GraspVectorEnv([Counter] * 3, context='spawn')\n"
              "vec.reset(seed=0)\n"
              "print(*(p.pid for p in vec.remote.processes), flush=True)\n"
              "time.sleep(60)\n")
    main = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True,
                            cwd=Path(__file__).parents[2])
    try:
        workers = [int(pid) for pid in main.stdout.readline().split()]
        assert len(workers) == 2
    finally:
        main.kill()
        main.wait()
    deadline = time.monotonic() + 10
    while any(_running(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(_running(pid) for pid in workers)


def _running(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie, ended but not yet reaped by init, does not)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(") ")[1][0] != "Z"
    except (FileNotFoundError, IndexError):
        return False
