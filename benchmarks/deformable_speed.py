"""Deformable produce: speed and accuracy of each flex resolution, and the damage calibration.

    PYTHONPATH=. python benchmarks/deformable_speed.py [--parts speed,profile,convergence,
        candidates,timestep,calibration,limits,generated,fmin,episodes,repeats,longstep,
        stability]
        [--produce TYPE]

- speed: a full grasp episode (approach, close, lift, hold, shake, release) of a tomato-sized
  probe, rigid and at each resolution (and resolution 5 at a 5 ms step):
  physics steps per second, episode wall time, and CPU time with the scene's build and settling.
- convergence: peak indentation and strain of probes (one per probe shape) pinched at their
  crush force, with the pinch turned 0, 22.5 and 45 degrees against the flex grid, at each
  resolution; the error is against the finest resolution (the converged model). The generated
  button mushroom (seed 0, filled by TetGen) is studied too; --produce keeps one type's rows. The chosen
  resolution (deformable.RESOLUTION) is the cheapest whose mean indentation error is within 20%.
- profile: where a full flex episode's time goes (tomato probe at 1.5x its Coulomb force), from
  MuJoCo's own timers per physics step, and the Python outside `mj_step` (the deformation
  tracker, mostly).
- candidates: per-step cost of speed-up candidates on the tomato probe held at its crush force
  (the model copied and changed after compiling), the minimum over interleaved repeats of CPU
  time, with the ratio to the model as built.
- timestep: the convergence probes' pinches at resolution 5 with a longer physics timestep
  (fewer steps, each about as dear), against the benchmark's 2 ms: CPU per squeeze and the
  error of each pinch's peak indentation and strain.
- calibration: every deformable type's probe pinched at its crush force at the chosen
  resolution, over the Hertz values of scoring.damage: the first calibration, for comparison.
- limits: the indentation and strain limits at each type's nominal crush force, modulus and
  size (its probe), from damage.MODEL_RATIOS.
- generated: the same ratios on generated instances (seeds 0 .. 2 of every deformable type)
  pinched at their own crush force, each pinch turned 0, 22.5 and 45 degrees against the flex
  grid: per pinch, and per type their median (damage.MODEL_RATIOS) and spread over the seeds
  and over the turns. --produce keeps the types named.
- fmin: flex against rigid F_min of the deformable suite's instances (seed 0 of every deformable
  type) from the instance store, measured there where missing (about ten flex episodes an
  instance; `bench run --suite deformable` measures and caches them).
- episodes: the same instances' flex F_min bisected at a 5 ms physics step and at the
  benchmark's 2 ms, and their full flex episodes (approach to release, at 1.5x the 2 ms flex
  F_min) at both: held, slip, peaks, CPU.
- repeats: that episode at forces 1e-4 apart, at 2 and 5 ms: how chaotic its peak force is.
  --produce keeps the types named (about 4 min a type; TetGen mushrooms longer).
- longstep: full episodes, flex and rigid, of the same instances at 1.5x the cached flex F_min
  at 2 ms and at a 10 ms step (one physics step a control step), with MuJoCo's refsafe on and
  off: whether the one step that is 5x fewer holds. --produce keeps the types named.
- stability: each deformable type's probe and generated seeds 0 .. 2 settled on the table with
  every grid node weighing its own lumped mass, then with the light nodes' weight spread over
  the others (deformable.balance_weight) at growing shares until the flex comes to rest: the
  largest node speed left after settling. --produce keeps the types named.

Timings are wall clock on one core of whatever machine runs this: compare within one run.
"""

from __future__ import annotations

import argparse
import copy
import sys
from dataclasses import replace
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from dfgrasp.env.instances import ensure_instances
from dfgrasp.errors import SimulationError
from dfgrasp.produce import elastic
from dfgrasp.produce.catalog import produce_type
from dfgrasp.produce.generate import generate_set
from dfgrasp.scoring.damage import crush_pinch, limits_for, model_ratio
from dfgrasp.sim.deformable import (CONVERGED_RESOLUTION, RESOLUTION, WEIGHTLESS_NODE_SHARE,
                                    balance_weight)
