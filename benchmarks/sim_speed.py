"""Simulator speed: a grasp episode through the environment against raw MuJoCo stepping of the
same physics, and environment steps per second, single and vectorised.

The episode runs through `dfgrasp.env` with a hold-force policy twice: *held*, as the
benchmark's planned-force methods and the reference-force search run it (`run_policy` holds an
``open_loop`` policy's action in one `GraspEnvironment.repeat`), and *stepped*, one dm_control
`step` per control step of 10 ms = 5 physics steps, as a closed-loop policy (DeliGrasp, a
user's) runs. The baseline replays exactly the episode's controls from its first step's state,
so all do the same contact work: once with `mujoco.rollout` (all in C) and once as a bare
Python loop of `mj_step` (*loop s*, and *loop* over the rollout: what a closed-loop step,
which steps a control step's physics in such a loop, cannot go below). The figures are episode
time over rollout time (goals: held 1.3, stepped 1.5); *no series* is the stepped episode
without the recorded series (``record=False``, as a learner runs it); *step calls* is the
rollout of the same controls in calls of one control step each (a rollout call's own cost,
which is why a closed-loop step steps in Python); *best* is the fastest stepped episode (with,
without the series) over the fastest rollout, what the run costs when nothing else takes its
core. *step us* is the rollout's time per control step, *python us* a lift step's own work
without the physics (its physics steps answering with one real call's pad force and stepping
nothing; caches warm, so a lower bound). Each ratio is a repeat's time over that repeat's
rollout, the median of the repeats. Then the reference-force search per instance, and
the Gymnasium env's steps per second alone and vectorised, in the steady state: timed after
every env has ended an episode and reset itself (autoreset), so neither process start-up nor
scene building is counted; the vectors are ``make_vec(..., vectorization_mode="async")``
(Gymnasium's AsyncVectorEnv, the Dict observations) and ``make_vec(...)`` with no mode named
(the env's own vector env, `dfgrasp.env.vector`, with flat observations), each against one
env of its own kind and against N single envs stepped side by side in N processes with no
vector between them (what the cores give: the ceiling of any vector env), the three measured
in turn ``--vector-repeats`` times and compared by their medians. When N envs give less than
0.9 N times one, it prints where the time of a vector step goes: the envs' own step, the vector
machinery (the same vector over idle envs of the same spaces) and the rest, waiting for a core
or slowed by the other envs.

    python benchmarks/sim_speed.py [--produce apple,strawberry,banana,lettuce] [--repeats 5]
                                   [--vector-steps 2000] [--vector-repeats 3] [--num-envs 2,4]
                                   [--vectors async,dfgrasp]
"""

from __future__ import annotations

import argparse
import dataclasses
import multiprocessing
import os
import tempfile
import time
from pathlib import Path

import gymnasium
import mujoco
import numpy as np
from mujoco import rollout

import dfgrasp.env  # noqa: F401  (registers dfgrasp/Grasp-v0)
from dfgrasp.env import EpisodeSetup, GraspEnvironment, HoldForce, run_policy
from dfgrasp.produce.catalog import label
from dfgrasp.produce.generate import generate_instance
from dfgrasp.sim.episode import CONTROL_TIMESTEP_S
from dfgrasp.env.reference import find_reference_force, reference_pose
from dfgrasp.env.vector import GraspVectorEnv
from dfgrasp.sim.scene import Placement, Scene
from dfgrasp.types import ExecutionConfig

SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS


