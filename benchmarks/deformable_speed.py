"""Deformable produce: speed and accuracy of each flex resolution, and the damage calibration.

    PYTHONPATH=. python benchmarks/deformable_speed.py [--parts speed,convergence,candidates,
        calibration,generated] [--produce TYPE]

- speed: a full grasp episode (approach, close, lift, hold, shake, release) of a tomato-sized
  probe, rigid and at each resolution: physics steps per second and episode wall time.
- convergence: peak indentation and strain of probes (one per probe shape) pinched at their
  crush force, with the pinch turned 0, 22.5 and 45 degrees against the flex grid, at each
  resolution; the error is against the finest resolution (the converged model). The generated
  button mushroom (seed 0, filled by TetGen) is studied too; --produce keeps one type's rows. The chosen
  resolution (deformable.RESOLUTION) is the cheapest whose mean indentation error is within 20%.
- candidates: per-step cost of speed-up candidates on the tomato probe held at its crush force
  (the model copied and changed after compiling), the minimum over interleaved repeats of CPU
  time, with the ratio to the model as built.
- calibration: every deformable type's probe pinched at its crush force at the chosen
  resolution, over the Hertz values of scoring.damage: damage.MODEL_RATIOS.
- generated: the same ratios on generated instances (seeds 0 .. --seeds - 1 of every deformable
  type) pinched at their own crush force: their spread per type, against the probe's ratio.
  --produce keeps the types named.

Timings are wall clock on one core of whatever machine runs this: compare within one run.
"""

from __future__ import annotations

import argparse
import copy
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from dfgrasp.produce import elastic
from dfgrasp.produce.catalog import produce_type
from dfgrasp.produce.generate import generate_set
from dfgrasp.scoring.damage import hertz_pinch, model_ratio
from dfgrasp.sim.deformable import CONVERGED_RESOLUTION, RESOLUTION
from dfgrasp.env import hold
from dfgrasp.sim.flex_probes import SQUEEZE, probe_instance, squeeze
from dfgrasp.sim.reference import reference_pose
from dfgrasp.sim.scene import Placement, Scene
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


def speed(root: Path) -> None:
    inst = probe_instance("tomato", root)
    print(f"\n== speed: full episode of {inst.name} at 1.5x its Coulomb force")
    print(f"{'model':>8} {'steps':>6} {'steps/s':>8} {'episode s':>10} {'indent mm':>10}")
    force = 1.5 * inst.mass_kg * 9.81 / (2 * inst.friction)
    for resolution in (None, *RESOLUTIONS):
        kwargs = {} if resolution is None else {"deformable": True, "resolution": resolution}
        scene = Scene("tabletop", [Placement(inst, (0.0, 0.0), 0.0)], **kwargs)
        scene.settle()
        pose = reference_pose(scene)
        trace = hold(scene, pose, force, ExecutionConfig(), record=False)
        dfm = trace.deformation
        print(f"{'rigid' if resolution is None else f'flex {resolution}':>8} {trace.steps:>6} "
              f"{trace.steps / trace.wall_s:>8.0f} {trace.wall_s:>10.2f} "
              f"{'-' if dfm is None else f'{dfm.peak_indentation_m * 1e3:.3f}':>10}"
              f"{'' if trace.error is None else '  error: ' + trace.error}", flush=True)


def convergence(root: Path, produce_only: str | None = None) -> None:
    turns = ", ".join(f"{np.degrees(y):g}" for y in YAW_OFFSETS_RAD)
    print(f"\n== convergence: pinch at the crush force, the pinch turned {turns} degrees")
    worst: dict[int, float] = {}
    for produce, shape in CONVERGENCE_PROBES:
        if produce_only and produce not in produce_only.split(","):
            continue
        inst = (generate_set([produce], [0], root=root, progress=False)[0] if shape == "generated"
                else probe_instance(produce, root, shape))
        rows = {}
        for resolution in RESOLUTIONS:
            t0 = time.perf_counter()
            traces = [squeeze(inst, inst.crush_force_n, resolution, yaw) for yaw in YAW_OFFSETS_RAD]
            wall = (time.perf_counter() - t0) / len(traces)
            failed = [t.error for t in traces if t.error or not t.contact]
            values = None if failed else np.array(
                [[t.deformation.peak_indentation_m, t.deformation.peak_strain] for t in traces])
            rows[resolution] = (values, wall, failed)
        ref = rows[CONVERGED_RESOLUTION][0]
        print(f"-- {inst.name}: F_c {inst.crush_force_n:.0f} N, "
              f"E {elastic.young_modulus_pa(inst) / 1e3:.0f} kPa")
        print(f"{'res':>4} {'squeeze s':>9} {'indentation mm per pinch':>30} {'err':>6} "
              f"{'strain per pinch':>24} {'err':>6}")
        for resolution, (values, wall, failed) in rows.items():
            if values is None:
                print(f"{resolution:>4} {wall:>9.1f}  failed: {failed[0] or 'no contact'}")
                continue
            text = [f"{resolution:>4} {wall:>9.1f}"]
            for k, scale in ((0, 1e3), (1, 1.0)):
                cells = " ".join(f"{v * scale:7.3f}" for v in values[:, k])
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