from dfgrasp.env import hold
from dfgrasp.env.flex_probes import SQUEEZE, probe_instance, squeeze
from dfgrasp.env.reference import find_reference_force, reference_pose
from dfgrasp.sim.scene import FLEX_UNSTABLE_SPEED_M_S, Placement, Scene
from dfgrasp.types import ExecutionConfig

RESOLUTIONS = (1, 3, 5, CONVERGED_RESOLUTION)
YAW_OFFSETS_RAD = (0.0, np.pi / 8, np.pi / 4)
# "generated": the type's generated instance (seed 0) instead of a probe; the generated
# mushroom's cap hangs over its gills, so its flex is filled by TetGen, not fanned
CONVERGENCE_PROBES = (("strawberry", "ellipsoid"), ("tomato", "ellipsoid"),
                      ("watermelon-flesh", "box"), ("button-mushroom", "mushroom"),
                      ("button-mushroom", "generated"))
CATEGORY_SHAPE = {"part-of-produce": "box", "mushroom-family": "mushroom"}  # else ellipsoid
TOLERANCE = 0.20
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


def _wanted(produce: str, produce_only: str | None) -> bool:
    """Whether --produce (comma-separated types; None: all) keeps ``produce``."""
    return not produce_only or produce in produce_only.split(",")


def _deformable_types(produce_only: str | None) -> list[str]:
    return [t for t in elastic.deformable_types() if _wanted(t, produce_only)]


def _convergence_instances(root: Path, produce_only: str | None = None) -> list:
    return [generate_set([produce], [0], root=root, progress=False)[0] if shape == "generated"
            else probe_instance(produce, root, shape)
            for produce, shape in CONVERGENCE_PROBES if _wanted(produce, produce_only)]


def convergence(root: Path, produce_only: str | None = None) -> None:
    turns = ", ".join(f"{np.degrees(y):g}" for y in YAW_OFFSETS_RAD)
    print(f"\n== convergence: pinch at the crush force, the pinch turned {turns} degrees")
    worst: dict[int, float] = {}
    for inst in _convergence_instances(root, produce_only):
        rows = {resolution: _pinches(inst, resolution=resolution) for resolution in RESOLUTIONS}
        ref = rows[CONVERGED_RESOLUTION][0]
        print(f"-- {inst.name}: F_c {inst.crush_force_n:.0f} N, "
              f"E {elastic.young_modulus_pa(inst) / 1e3:.0f} kPa")
        print(f"{'res':>4} {'CPU s':>9} {'indentation mm per pinch':>30} {'err':>6} "
              f"{'strain per pinch':>24} {'err':>6}")
        for resolution, (values, wall, failed) in rows.items():
            if values is None:
                print(f"{resolution:>4} {wall:>9.1f}  failed: {failed[0]}")
                continue
            text = [f"{resolution:>4} {wall:>9.1f}"]
            for k in (0, 1):
                cells = " ".join(f"{v:7.3f}" for v in values[:, k])
                err = "" if ref is None else f"{np.mean(np.abs(values[:, k] / ref[:, k] - 1)):6.0%}"
                text.append(f"{cells:>{30 if k == 0 else 24}} {err:>6}")
                if k == 0 and ref is not None:
                    worst[resolution] = max(worst.get(resolution, 0.0),
                                            float(np.mean(np.abs(values[:, 0] / ref[:, 0] - 1))))
            print(" ".join(text), flush=True)
    passing = [r for r in RESOLUTIONS if worst.get(r, np.inf) <= TOLERANCE]
    print(f"worst mean indentation error per resolution: "
          f"{ {r: f'{e:.0%}' for r, e in worst.items()} }; cheapest within {TOLERANCE:.0%}: "
          f"{min(passing) if passing else 'none'} (deformable.RESOLUTION = {RESOLUTION})")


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