def _recorded(env: GraspEnvironment, force: float):
    """Run one episode while recording its first step's state and every physics step's
    controls: the episode steps through ``mujoco.mj_step`` (approach, close) and
    ``Rollout.rollout`` (the open-loop phases); both are wrapped for this call only."""
    controls, first = [], []
    real_step, real_rollout = mujoco.mj_step, rollout.Rollout.rollout

    def first_state(m, d):
        if not first:
            state = np.empty(mujoco.mj_stateSize(m, SPEC))
            mujoco.mj_getState(m, d, state, SPEC)
            first.append((state, d.qacc_warmstart.copy()))

    def recording_step(m, d, *args, **kwargs):
        first_state(m, d)
        controls.append(d.ctrl.copy())
        real_step(m, d, *args, **kwargs)

    def recording_rollout(self, model, data, initial_state, control, **kwargs):
        first_state(model[0], data[0])
        controls.extend(np.array(control)[0])  # a copy: the episode reuses its buffers
        return real_rollout(self, model, data, initial_state, control, **kwargs)

    mujoco.mj_step, rollout.Rollout.rollout = recording_step, recording_rollout
    try:
        trace = run_policy(env, HoldForce(force))
    finally:
        mujoco.mj_step, rollout.Rollout.rollout = real_step, real_rollout
    return trace, first[0], np.array(controls)


def measure(name: str, root: Path, repeats: int, control_timestep: float) -> dict[str, float]:
    inst = generate_instance(name, 0, root=root)
    scene = Scene("tabletop", [Placement(inst, (0.0, 0.0), 0.0)])
    scene.settle()
    start = scene.state()
    cfg = ExecutionConfig(release=False)
    pose = reference_pose(scene)
    force = 2.0 * inst.mass_kg * 9.81 / (2 * inst.friction)
    env = GraspEnvironment(EpisodeSetup(scene, start, pose, label(name), inst), cfg,
                           control_timestep=control_timestep)
    bare = GraspEnvironment(env.setup, cfg, control_timestep=control_timestep, record=False)
    trace, (first, warm), controls = _recorded(env, force)
    held_s, episode_s, bare_s, rollout_s, loop_s, chunk_s = [], [], [], [], [], []
    m, d = scene.model, scene.data
    substeps = env.physics.episode.substeps

    def stepped(environment) -> tuple[float, int]:
        t0, n = time.perf_counter(), 0
        step = environment.reset()
        while not step.last():
            step = environment.step(np.array([force]))
            n += 1
        return time.perf_counter() - t0, n

    for _ in range(repeats):
        t0 = time.perf_counter()
        run_policy(env, HoldForce(force))
        held_s.append(time.perf_counter() - t0)
        seconds, control_steps = stepped(env)
        episode_s.append(seconds)
        bare_s.append(stepped(bare)[0])
        t0 = time.perf_counter()
        rollout.rollout(m, d, first, controls[None], initial_warmstart=warm[None])
        rollout_s.append(time.perf_counter() - t0)
        mujoco.mj_setState(m, d, first, SPEC)
        d.qacc_warmstart[:] = warm
        t0 = time.perf_counter()
        for ctrl in controls:
            d.ctrl[:] = ctrl
            mujoco.mj_step(m, d)
        loop_s.append(time.perf_counter() - t0)
        chunk_s.append(_chunked(m, d, first, warm, controls, substeps))
    python_s = _python_step(env.setup, cfg, control_timestep, force)
    t0 = time.perf_counter()
    ref = find_reference_force(inst)
    ref_s = time.perf_counter() - t0
    # each repeat's times over its own rollout's (load drifts less within a repeat), median
    roll = np.array(rollout_s)
    ratio = {key: float(np.median(np.array(x) / roll)) for key, x in
             (("held_ratio", held_s), ("ratio", episode_s), ("bare_ratio", bare_s),
              ("chunk_ratio", chunk_s), ("loop_ratio", loop_s))}
    # and the fastest over the fastest rollout: under load, what the uncontended run costs
    ratio["best_ratio"], ratio["best_bare_ratio"] = (min(x) / roll.min()
                                                     for x in (episode_s, bare_s))
    held, ep, loop = (float(np.median(x)) for x in (held_s, episode_s, loop_s))
    return {"steps": len(controls), "held_s": held, "episode_s": ep,
            "rollout_s": float(np.median(roll)), "loop_s": loop, **ratio,
            "env_steps_per_s": control_steps / ep, "ref_s": ref_s, "ref_evals": ref.evaluations,
            "python_us": python_s * 1e6, "rollout_step_us": float(np.median(roll)) / len(
                controls) * substeps * 1e6}