def candidates(root: Path, repeats: int = 4, steps: int = 40) -> None:
    inst = probe_instance("tomato", root)
    print(f"\n== candidates: CPU ms per physics step, {inst.name} held at {inst.crush_force_n:.0f} N "
          f"(min of {repeats} interleaved repeats of {steps} steps)")
    scene = Scene("tabletop", [Placement(inst, (0.0, 0.0), 0.0)], deformable=True)
    scene.settle()
    hold(scene, reference_pose(scene), inst.crush_force_n, SQUEEZE, record=False)
    state, ctrl = scene.state(), scene.data.ctrl.copy()
    off = mujoco.mjtDisableBit

    def changed(**opt) -> mujoco.MjModel:
        model = copy.deepcopy(scene.model)
        for key, value in opt.items():
            if key == "flex_selfcollide":
                model.flex_selfcollide[:] = value
            elif key == "disable":
                model.opt.disableflags |= value
            else:
                setattr(model.opt, key, value)
        return model

    models = {
        "as built (fan, 5120 tetrahedra)": scene.model,
        "flex self-collision off": changed(flex_selfcollide=0),
        "solver tolerance 1e-6": changed(tolerance=1e-6),
        "solver 5 iterations, 5 line search": changed(iterations=5, ls_iterations=5),
        "islands off": changed(disable=off.mjDSBL_ISLAND),
        "bound: no contacts": changed(disable=off.mjDSBL_CONTACT),
        "bound: no constraints": changed(disable=off.mjDSBL_CONSTRAINT),
    }
    best = dict.fromkeys(models, np.inf)
    for _ in range(repeats):
        for name, model in models.items():
            data = mujoco.MjData(model)
            mujoco.mj_setState(model, data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
            data.ctrl[:] = ctrl
            t0 = time.thread_time()
            mujoco.mj_step(model, data, nstep=steps)
            best[name] = min(best[name], (time.thread_time() - t0) / steps)
    base = best["as built (fan, 5120 tetrahedra)"]
    for name, value in best.items():
        print(f"{name:>38} {value * 1e3:7.2f} ms  {base / value:5.2f}x")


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
        hertz = hertz_pinch(inst.crush_force_n, elastic.young_modulus_pa(inst),
                            elastic.elasticity(produce).poisson, inst.dims_m)
        dfm = trace.deformation
        ratios[produce] = (dfm.peak_indentation_m / hertz.indentation_m,
                           dfm.peak_strain / hertz.strain)
        print(f"{produce:>22} {category:>18} {inst.crush_force_n:>6.1f} "
              f"{elastic.young_modulus_pa(inst) / 1e3:>6.0f} {hertz.radius_m * 1e3:>5.1f} "
              f"{dfm.peak_indentation_m * 1e3:>9.3f} {ratios[produce][0]:>6.2f} "
              f"{dfm.peak_strain:>7.4f} {ratios[produce][1]:>6.2f}", flush=True)
    print("damage.MODEL_RATIOS = {")
    for produce, (k_d, k_e) in ratios.items():
        print(f'    "{produce}": ModelRatio({k_d:.2f}, {k_e:.2f}),')
    print("}")


def generated(root: Path, produce_only: str | None = None, seeds: int = 3) -> None:
    print(f"\n== generated instances at resolution {RESOLUTION}: flex model / Hertz at the crush "
          f"force, seeds 0..{seeds - 1}")
    print(f"{'type':>22} {'probe k_d':>9} {'k_d per seed':>20} {'spread':>7} {'probe k_e':>9} "
          f"{'k_e per seed':>20} {'spread':>7}")
    for produce in elastic.deformable_types():
        if produce_only and produce not in produce_only.split(","):
            continue
        ratios = []
        for inst in generate_set([produce], list(range(seeds)), root=root, progress=False):
            trace = squeeze(inst, inst.crush_force_n, RESOLUTION)
            if trace.error or not trace.contact:
                print(f"{inst.name:>22} failed: {trace.error or 'no contact'}", flush=True)
                continue
            hertz = hertz_pinch(inst.crush_force_n, elastic.young_modulus_pa(inst),
                                elastic.elasticity(produce).poisson, inst.dims_m)
            ratios.append((trace.deformation.peak_indentation_m / hertz.indentation_m,
                           trace.deformation.peak_strain / hertz.strain))
        if not ratios:
            continue
        values, probe = np.array(ratios), model_ratio(produce)
        cells = []
        for k, ref in ((0, probe.indentation), (1, probe.strain)):
            spread = np.ptp(values[:, k]) / np.mean(values[:, k])  # (max - min) / mean
            cells.append(f"{ref:>9.2f} {' '.join(f'{v:.2f}' for v in values[:, k]):>20} "
                         f"{spread:>7.0%}")
        print(f"{produce:>22} {' '.join(cells)}", flush=True)


PARTS = {"speed": speed, "convergence": convergence, "candidates": candidates,
         "calibration": calibration, "generated": generated}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--parts", default=",".join(PARTS),
                        help=f"comma-separated, from {', '.join(PARTS)}")
    parser.add_argument("--produce", default=None,
                        help="convergence, generated: only these types (comma-separated)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="dfgrasp-probes-") as tmp:
        for part in args.parts.split(","):
            if part in ("convergence", "generated"):
                PARTS[part](Path(tmp), args.produce)
            else:
                PARTS[part](Path(tmp))


if __name__ == "__main__":
    sys.exit(main())
