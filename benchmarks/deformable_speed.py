"""Deformable produce: the speed of each flex resolution and of the candidates to speed it up.

    PYTHONPATH=. python benchmarks/deformable_speed.py [--parts speed,profile,candidates,timestep,
        episodes,repeats,longstep]
        [--produce TYPE]

- speed: a full grasp episode (approach, close, lift, hold, shake, release) of a tomato-sized
  probe, rigid and at each resolution (and resolution 5 at a 5 ms step):
  physics steps per second, episode wall time, and CPU time with the scene's build and settling.
- profile: where a full flex episode's time goes (tomato probe at 1.5x its Coulomb force), from
  MuJoCo's own timers per physics step, and the Python outside `mj_step` (the deformation
  tracker, mostly).
- candidates: per-step cost of speed-up candidates on the tomato probe held at its crush force
  (the model copied and changed after compiling), the minimum over interleaved repeats of CPU
  time, with the ratio to the model as built.
- timestep: the convergence probes' pinches at resolution 5 with a longer physics timestep
  (fewer steps, each about as dear), against the benchmark's 2 ms: CPU per squeeze and the
  error of each pinch's peak indentation and strain.
- episodes: the same instances' flex F_min bisected at a 5 ms physics step and at the
  benchmark's 2 ms, and their full flex episodes (approach to release, at 1.5x the 2 ms flex
  F_min) at both: held, slip, peaks, CPU.
- repeats: that episode at forces 1e-4 apart, at 2 and 5 ms: how chaotic its peak force is.
  --produce keeps the types named (about 4 min a type; TetGen mushrooms longer).
- longstep: full episodes, flex and rigid, of the same instances at 1.5x the cached flex F_min
  at 2 ms and at a 10 ms step (one physics step a control step), with MuJoCo's refsafe on and
  off: whether the one step that is 5x fewer holds. --produce keeps the types named.

The accuracy of the flex model and the damage calibration: benchmarks/deformable_accuracy.py.

Timings are wall clock on one core of whatever machine runs this: compare within one run.
"""

from __future__ import annotations

import copy
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np

from benchmarks.flex_parts import convergence_instances, deformable_types, run_parts
from dfgrasp.env import hold
from dfgrasp.env.damage_calibration import pinches
from dfgrasp.env.flex_probes import SQUEEZE, probe_instance, squeeze
from dfgrasp.env.instances import ensure_instances
from dfgrasp.env.reference import find_reference_force, reference_pose
from dfgrasp.errors import SimulationError
from dfgrasp.sim.deformable import (
    CONVERGED_RESOLUTION,
    RESOLUTION,
)
from dfgrasp.sim.scene import Placement, Scene
from dfgrasp.types import ExecutionConfig

RESOLUTIONS = (1, 3, 5, CONVERGED_RESOLUTION)
LONGER_TIMESTEP_S = 0.005  # the longer flex step studied against the benchmark's


def speed(root: Path) -> None:
    inst = probe_instance("tomato", root)
    print(f"\n== speed: full episode of {inst.name} at 1.5x its Coulomb force (and resolution "
          f"{RESOLUTION} at a {LONGER_TIMESTEP_S * 1e3:g} ms step)")
    print(f"{'model':>14} {'steps':>6} {'steps/s':>8} {'episode s':>10} {'CPU s':>6} "
          f"{'indent mm':>10}")
    force = 1.5 * inst.mass_kg * 9.81 / (2 * inst.friction)
    runs = [(resolution, ExecutionConfig()) for resolution in (None, *RESOLUTIONS)]
    runs.insert(RESOLUTIONS.index(RESOLUTION) + 2,
                (RESOLUTION, ExecutionConfig(timestep_s=LONGER_TIMESTEP_S)))
    for resolution, cfg in runs:
        kwargs = {} if resolution is None else {"deformable": True, "resolution": resolution}
        t0 = time.thread_time()
        scene = Scene("tabletop", [Placement(inst, (0.0, 0.0), 0.0)], **kwargs)
        scene.settle()
        pose = reference_pose(scene)
        trace = hold(scene, pose, force, cfg, record=False)
        cpu = time.thread_time() - t0
        dfm = trace.deformation
        label = "rigid" if resolution is None else f"flex {resolution} {cfg.timestep_s * 1e3:g} ms"
        print(f"{label:>14} {trace.steps:>6} {trace.steps / trace.wall_s:>8.0f} "
              f"{trace.wall_s:>10.2f} {cpu:>6.2f} "
              f"{'-' if dfm is None else f'{dfm.peak_indentation_m * 1e3:.3f}':>10}"
              f"{'' if trace.error is None else '  error: ' + trace.error}", flush=True)


