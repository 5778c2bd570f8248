"""The grasp env's own vector env: ``gymnasium.make_vec("dfgrasp/Grasp-v0", num_envs=N, ...)``.

Gymnasium's ``AsyncVectorEnv`` (``vectorization_mode="async"``) steps N envs in N worker
processes and waits for them in its own: N envs on N cores are N + 1 processes, and each step
pays, one after the other, the main process's own work (pickling the actions, receiving,
unpickling and merging the results) and the wake-ups of the workers and of the main process.
`GraspVectorEnv`, the registered ``vector_entry_point`` (what `make_vec` makes when no mode is
named), steps env 0 in the calling process while envs 1 .. N-1 step in worker processes of
their own (`_Workers`): N processes on N cores. The actions, observations, rewards and flags
go through shared memory, and a step is a semaphore each way: the main process releases each
worker's ``go`` and takes its ``done``. Only what has no fixed size travels through a pipe:
a reset's seed and options, an ``info`` (at a reset and at an episode's last step), a worker's
error. Where every process has a core, both sides poll their semaphore for a moment before
they sleep on it, so a step costs no system call and no wake-up, and the workers' steps run
under env 0's. The episodes are the envs'
own, and the vector's conventions are Gymnasium's: ``reset(seed=s)`` seeds env i with
``s + i``, an env that ended resets itself at its next step (``AutoresetMode.NEXT_STEP``),
``info`` holds each env's entries with their ``_key`` masks, and each step's observations are
new arrays.

The keyword arguments are the env's (`dfgrasp.env.settings.GymSettings`), and ``context``: the
``multiprocessing`` start method of the workers (``"spawn"`` in a process that has rendered: a
forked EGL context hangs).
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
import time
import traceback
from collections.abc import Callable, Sequence
from functools import partial

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import (CloudpickleWrapper, batch_space, create_shared_memory,
                                    read_from_shared_memory)

from dfgrasp.env.gym import make_gym_env
from dfgrasp.errors import ConfigError, SimulationError

CLOSE, RESET = b"c", b"r"  # requests through the pipe: a reset's seed and options after it
INFO, ERROR = b"i", b"e"  # replies through the pipe: one of these and a pickle
SPIN_S = 1e-3  # how long a process polls its semaphore before it sleeps on it
WATCH_S = 0.1  # a sleeping process wakes this often to see whether the other one is alive


def _joined(space: spaces.Space, first, rest):
    """A batch of ``space``'s values, new arrays: ``first`` (one env's) then ``rest`` (a batch
    of them, or None)."""
    if isinstance(space, spaces.Dict):
        return {key: _joined(sub, first[key], None if rest is None else rest[key])
                for key, sub in space.spaces.items()}
    out = np.empty((1 + (0 if rest is None else len(rest)), *space.shape), space.dtype)
    out[0] = first
    if rest is not None:
        out[1:] = rest
    return out


def _row(batch, index: int):
    """Views of one env's row ``index`` in a batch of arrays (nested as the batch is)."""
    if isinstance(batch, dict):
        return {key: _row(sub, index) for key, sub in batch.items()}
    return batch[index:index + 1]


def _put(row, value) -> None:
    """Write one env's ``value`` into its `_row` views."""
    if isinstance(row, dict):
        for key, sub in row.items():
            _put(sub, value[key])
    else:
        row[0] = value


def _views(memory, obs_space: spaces.Space, act_space: spaces.Space, n: int):
    """Numpy views of the shared memory, made once (in the main process and in each worker):
    the observations and actions of the ``n`` remote envs, their (reward, terminated,
    truncated) rows, and per env whether its request (row 0) or its answer (row 1) is in the
    pipe."""
    obs_mem, act_mem, out_mem, piped_mem = memory
    return (read_from_shared_memory(obs_space, obs_mem, n),
            read_from_shared_memory(act_space, act_mem, n),
            np.frombuffer(out_mem, np.float64).reshape(n, 3),
            np.frombuffer(piped_mem, np.bool_).reshape(2, n))


def _take(semaphore, spin: bool, alive: Callable[[], bool]) -> bool:
    """Acquire ``semaphore``: polled for `SPIN_S` first with ``spin``, then slept on, waking
    every `WATCH_S` to ask ``alive()`` whether the process that releases it still runs. False
    when it does not."""
    if spin:
        deadline = time.perf_counter() + SPIN_S
        while time.perf_counter() < deadline:
            if semaphore.acquire(False):
                return True
    while not semaphore.acquire(timeout=WATCH_S):
        if not alive():
            return False
    return True