def _python_step(setup: EpisodeSetup, cfg: ExecutionConfig, control_timestep: float,
                 force: float, steps: int = 200) -> float:
    """Seconds of a lift control step's own work (no series) with the physics taken out: the
    episode's physics steps (`Stepper.run`) answer with the pad force of one real call and
    step nothing, so what is timed is the step path that is not physics (its caches warm: a
    lower bound). The fastest of 5 runs."""
    env = GraspEnvironment(setup, dataclasses.replace(cfg, lift_s=1000.0),
                           control_timestep=control_timestep, record=False)
    action = np.array([force])
    env.reset()
    while env.physics.episode.phase != "lift":
        env.step(action)
    stepper = env.physics.episode.stepper
    top = stepper.run(stepper.controls(env.physics.episode.substeps, force))
    stepper.run = lambda ctrl: top
    best = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(steps):
            env.step(action)
        best = min(best, (time.perf_counter() - t0) / steps)
    return best


def _chunked(m, d, first: np.ndarray, warm: np.ndarray, controls: np.ndarray,
             substeps: int) -> float:
    """Seconds of the same controls in `mujoco.rollout` calls of one control step each: what
    a closed-loop step would cost in physics if it rolled out each control step."""
    roller, n = rollout.Rollout(nthread=0), substeps
    state, start = np.empty((1, n, len(first))), first[None].copy()
    sensors, warmstart = np.empty((1, n, m.nsensordata)), warm[None].copy()
    mujoco.mj_setState(m, d, first, SPEC)
    d.qacc_warmstart[:] = warm
    t0 = time.perf_counter()
    for i in range(0, len(controls) - n + 1, n):
        mujoco.mj_getState(m, d, start[0], SPEC)
        warmstart[0] = d.qacc_warmstart
        roller.rollout([m], [d], start, controls[None, i:i + n], skip_checks=True, nstep=n,
                       initial_warmstart=warmstart, state=state, sensordata=sensors)
    return time.perf_counter() - t0


class _Idle(gymnasium.Env):
    """The Gymnasium env's spaces with no physics: what the vector machinery alone costs."""

    def __init__(self, like: gymnasium.Env, episode_steps: int = 600) -> None:
        self.observation_space, self.action_space = like.observation_space, like.action_space
        self._obs, self._n, self._t = self.observation_space.sample(), episode_steps, 0

    def reset(self, *, seed=None, options=None):
        self._t = 0
        return self._obs, {}

    def step(self, action):
        self._t += 1
        return self._obs, 0.0, self._t >= self._n, False, {}


def _steady(env, num_envs: int, steps: int, ready=None) -> dict[str, float]:
    """Wall and this process's CPU seconds per step of ``steps`` steps, after a warm-up in
    which every env ended an episode and reset itself (the vector env's autoreset; a plain
    env is reset by hand, as a user's loop would); ``ready`` is called between the two."""
    env.reset(seed=0)
    action = np.full(env.action_space.shape, 3.0)
    ended = np.zeros(max(num_envs, 1), dtype=bool)

    def step() -> None:
        _, _, terminated, truncated, _ = env.step(action)
        if num_envs == 0 and (terminated or truncated):
            env.reset()
        ended[:] |= np.asarray(terminated)

    while not ended.all():
        step()
    if ready is not None:
        ready()
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        step()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    env.close()
    return {"wall_s": wall / steps, "cpu_s": cpu / steps}


def _alone(kwargs: dict, steps: int, barrier, results) -> None:
    """One env stepped in this (spawned) process, timed from when all of them are warm."""
    results.put(_steady(gymnasium.make("dfgrasp/Grasp-v0", **kwargs), 0, steps, barrier.wait))