def _held(inst) -> tuple[Scene, np.ndarray, np.ndarray]:
    """The flex scene of ``inst`` held at its crush force: the scene, its state and controls."""
    scene = Scene("tabletop", [Placement(inst, (0.0, 0.0), 0.0)], deformable=True)
    scene.settle()
    hold(scene, reference_pose(scene), inst.crush_force_n, SQUEEZE, record=False)
    return scene, scene.state(), scene.data.ctrl.copy()


COARSER_SURFACES = (3, 2)  # icosphere subdivisions: 1280 and 320 faces (tetrahedra)


def candidates(root: Path, repeats: int = 4, steps: int = 40) -> None:
    inst = probe_instance("tomato", root)
    print(f"\n== candidates: CPU ms per physics step, {inst.name} held at {inst.crush_force_n:.0f} N "
          f"(min of {repeats} interleaved repeats of {steps} steps)")
    scene, state, ctrl = _held(inst)
    off = mujoco.mjtDisableBit

    def changed(**opt) -> tuple[mujoco.MjModel, np.ndarray, np.ndarray]:
        model = copy.deepcopy(scene.model)
        for key, value in opt.items():
            if key == "flex_selfcollide":
                model.flex_selfcollide[:] = value
            elif key == "disable":
                model.opt.disableflags |= value
            else:
                setattr(model.opt, key, value)
        return model, state, ctrl

    def coarser(subdivisions: int) -> tuple[mujoco.MjModel, np.ndarray, np.ndarray]:
        with tempfile.TemporaryDirectory(prefix="dfgrasp-coarser-") as tmp:
            held, held_state, held_ctrl = _held(probe_instance("tomato", Path(tmp),
                                                               subdivisions=subdivisions))
        return held.model, held_state, held_ctrl

    models = {
        f"as built (fan, {scene.model.nflexelem} tetrahedra)": (scene.model, state, ctrl),
        "flex self-collision off": changed(flex_selfcollide=0),
        "solver tolerance 1e-6": changed(tolerance=1e-6),
        "solver 5 iterations, 5 line search": changed(iterations=5, ls_iterations=5),
        "islands off": changed(disable=off.mjDSBL_ISLAND),
        "conjugate-gradient solver": changed(solver=mujoco.mjtSolver.mjSOL_CG),
        "dense Jacobians": changed(jacobian=mujoco.mjtJacobian.mjJAC_DENSE),
        **{f"coarser surface ({m.nflexelem} tetrahedra)": (m, st, ct)
           for m, st, ct in map(coarser, COARSER_SURFACES)},
        "bound: no contacts": changed(disable=off.mjDSBL_CONTACT),
        "bound: no constraints": changed(disable=off.mjDSBL_CONSTRAINT),
    }
    best = dict.fromkeys(models, np.inf)
    for _ in range(repeats):
        for name, (model, start, controls) in models.items():
            data = mujoco.MjData(model)
            mujoco.mj_setState(model, data, start, mujoco.mjtState.mjSTATE_INTEGRATION)
            data.ctrl[:] = controls
            t0 = time.thread_time()
            mujoco.mj_step(model, data, nstep=steps)
            best[name] = min(best[name], (time.thread_time() - t0) / steps)
    base = next(iter(best.values()))
    for name, value in best.items():
        print(f"{name:>38} {value * 1e3:7.2f} ms  {base / value:5.2f}x")