def _serve(index: int, env_fn: Callable[[], gymnasium.Env], pipe, memory, spaces_, go, done,
           spin: bool) -> None:
    """A worker's loop: row ``index`` of `_Workers` (the vector's env ``index + 1``), stepped or
    reset each time ``go`` is released, writing its observation, reward and flags into the
    shared memory at its own row, then releasing ``done``."""
    shared_obs, actions, out, piped = _views(memory, *spaces_)
    mine = _row(shared_obs, index)  # this env's row; ``obs`` below is each step's own
    env, ended = None, False
    parent = multiprocessing.parent_process()
    try:
        env = env_fn()
        while _take(go, spin, parent.is_alive):
            request = pipe.recv_bytes() if piped[0, index] else None
            if request == CLOSE:
                break
            if request is None and not ended:
                obs, reward, terminated, truncated, info = env.step(actions[index])
            else:  # a reset asked for, or the next-step autoreset of an env that ended
                seed, options = pickle.loads(request[1:]) if request else (None, None)
                (obs, info), reward, terminated, truncated = (env.reset(seed=seed, options=options),
                                                              0.0, False, False)
            ended = bool(terminated or truncated)
            _put(mine, obs)
            out[index] = reward, terminated, truncated
            if info:
                pipe.send_bytes(INFO + pickle.dumps(info))
            piped[1, index] = bool(info)
            done.release()
    except (KeyboardInterrupt, EOFError, BrokenPipeError):  # Ctrl-C reached both processes,
        pass  # or the main process went away
    except Exception as e:  # noqa: BLE001 - any env error goes back to the main process
        pipe.send_bytes(ERROR + pickle.dumps(f"{type(e).__name__}: {e}\n{traceback.format_exc()}"))
        piped[1, index] = True
        done.release()
    finally:
        if env is not None:
            env.close()


class _Workers:
    """Envs in worker processes, one each: a step is a semaphore released to each worker and
    one taken back from it; actions, observations, rewards and flags are in shared memory."""

    def __init__(self, env_fns: Sequence[Callable[[], gymnasium.Env]], obs_space: spaces.Space,
                 act_space: spaces.Space, context: str | None) -> None:
        ctx = multiprocessing.get_context(context)
        n = len(env_fns)
        # kept: under "spawn" a shared array's lock is unlinked when the array is collected,
        # and a worker still starting could not open it
        self.memory = memory = (create_shared_memory(obs_space, n, ctx),
                                create_shared_memory(act_space, n, ctx), ctx.RawArray("d", 3 * n),
                                ctx.RawArray("b", 2 * n))
        self.obs, self.actions, self.out, self.piped = _views(memory, obs_space, act_space, n)
        # polling a semaphore pays only where every process has a core of its own
        cores = (len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                 else os.cpu_count() or 1)
        self.spin = n + 1 <= cores
        self.go = [ctx.Semaphore(0) for _ in range(n)]
        self.done = [ctx.Semaphore(0) for _ in range(n)]
        self.pipes, self.processes = [], []
        for index, env_fn in enumerate(env_fns):
            mine, theirs = ctx.Pipe()
            process = ctx.Process(target=_serve, name=f"dfgrasp-vector-env-{index + 1}",
                                  args=(index, CloudpickleWrapper(env_fn), theirs, memory,
                                        (obs_space, act_space, n), self.go[index],
                                        self.done[index], self.spin),
                                  daemon=True)
            process.start()
            theirs.close()
            self.pipes.append(mine)
            self.processes.append(process)

    def send(self, requests: Sequence[bytes | None]) -> None:
        """Wake each worker with its request: None steps it, a pipe message resets or closes
        it."""
        for i, request in enumerate(requests):
            self._request(i, request)

    def _request(self, i: int, request: bytes | None) -> None:
        self.piped[0, i] = request is not None
        if request is not None:
            try:
                self.pipes[i].send_bytes(request)
            except OSError:  # its end closed: the process is gone
                raise self._ended(i) from None
        self.go[i].release()

    def _ended(self, i: int) -> SimulationError:
        """The error of worker ``i`` that is gone: its own, if it sent one before it exited (a
        failure while making its env), else its exit code."""
        try:
            if self.pipes[i].poll():
                return self._failed(i, self.pipes[i].recv_bytes())
        except (EOFError, OSError):
            pass
        self.processes[i].join(1.0)
        return SimulationError(f"vector env {i + 1}'s worker process ended without an answer "
                               f"(exit code {self.processes[i].exitcode})")

    @staticmethod
    def _failed(i: int, reply: bytes) -> SimulationError:
        return SimulationError(f"vector env {i + 1} failed in its worker process: "
                               f"{pickle.loads(reply[1:])}")

    def step_async(self, actions: np.ndarray) -> None:
        self.actions[:] = actions
        self.send([None] * len(self.pipes))

    def wait(self) -> list[dict]:
        """Each worker's info, once all have answered; a worker's error raised here."""
        return [self._answer(i) for i in range(len(self.pipes))]

    def _answer(self, i: int) -> dict:
        if not _take(self.done[i], self.spin, self.processes[i].is_alive):
            raise self._ended(i)
        if not self.piped[1, i]:
            return {}
        try:
            reply = self.pipes[i].recv_bytes()
        except (EOFError, OSError):
            raise self._ended(i) from None
        if reply[:1] == ERROR:
            raise self._failed(i, reply)
        return pickle.loads(reply[1:])

    def close(self) -> None:
        for i, (pipe, process) in enumerate(zip(self.pipes, self.processes)):
            if process.is_alive():
                try:
                    self._request(i, CLOSE)
                except SimulationError:  # its end is already closed
                    pass
            process.join(5.0)
            if process.is_alive():
                process.terminate()
                process.join()
            pipe.close()