def side_by_side(kwargs: dict, num_envs: int, steps: int) -> float:
    """Steps per second of ``num_envs`` single envs in as many processes at once, no vector
    between them: what the cores give, the ceiling of any vector env of that size."""
    ctx = multiprocessing.get_context("spawn")
    barrier, results = ctx.Barrier(num_envs), ctx.Queue()
    processes = [ctx.Process(target=_alone, args=(kwargs, steps, barrier, results))
                 for _ in range(num_envs)]
    for p in processes:
        p.start()
    rates = [1 / results.get()["wall_s"] for _ in processes]
    for p in processes:
        p.join()
    return sum(rates)


VECTORS = {  # name: (the env's keyword arguments, make_vec's mode, the same vector over envs)
    "async": ({}, "async", lambda fns: gymnasium.vector.AsyncVectorEnv(fns, context="spawn")),
    "dfgrasp": ({"flat_observations": True}, None,
                lambda fns: GraspVectorEnv(fns, context="spawn")),
}


def _median(runs: list[dict[str, float]]) -> dict[str, float]:
    return {key: float(np.median([r[key] for r in runs])) for key in runs[0]}


def vector_rates(produce: str, num_envs: int, steps: int, control_timestep: float,
                 kind: str, repeats: int) -> dict[str, dict[str, float]]:
    """Steady-state control steps per second: one env (``gymnasium.make``), ``num_envs`` of
    them side by side in their own processes, ``num_envs`` in ``make_vec`` (``kind``:
    Gymnasium's ``"async"`` mode, or the env's own vector env, what `make_vec` makes with no
    mode named), ``repeats`` times in turn, each the median of its repeats (the three move
    together with the machine's other work); then the same vector over idle envs of the same
    spaces."""
    extra, mode, same_vector = VECTORS[kind]
    kwargs = dict(produce=produce, record=False, control_timestep=control_timestep, **extra)
    ones, aparts, vecs = [], [], []
    for _ in range(repeats):
        ones.append(_steady(gymnasium.make("dfgrasp/Grasp-v0", **kwargs), 0, steps))
        aparts.append(side_by_side(kwargs, num_envs, steps))
        # spawned workers: this process has rendered (a forked EGL context hangs its child)
        if mode == "async":
            vector = gymnasium.make_vec("dfgrasp/Grasp-v0", num_envs=num_envs,
                                        vectorization_mode=mode,
                                        vector_kwargs={"context": "spawn"}, **kwargs)
        else:
            vector = gymnasium.make_vec("dfgrasp/Grasp-v0", num_envs=num_envs, context="spawn",
                                        **kwargs)
        vecs.append(_steady(vector, num_envs, steps))
    like = gymnasium.make("dfgrasp/Grasp-v0", **kwargs)
    idle = _steady(same_vector([lambda: _Idle(like)] * num_envs), num_envs, steps)
    return {"one": _median(ones), "vector": _median(vecs), "idle": idle,
            "apart_per_s": float(np.median(aparts)), "repeats": repeats,
            "load": os.getloadavg()[0]}