def profile(root: Path) -> None:
    inst = probe_instance("tomato", root)
    force = 1.5 * inst.mass_kg * 9.81 / (2 * inst.friction)
    print(f"\n== profile: full episode of {inst.name} at {force:.2f} N, resolution {RESOLUTION}")
    scene = Scene("tabletop", [Placement(inst, (0.0, 0.0), 0.0)], deformable=True)
    scene.settle()
    m = scene.model
    print(f"model: {m.nv} dofs, {m.flex_nodenum[0]} grid nodes, {m.nflexvert} flex vertices, "
          f"{m.nflexelem} tetrahedra")
    mujoco.set_mjcb_time(time.perf_counter)
    try:
        trace = hold(scene, reference_pose(scene), force, ExecutionConfig(), record=False)
    finally:
        mujoco.set_mjcb_time(None)
    timer, tm = scene.data.timer, mujoco.mjtTimer
    steps = timer[tm.mjTIMER_STEP].number

    def ms(*stages) -> float:  # per physics step, summed over the stages
        return sum(timer[int(t)].duration for t in stages) / steps * 1e3

    total = trace.wall_s / trace.steps * 1e3
    rows = [("collision (broad + narrow phase)", ms(tm.mjTIMER_POS_COLLISION)),
            ("rest of position (kinematics, flex, inertia)",
             ms(tm.mjTIMER_POSITION) - ms(tm.mjTIMER_POS_COLLISION)),
            ("velocity (incl. passive forces)", ms(tm.mjTIMER_VELOCITY)),
            ("acceleration (discrete integrator's M + hD + h^2 K)", ms(tm.mjTIMER_FORWARD) - ms(
                tm.mjTIMER_POSITION, tm.mjTIMER_VELOCITY, tm.mjTIMER_ACTUATION,
                tm.mjTIMER_CONSTRAINT)),
            ("constraint solver (Newton in that metric)", ms(tm.mjTIMER_CONSTRAINT)),
            ("actuation and advance", ms(tm.mjTIMER_ACTUATION, tm.mjTIMER_ADVANCE)),
            ("Python outside mj_step (deformation tracker)", total - ms(tm.mjTIMER_STEP))]
    print(f"{trace.steps} steps, {trace.wall_s:.1f} s; ms per step:")
    for name, value in rows:
        print(f"{name:>52} {value:6.2f} ms {value / total:5.0%}")


CONTROL_STEP_S = 0.01  # the longest physics step an episode takes: one a control step
NO_REFSAFE = int(mujoco.mjtDisableBit.mjDSBL_REFSAFE)
# whole fractions of the 10 ms control step; at 10 ms also with MuJoCo's refsafe off, which
# otherwise clamps the contacts' 5 ms time constant to two steps
TIMESTEPS = ((0.002, 0), (0.005, 0), (CONTROL_STEP_S, 0), (CONTROL_STEP_S, NO_REFSAFE))


def timestep(root: Path, produce_only: str | None = None) -> None:
    print(f"\n== timestep: the convergence probes at resolution {RESOLUTION}, error against "
          f"{TIMESTEPS[0][0] * 1e3:g} ms (max over the pinches turned 0, 22.5, 45 degrees)")
    print(f"{'probe':>30} {'dt ms':>5} {'refsafe':>7} {'CPU s':>6} {'indentation mm':>24} "
          f"{'err':>6} {'strain':>21} {'err':>6}")
    for inst in convergence_instances(root, produce_only):
        base = None
        for dt, off in TIMESTEPS:
            values, cpu, failed = pinches(inst, replace(SQUEEZE, timestep_s=dt),
                                           disableflags=off)
            step = f"{inst.name:>30} {dt * 1e3:>5g} {'off' if off else 'on':>7}"
            if values is None:
                print(f"{step} failed: {failed[0]}")
                continue
            base = values if base is None else base
            err = np.abs(values / base - 1).max(axis=0)
            print(f"{step} {cpu:>6.1f} "
                  f"{' '.join(f'{v:7.4f}' for v in values[:, 0]):>24} {err[0]:>6.1%} "
                  f"{' '.join(f'{v:6.4f}' for v in values[:, 1]):>21} {err[1]:>6.1%}",
                  flush=True)


def _episode_row(trace, cpu_s: float) -> str:
    """held, slip, peak force, indentation and strain (``-`` for a rigid item), CPU."""
    d = trace.deformation
    held = "error" if trace.error else ("drop" if trace.dropped else "held")
    shape = (f"{'-':>7} {'-':>6}" if d is None else
             f"{d.peak_indentation_m * 1e3:>7.4f} {d.peak_strain:>6.4f}")
    return f"{held:>5} {trace.slip_m * 1e3:>6.2f} {trace.peak_force_n:>7.3f} {shape} {cpu_s:>6.1f}"


