"""Simulator speed: a grasp episode through the environment against raw MuJoCo stepping of the
same physics, and environment steps per second, single and vectorised.

The episode runs through `dfgrasp.env` with a hold-force policy twice: *held*, as the
benchmark's planned-force methods and the reference-force search run it (`run_policy` holds an
``open_loop`` policy's action in one `GraspEnvironment.repeat`), and *stepped*, one dm_control
`step` per control step of 10 ms = 5 physics steps, as a closed-loop policy (DeliGrasp, a
user's) runs. The baseline replays exactly the episode's controls from its first step's state,
so all do the same contact work: once with `mujoco.rollout` (all in C) and once as a bare
Python loop of `mj_step`. The figures are episode time over rollout time (goal at most 1.3).
Then the reference-force search per instance, and the Gymnasium env's steps per second alone
and as `make_vec(num_envs=2, "async")` (resets included: every episode is ~600 control steps).

    python benchmarks/sim_speed.py [--produce apple,strawberry,banana,lettuce] [--repeats 5]
"""

from __future__ import annotations

import argparse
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
        controls.extend(np.asarray(control)[0])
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
    trace, (first, warm), controls = _recorded(env, force)
    held_s, episode_s, rollout_s, loop_s, control_steps = [], [], [], [], 0
    m, d = scene.model, scene.data
    for _ in range(repeats):
        t0 = time.perf_counter()
        run_policy(env, HoldForce(force))
        held_s.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        step = env.reset()
        control_steps = 0
        while not step.last():
            step = env.step(np.array([force]))
            control_steps += 1
        episode_s.append(time.perf_counter() - t0)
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
    t0 = time.perf_counter()
    ref = find_reference_force(inst)
    ref_s = time.perf_counter() - t0
    held, ep, roll, loop = (float(np.median(x)) for x in (held_s, episode_s, rollout_s, loop_s))
    return {"steps": len(controls), "held_s": held, "episode_s": ep, "rollout_s": roll,
            "loop_s": loop, "held_ratio": held / roll, "ratio": ep / roll,
            "env_steps_per_s": control_steps / ep, "ref_s": ref_s, "ref_evals": ref.evaluations}


def vector_rate(produce: str, num_envs: int, steps: int) -> float:
    """Control steps per second summed over the environments (reset time included)."""
    kwargs = dict(produce=produce, record=False)
    if num_envs == 1:
        env = gymnasium.make("dfgrasp/Grasp-v0", **kwargs)
    else:
        # spawned workers: this process has rendered (a forked EGL context hangs its child)
        env = gymnasium.make_vec("dfgrasp/Grasp-v0", num_envs=num_envs,
                                 vectorization_mode="async",
                                 vector_kwargs={"context": "spawn"}, **kwargs)
    env.reset(seed=0)
    action = np.full(env.action_space.shape, 3.0)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(action)
        if num_envs == 1 and (terminated or truncated):
            env.reset()
    rate = num_envs * steps / (time.perf_counter() - t0)
    env.close()
    return rate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--produce", default="apple,strawberry,banana,lettuce,button-mushroom")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--control-timestep", type=float, default=CONTROL_TIMESTEP_S)
    ap.add_argument("--vector-steps", type=int, default=1000, help="0 skips the vector figures")
    args = ap.parse_args()
    print(f"{'produce':18s} {'steps':>6s} {'held s':>7s} {'stepped s':>10s} {'rollout s':>10s} "
          f"{'loop s':>8s} {'held ratio':>11s} {'stepped ratio':>14s} {'env steps/s':>12s} "
          f"{'F_min search s':>15s} {'evals':>6s}")
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.produce.split(","):
            r = measure(name, Path(tmp), args.repeats, args.control_timestep)
            print(f"{name:18s} {r['steps']:6d} {r['held_s']:7.3f} {r['episode_s']:10.3f} "
                  f"{r['rollout_s']:10.3f} {r['loop_s']:8.3f} {r['held_ratio']:11.2f} "
                  f"{r['ratio']:14.2f} {r['env_steps_per_s']:12.0f} {r['ref_s']:15.2f} "
                  f"{r['ref_evals']:6d}")
        if args.vector_steps:
            os.environ["DFGRASP_ASSETS_DIR"] = tmp  # the gym env makes its instance there
            name = args.produce.split(",")[0]
            one = vector_rate(name, 1, args.vector_steps)
            two = vector_rate(name, 2, args.vector_steps)
            print(f"gymnasium env steps/s ({name}, constant grip, resets included): "
                  f"1 env {one:.0f}, make_vec async 2 envs {two:.0f} ({two / one:.2f}x)")


if __name__ == "__main__":
    main()