def print_vector(produce: str, num_envs: int, r: dict, control_timestep: float,
                 kind: str) -> None:
    one, vec, idle = (r[k]["wall_s"] for k in ("one", "vector", "idle"))
    speedup = num_envs * one / vec
    name = {"async": 'make_vec(..., vectorization_mode="async"), Dict observations',
            "dfgrasp": "make_vec(...) (the env's own vector env), flat observations"}[kind]
    print(f"{name}: {produce}, constant grip, {control_timestep * 1000:g} ms steps, steady "
          f"state after every env's first autoreset: 1 env {1 / one:.0f} steps/s, {num_envs} "
          f"envs {num_envs / vec:.0f} ({speedup:.2f}x; medians of {r['repeats']} turns); "
          f"{os.cpu_count()} cores, load average "
          f"{r['load']:.2f} after the run")
    apart = r["apart_per_s"]
    print(f"  {num_envs} single envs side by side in {num_envs} processes, no vector between "
          f"them: {apart:.0f} steps/s ({apart * one:.2f}x one env), the cores' ceiling for any "
          f"vector of {num_envs}; this vector reaches {num_envs / vec / apart:.2f} of it")
    if speedup < 0.9 * num_envs:
        print(f"  not linear: one env step {one * 1e6:.0f} us; a vector step {vec * 1e6:.0f} "
              f"us: the envs' {one * 1e6:.0f} us side by side, the vector machinery "
              f"{idle * 1e6:.0f} us (idle envs of the same spaces; this process's CPU "
              f"{r['vector']['cpu_s'] * 1e6:.0f} us a step), the rest "
              f"{max(vec - one - idle, 0) * 1e6:.0f} us waiting for a core or slowed by the "
              f"other envs (side by side, one env's step takes "
              f"{num_envs / apart * 1e6:.0f} us)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--produce", default="apple,strawberry,banana,lettuce,button-mushroom")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--control-timestep", type=float, default=CONTROL_TIMESTEP_S)
    ap.add_argument("--vector-steps", type=int, default=2000,
                    help="steps timed after the warm-up (0 skips the vector figures)")
    ap.add_argument("--vector-repeats", type=int, default=3,
                    help="one env, side by side and the vector measured in turn this many "
                         "times, the medians compared (default 3)")
    ap.add_argument("--num-envs", type=lambda t: [int(x) for x in t.split(",")], default=[2],
                    help="vector sizes, comma-separated (default 2)")
    ap.add_argument("--vectors", default="async,dfgrasp",
                    help="async (Gymnasium's AsyncVectorEnv), dfgrasp (the env's own, what "
                         "make_vec makes with no mode named), comma-separated")
    args = ap.parse_args()
    load = os.getloadavg()
    print(f"{os.cpu_count()} cores, load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} "
          "before this run (ratios are of times measured back to back, figures per second "
          "move with the load)")
    print(f"{'produce':18s} {'steps':>6s} {'held s':>7s} {'stepped s':>10s} {'rollout s':>10s} "
          f"{'loop s':>8s} {'held ratio':>11s} {'stepped ratio':>14s} {'no series':>10s} "
          f"{'best':>10s} "
          f"{'step calls':>11s} {'loop':>5s} {'step us':>8s} {'python us':>10s} "
          f"{'env steps/s':>12s} "
          f"{'F_min search s':>15s} {'evals':>6s}")
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.produce.split(","):
            r = measure(name, Path(tmp), args.repeats, args.control_timestep)
            print(f"{name:18s} {r['steps']:6d} {r['held_s']:7.3f} {r['episode_s']:10.3f} "
                  f"{r['rollout_s']:10.3f} {r['loop_s']:8.3f} {r['held_ratio']:11.2f} "
                  f"{r['ratio']:14.2f} {r['bare_ratio']:10.2f} "
                  f"{r['best_ratio']:5.2f}/{r['best_bare_ratio']:4.2f} {r['chunk_ratio']:11.2f} "
                  f"{r['loop_ratio']:5.2f} "
                  f"{r['rollout_step_us']:8.0f} {r['python_us']:10.0f} "
                  f"{r['env_steps_per_s']:12.0f} "
                  f"{r['ref_s']:15.2f} "
                  f"{r['ref_evals']:6d}")
        if args.vector_steps:
            os.environ["DFGRASP_ASSETS_DIR"] = tmp  # the gym env makes its instance there
            name = args.produce.split(",")[0]
            for n in args.num_envs:
                for kind in args.vectors.split(","):
                    print_vector(name, n, vector_rates(name, n, args.vector_steps,
                                                       args.control_timestep, kind,
                                                       args.vector_repeats),
                                 args.control_timestep, kind)


if __name__ == "__main__":
    main()