def episodes(root: Path, produce_only: str | None = None) -> None:
    """Full flex episodes and the flex F_min at a 5 ms physics step against the benchmark's
    2 ms, on the store's seed-0 instance of every deformable type."""
    del root
    types = deformable_types(produce_only)
    slow = ExecutionConfig()
    fast = replace(slow, timestep_s=LONGER_TIMESTEP_S)
    now, before = f"{fast.timestep_s * 1e3:g}", f"{slow.timestep_s * 1e3:g}"
    print(f"\n== episodes: full flex episodes (at 1.5x the {before} ms flex F_min) and the flex "
          f"F_min (bisection to 1%) at {now} ms against {before} ms, seed 0 of each type")
    print(f"{'instance':>24} {'dt':>3} {'held':>5} {'slip mm':>6} {'peak N':>7} {'ind mm':>7} "
          f"{'strain':>6} {'CPU s':>6} {'F_min N':>8} {'CPU s':>6}")
    for inst in ensure_instances(types, 1, workers=1, progress=False):
        refs = {}
        for label, cfg in ((before, slow), (now, fast)):
            t0 = time.thread_time()
            refs[label] = (find_reference_force(inst, replace(cfg, release=False),
                                                deformable=True), time.thread_time() - t0)
        f_min = refs[before][0].force_n
        if f_min is None:
            print(f"{inst.name:>24} no flex F_min at {before} ms: {refs[before][0].reason}")
            continue
        for label, cfg in ((before, slow), (now, fast)):
            t0 = time.thread_time()
            try:
                trace = squeeze(inst, 1.5 * f_min, RESOLUTION, 0.0, cfg)
            except SimulationError as exc:
                print(f"{inst.name:>24} {label:>3} failed: {exc}")
                continue
            ref, cpu = refs[label]
            force = "-" if ref.force_n is None else f"{ref.force_n:.4f}"
            print(f"{inst.name:>24} {label:>3} {_episode_row(trace, time.thread_time() - t0)} "
                  f"{force:>8} {cpu:>6.1f}", flush=True)
        if refs[now][0].force_n is not None:
            print(f"{'':>24} flex F_min {now} ms / {before} ms: "
                  f"{refs[now][0].force_n / f_min:.3f}")


def longstep(root: Path, produce_only: str | None = None) -> None:
    """Full episodes (rigid and flex) of the store's seed-0 instance of every deformable type
    at 1.5x its cached flex F_min, at the benchmark's 2 ms and at a 10 ms step (one a control
    step: 5x fewer), with MuJoCo's refsafe on (it clamps the contacts' 5 ms time constant to
    two steps, 20 ms) and off (the 5 ms kept, as at 2 ms, where refsafe clamps nothing)."""
    del root
    types = deformable_types(produce_only)
    runs = (("flex", 0.002, 0), ("flex", CONTROL_STEP_S, 0), ("flex", CONTROL_STEP_S, NO_REFSAFE),
            ("rigid", 0.002, 0), ("rigid", CONTROL_STEP_S, 0))
    print(f"\n== longstep: full episodes at 1.5x the cached flex F_min at 2 and "
          f"{CONTROL_STEP_S * 1e3:g} ms (refsafe on / off), seed 0 of each type")
    print(f"{'instance':>26} {'model':>5} {'dt':>3} {'refsafe':>7} {'held':>5} {'slip mm':>6} "
          f"{'peak N':>7} {'ind mm':>7} {'strain':>6} {'CPU s':>6}")
    for inst in ensure_instances(types, 1, workers=1, progress=False, deformable=True):
        for model, dt, off in runs:
            t0 = time.thread_time()
            trace = squeeze(inst, 1.5 * inst.ref_force_n, RESOLUTION if model == "flex" else None,
                            0.0, ExecutionConfig(timestep_s=dt), disableflags=off)
            print(f"{inst.name:>26} {model:>5} {dt * 1e3:>3g} {'off' if off else 'on':>7} "
                  f"{_episode_row(trace, time.thread_time() - t0)}", flush=True)


NUDGES = (1.0, 1.0 + 1e-4, 1.0 - 1e-4)  # forces a hair apart: how chaotic an episode is


def repeats(root: Path, produce_only: str | None = None) -> None:
    """The `episodes` part's episode of each type at forces a hair apart, at 2 and 5 ms."""
    del root
    types = deformable_types(produce_only)
    print(f"\n== repeats: full flex episodes at 1.5x the cached flex F_min times "
          f"{', '.join(f'{n:g}' for n in NUDGES)}: peak pad force N and indentation mm")
    for inst in ensure_instances(types, 1, workers=1, progress=False, deformable=True):
        for cfg in (ExecutionConfig(), ExecutionConfig(timestep_s=LONGER_TIMESTEP_S)):
            traces = [squeeze(inst, 1.5 * nudge * inst.ref_force_n, RESOLUTION, 0.0, cfg)
                      for nudge in NUDGES]
            print(f"{inst.name:>24} {cfg.timestep_s * 1e3:g} ms: peaks "
                  f"{' '.join(f'{t.peak_force_n:.3f}' for t in traces)} N, indentation "
                  f"{' '.join(f'{t.deformation.peak_indentation_m * 1e3:.4f}' for t in traces)}"
                  f" mm", flush=True)


PARTS = {"speed": speed, "profile": profile, "candidates": candidates, "timestep": timestep, "episodes": episodes, "repeats": repeats, "longstep": longstep}


if __name__ == "__main__":
    sys.exit(run_parts(__doc__, PARTS, sys.argv[1:]))