def _pinches(inst, cfg: ExecutionConfig = SQUEEZE, resolution: int = RESOLUTION,
             disableflags: int = 0):
    """Peak indentation (mm) and strain (3, 2) of the squeezes turned by YAW_OFFSETS_RAD, the
    CPU seconds per squeeze, and the failures."""
    t0 = time.thread_time()
    try:
        traces = [squeeze(inst, inst.crush_force_n, resolution, yaw, cfg, disableflags)
                  for yaw in YAW_OFFSETS_RAD]
    except SimulationError as exc:  # e.g. a flex that does not settle
        return None, time.thread_time() - t0, [str(exc)]
    cpu = (time.thread_time() - t0) / len(traces)
    failed = [t.error or "no contact" for t in traces if t.error or not t.contact]
    values = None if failed else np.array(
        [[t.deformation.peak_indentation_m * 1e3, t.deformation.peak_strain] for t in traces])
    return values, cpu, failed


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
    for inst in _convergence_instances(root, produce_only):
        base = None
        for dt, off in TIMESTEPS:
            values, cpu, failed = _pinches(inst, replace(SQUEEZE, timestep_s=dt),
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


def calibration(root: Path) -> None:
    print(f"\n== calibration at resolution {RESOLUTION}: flex model / Hertz at the crush force")
    print(f"{'type':>22} {'category':>18} {'F_c N':>6} {'E kPa':>6} {'R mm':>5} "
          f"{'indent mm':>9} {'/Hertz':>6} {'strain':>7} {'/Hertz':>6}")
    ratios = {}
    for produce in elastic.deformable_types():
        category = produce_type(produce).category
        inst = probe_instance(produce, root, CATEGORY_SHAPE.get(category, "ellipsoid"))
        trace = squeeze(inst, inst.crush_force_n, RESOLUTION)
        if trace.error or not trace.contact:
            print(f"{produce:>22} failed: {trace.error or 'no contact'}")
            continue
        hertz = crush_pinch(inst)
        dfm = trace.deformation
        ratios[produce] = (dfm.peak_indentation_m / hertz.indentation_m,
                           dfm.peak_strain / hertz.strain)
        print(f"{produce:>22} {category:>18} {inst.crush_force_n:>6.1f} "
              f"{elastic.young_modulus_pa(inst) / 1e3:>6.0f} {hertz.radius_m * 1e3:>5.1f} "
              f"{dfm.peak_indentation_m * 1e3:>9.3f} {ratios[produce][0]:>6.2f} "
              f"{dfm.peak_strain:>7.4f} {ratios[produce][1]:>6.2f}", flush=True)
    print("the probes' ratios (damage.MODEL_RATIOS comes from --parts generated) = {")
    for produce, (k_d, k_e) in ratios.items():
        print(f'    "{produce}": ModelRatio({k_d:.2f}, {k_e:.2f}),')
    print("}")


def limits(root: Path) -> None:
    """The deformation limits at each type's nominal crush force, modulus and size (its probe)
    from damage.MODEL_RATIOS: what the benchmark scores against."""
    print("\n== limits at each type's nominal values (damage.limits_for on its probe)")
    print(f"{'category':>18} {'type':>22} {'F_c N':>6} {'E kPa':>6} {'R mm':>5} {'Hertz d':>7} "
          f"{'a/R':>6} {'k_d':>5} {'k_e':>5} {'d_lim mm':>8} {'e_lim':>6}")
    for produce in elastic.deformable_types():
        category = produce_type(produce).category
        inst = probe_instance(produce, root, CATEGORY_SHAPE.get(category, "ellipsoid"))
        hertz = crush_pinch(inst)
        ratio, lim = model_ratio(produce), limits_for(inst)
        print(f"{category:>18} {produce:>22} {inst.crush_force_n:>6.0f} "
              f"{elastic.young_modulus_pa(inst) / 1e3:>6.0f} {hertz.radius_m * 1e3:>5.1f} "
              f"{hertz.indentation_m * 1e3:>7.2f} {hertz.strain:>6.3f} {ratio.indentation:>5.2f} "
              f"{ratio.strain:>5.2f} {lim.indentation_m * 1e3:>8.2f} {lim.strain:>6.3f}",
              flush=True)


def generated(root: Path, produce_only: str | None = None, seeds: int = 3) -> None:
    """Generated instances pinched at their own crush force, each pinch turned against the flex
    grid as in `convergence`: flex model / Hertz per pinch. A type's ratio is the median of its
    pinches (damage.MODEL_RATIOS); the spread is split into the seeds' and the turns' share."""
    angles = ", ".join(f"{np.degrees(y):g}" for y in YAW_OFFSETS_RAD)
    print(f"\n== generated instances at resolution {RESOLUTION}: flex model / Hertz at the crush "
          f"force, seeds 0..{seeds - 1}, each pinch turned {angles} degrees")
    print(f"{'instance':>26} {'k_d per turn':>16} {'k_e per turn':>16}")
    by_type: dict[str, np.ndarray] = {}  # (seeds, turns, 2)
    for produce in _deformable_types(produce_only):
        rows = []
        for inst in generate_set([produce], list(range(seeds)), root=root, progress=False):
            values, _, failed = _pinches(inst)
            if values is None:  # e.g. a flex that does not settle
                print(f"{inst.name:>26} failed: {failed[0]}", flush=True)
                continue
            hertz = crush_pinch(inst)
            rows.append(values / [hertz.indentation_m * 1e3, hertz.strain])
            print(f"{inst.name:>26} {' '.join(f'{v:.2f}' for v in rows[-1][:, 0]):>16} "
                  f"{' '.join(f'{v:.2f}' for v in rows[-1][:, 1]):>16}", flush=True)
        if rows:
            by_type[produce] = np.array(rows)
    print("\nper type: the median of every pinch; spread (max - min) / mean of the seeds' "
          "medians, and over the turns (mean over the seeds)")
    print(f"{'type':>22} {'used':>6} {'k_d':>5} {'seeds':>6} {'turns':>6} {'used':>6} "
          f"{'k_e':>5} {'seeds':>6} {'turns':>6}")
    medians = {produce: np.median(k.reshape(-1, 2), axis=0) for produce, k in by_type.items()}
    for produce, k in by_type.items():
        used, cells = model_ratio(produce), []
        for i, ref in ((0, used.indentation), (1, used.strain)):
            per_seed = np.median(k[:, :, i], axis=1)
            over_seeds = np.ptp(per_seed) / per_seed.mean()
            over_turns = np.mean(np.ptp(k[:, :, i], axis=1) / k[:, :, i].mean(axis=1))
            cells.append(f"{ref:>6.2f} {medians[produce][i]:>5.2f} {over_seeds:>6.0%} "
                         f"{over_turns:>6.0%}")
        print(f"{produce:>22} {' '.join(cells)}", flush=True)
    print("damage.MODEL_RATIOS, the medians of every pinch = {")
    for produce, (k_d, k_e) in medians.items():
        print(f'    "{produce}": ModelRatio({k_d:.2f}, {k_e:.2f}),')
    print("}")


def fmin(root: Path, produce_only: str | None = None) -> None:
    del root  # the store's instances: their F_min are cached there
    types = _deformable_types(produce_only)
    rigid = ensure_instances(types, 1, workers=2, progress=False)
    flex = ensure_instances(types, 1, workers=2, progress=True, deformable=True)
    print("\n== fmin: flex against rigid F_min (bisection to 1%), seed 0 of each type")
    print(f"{'instance':>24} {'Coulomb N':>9} {'rigid N':>8} {'x C':>5} {'flex N':>8} {'x C':>5} "
          f"{'flex/rigid':>10}")
    ratios = []
    for r, f in zip(rigid, flex):
        coulomb = r.mass_kg * 9.81 / (2 * r.friction)
        cells = [f"{'-':>8} {'-':>5}" if v is None else f"{v:>8.3f} {v / coulomb:>5.2f}"
                 for v in (r.ref_force_n, f.ref_force_n)]
        ratio = (None if r.ref_force_n is None or f.ref_force_n is None
                 else f.ref_force_n / r.ref_force_n)
        if ratio is not None:
            ratios.append(ratio)
        print(f"{r.name:>24} {coulomb:>9.3f} {cells[0]} {cells[1]} "
              f"{'-' if ratio is None else f'{ratio:.2f}':>10}")
    if ratios:
        dev = np.abs(np.array(ratios) - 1)
        print(f"flex/rigid over {len(ratios)} types: median {np.median(ratios):.2f}, "
              f"range {min(ratios):.2f} to {max(ratios):.2f}; |flex/rigid - 1| median "
              f"{np.median(dev):.0%}, max {dev.max():.0%}")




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
    types = _deformable_types(produce_only)
    slow = ExecutionConfig()
    fast = replace(slow, timestep_s=LONGER_TIMESTEP_S)
    now, before = f"{fast.timestep_s * 1e3:g}", f"{slow.timestep_s * 1e3:g}"
    print(f"\n== episodes: full flex episodes (at 1.5x the {before} ms flex F_min) and the flex "
          f"F_min (bisection to 1%) at {now} ms against {before} ms, seed 0 of each type")
    print(f"{'instance':>24} {'dt':>3} {'held':>5} {'slip mm':>6} {'peak N':>7} {'ind mm':>7} "
          f"{'strain':>6} {'CPU s':>6} {'F_min N':>8} {'CPU s':>6}")
    for inst in ensure_instances(types, 1, workers=1, progress=False):
        refs, rows = {}, {}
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
    types = _deformable_types(produce_only)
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
    types = _deformable_types(produce_only)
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


SHARES = (0.0, 0.001, 0.003, WEIGHTLESS_NODE_SHARE)  # 0: every node weighs its own mass


def _settled_speed(inst, share: float) -> tuple[float, str, int]:
    """Largest node speed after settling with the nodes below ``share`` weightless; how many
    moving nodes that made weightless (a pinned node weighs nothing) and their share of the
    mass; how many nodes move."""
    scene = Scene("tabletop", [Placement(inst, (0.0, 0.0), 0.0)], deformable=True)
    nodes = scene.flex.node_bodies[scene.flex.node_moving]
    balance_weight(scene.model, scene.flex.node_bodies, share)
    light = scene.model.body_gravcomp[nodes] == 1.0
    mass = scene.model.body_mass[nodes]
    moved = f"{light.sum():>3} {mass[light].sum() / mass.sum():>4.1%}"
    try:
        return scene.settle(), moved, len(nodes)
    except SimulationError:  # the flex ran away; its speed is what settling measured last
        return float(np.abs(scene.data.qvel[scene.item_dofs]).max()), moved, len(nodes)


def stability(root: Path, produce_only: str | None = None) -> None:
    print(f"\n== stability: largest node speed m/s after settling (a flex faster than "
          f"{FLEX_UNSTABLE_SPEED_M_S:g} m/s has run away), with the nodes lighter than each share "
          f"of the heaviest weightless (how many of the moving nodes, their share of the mass); "
          f"the shares below the benchmark's {WEIGHTLESS_NODE_SHARE:.0%} are tried only while "
          f"the flex has not come to rest")
    print(f"{'instance':>26} {'moving':>6} " + " ".join(f"{s:>19.1%}" for s in SHARES))
    for produce in _deformable_types(produce_only):
        shape = CATEGORY_SHAPE.get(produce_type(produce).category, "ellipsoid")
        for inst in [probe_instance(produce, root, shape),
                     *generate_set([produce], [0, 1, 2], root=root, progress=False)]:
            cells, speed, nodes = [], np.inf, 0
            for share in SHARES:
                if share != WEIGHTLESS_NODE_SHARE and speed <= FLEX_UNSTABLE_SPEED_M_S:
                    cells.append(f"{'':>19}")
                    continue
                speed, light, nodes = _settled_speed(inst, share)
                cells.append(f"{speed:>8.4f} ({light})")
            print(f"{inst.name:>26} {nodes:>6} " + " ".join(cells), flush=True)


PARTS = {"speed": speed, "profile": profile, "convergence": convergence,
         "candidates": candidates, "timestep": timestep, "calibration": calibration,
         "limits": limits, "generated": generated, "fmin": fmin, "episodes": episodes,
         "repeats": repeats, "longstep": longstep, "stability": stability}
BY_TYPE = ("convergence", "timestep", "generated", "fmin", "episodes", "repeats", "longstep",
           "stability")  # parts that take --produce


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--parts", default=",".join(PARTS),
                        help=f"comma-separated, from {', '.join(PARTS)}")
    parser.add_argument("--produce", default=None,
                        help=f"{', '.join(BY_TYPE)}: only these types (comma-separated)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="dfgrasp-probes-") as tmp:
        for part in args.parts.split(","):
            if part in BY_TYPE:
                PARTS[part](Path(tmp), args.produce)
            else:
                PARTS[part](Path(tmp))


if __name__ == "__main__":
    sys.exit(main())