class GraspVectorEnv(gymnasium.vector.VectorEnv):
    """Env 0 here, envs 1 .. N-1 in worker processes of their own (see the module)."""

    def __init__(self, env_fns: Sequence[Callable[[], gymnasium.Env]],
                 context: str | None = None) -> None:
        self.num_envs = len(env_fns)
        self.local = env_fns[0]()
        self.single_observation_space = self.local.observation_space
        self.single_action_space = self.local.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}
        self.remote = _Workers(env_fns[1:], self.single_observation_space,
                               self.single_action_space, context) if len(env_fns) > 1 else None
        self._ended = False  # env 0 ended its episode at its last step: the next one resets it

    def reset(self, *, seed: int | Sequence[int | None] | None = None,
              options: dict | None = None):
        seeds = ([None] * self.num_envs if seed is None else
                 [seed + i for i in range(self.num_envs)] if isinstance(seed, int) else list(seed))
        if len(seeds) != self.num_envs:
            raise ConfigError(f"reset(seed=...): {len(seeds)} seeds for {self.num_envs} envs; "
                              "give one per env, one int (env i gets seed + i) or None")
        if self.remote is not None:
            self.remote.send([RESET + pickle.dumps((s, options)) for s in seeds[1:]])
        obs, info = self.local.reset(seed=seeds[0], options=options)
        self._ended = False
        return self._batch(obs, info)

    def step(self, actions):
        actions = np.asarray(actions)
        if self.remote is not None:
            self.remote.step_async(actions[1:])
        if self._ended:  # Gymnasium's next-step autoreset
            (obs, info), reward, terminated, truncated = self.local.reset(), 0.0, False, False
        else:
            obs, reward, terminated, truncated, info = self.local.step(actions[0])
        self._ended = bool(terminated or truncated)
        obs, infos = self._batch(obs, info)
        rows = np.empty((3, self.num_envs))  # reward, terminated, truncated of each env
        rows[:, 0] = reward, terminated, truncated
        if self.remote is not None:
            rows[:, 1:] = self.remote.out.T
        return obs, rows[0], rows[1].astype(np.bool_), rows[2].astype(np.bool_), infos

    def _batch(self, obs, info: dict):
        """Env 0's observation and info joined with the workers' (once they have answered)."""
        rest = self.remote.wait() if self.remote is not None else []
        infos = self._add_info({}, info, 0)
        for i, theirs in enumerate(rest):
            if theirs:
                infos = self._add_info(infos, theirs, i + 1)
        return (_joined(self.single_observation_space, obs,
                        self.remote.obs if self.remote is not None else None), infos)

    def close_extras(self, **kwargs) -> None:
        self.local.close()
        if self.remote is not None:
            self.remote.close()


def make_vector_env(num_envs: int = 1, context: str | None = None, **kwargs) -> GraspVectorEnv:
    """`GraspVectorEnv` of ``num_envs`` envs made with these keyword arguments (the
    registered ``vector_entry_point`` of ``dfgrasp/Grasp-v0``)."""
    if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
        raise ConfigError(f"num_envs must be a whole number >= 1, got {num_envs!r}")
    return GraspVectorEnv([partial(make_gym_env, **kwargs)] * num_envs, context=context)
