"""Deformable produce: the flex model's accuracy per resolution, and the damage calibration.

    PYTHONPATH=. python benchmarks/deformable_accuracy.py [--parts convergence,calibration,limits,
        generated,fmin,stability]
        [--produce TYPE]

- convergence: peak indentation and strain of probes (one per probe shape) pinched at their
  crush force, with the pinch turned 0, 22.5 and 45 degrees against the flex grid, at each
  resolution; the error is against the finest resolution (the converged model). The generated
  button mushroom (seed 0, filled by TetGen) is studied too; --produce keeps one type's rows. The chosen
  resolution (deformable.RESOLUTION) is the cheapest whose mean indentation error is within 20%.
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
- stability: each deformable type's probe and generated seeds 0 .. 2 settled on the table with
  every grid node weighing its own lumped mass, then with the light nodes' weight spread over
  the others (deformable.balance_weight) at growing shares until the flex comes to rest: the
  largest node speed left after settling. --produce keeps the types named.

The constants the scoring uses are written by `bench calibrate damage` (the same
readings as `generated`); this script prints their spread. Speed: benchmarks/deformable_speed.py.

Timings are wall clock on one core of whatever machine runs this: compare within one run.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from benchmarks.flex_parts import convergence_instances, deformable_types, run_parts
from dfgrasp.env.damage_calibration import YAW_OFFSETS_RAD, calibrate, medians, pinches
from dfgrasp.env.flex_probes import probe_instance, squeeze
from dfgrasp.env.instances import ensure_instances
from dfgrasp.errors import SimulationError
from dfgrasp.produce import elastic
from dfgrasp.produce.catalog import produce_type
from dfgrasp.produce.generate import generate_set
from dfgrasp.scoring.damage import crush_pinch, limits_for, model_ratio
from dfgrasp.sim.deformable import (
    CONVERGED_RESOLUTION,
    RESOLUTION,
    WEIGHTLESS_NODE_SHARE,
    balance_weight,
)
from dfgrasp.sim.scene import FLEX_UNSTABLE_SPEED_M_S, Placement, Scene

RESOLUTIONS = (1, 3, 5, CONVERGED_RESOLUTION)
CATEGORY_SHAPE = {"part-of-produce": "box", "mushroom-family": "mushroom"}  # else ellipsoid
TOLERANCE = 0.20
def convergence(root: Path, produce_only: str | None = None) -> None:
    turns = ", ".join(f"{np.degrees(y):g}" for y in YAW_OFFSETS_RAD)
    print(f"\n== convergence: pinch at the crush force, the pinch turned {turns} degrees")
    worst: dict[int, float] = {}
    for inst in convergence_instances(root, produce_only):
        rows = {resolution: pinches(inst, resolution=resolution) for resolution in RESOLUTIONS}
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
    print("(the probes' ratios, for comparison: the scoring's come from generated instances, "
          "`--parts generated` and `bench calibrate damage`)")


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
    """The readings `bench calibrate damage` takes (generated instances pinched at their own
    crush force, each pinch turned against the flex grid: flex model / Hertz per pinch), with
    the spread of each type's median over the seeds and over the turns, beside the ratio the
    scoring uses (damage.MODEL_RATIOS, from scoring/data/model_ratios.json)."""
    del root  # each reading generates its instance in a scratch folder of its own
    angles = ", ".join(f"{np.degrees(y):g}" for y in YAW_OFFSETS_RAD)
    print(f"\n== generated instances at resolution {RESOLUTION}: flex model / Hertz at the crush "
          f"force, seeds 0..{seeds - 1}, each pinch turned {angles} degrees")
    print(f"{'instance':>26} {'k_d per turn':>16} {'k_e per turn':>16}")
    readings = calibrate(deformable_types(produce_only), seeds, workers=1, progress=False)
    by_type: dict[str, list[np.ndarray]] = {}
    for r in readings:
        if r.ratios is None:  # e.g. a flex that does not settle
            print(f"{r.name:>26} failed: {r.failed[0]}", flush=True)
            continue
        by_type.setdefault(r.produce, []).append(r.ratios)
        print(f"{r.name:>26} {' '.join(f'{v:.2f}' for v in r.ratios[:, 0]):>16} "
              f"{' '.join(f'{v:.2f}' for v in r.ratios[:, 1]):>16}", flush=True)
    print("\nper type: the median of every pinch; spread (max - min) / mean of the seeds' "
          "medians, and over the turns (mean over the seeds)")
    print(f"{'type':>22} {'used':>6} {'k_d':>5} {'seeds':>6} {'turns':>6} {'used':>6} "
          f"{'k_e':>5} {'seeds':>6} {'turns':>6}")
    for produce, median in medians(readings).items():
        k, used, cells = np.array(by_type[produce]), model_ratio(produce), []
        for i, ref in ((0, used.indentation), (1, used.strain)):
            per_seed = np.median(k[:, :, i], axis=1)
            over_seeds = np.ptp(per_seed) / per_seed.mean()
            over_turns = np.mean(np.ptp(k[:, :, i], axis=1) / k[:, :, i].mean(axis=1))
            cells.append(f"{ref:>6.2f} {median[i]:>5.2f} {over_seeds:>6.0%} {over_turns:>6.0%}")
        print(f"{produce:>22} {' '.join(cells)}", flush=True)
    print("(`bench calibrate damage` writes these medians to the file the scoring reads)")


def fmin(root: Path, produce_only: str | None = None) -> None:
    del root  # the store's instances: their F_min are cached there
    types = deformable_types(produce_only)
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
    for produce in deformable_types(produce_only):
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


PARTS = {"convergence": convergence, "calibration": calibration, "limits": limits, "generated": generated, "fmin": fmin, "stability": stability}


if __name__ == "__main__":
    sys.exit(run_parts(__doc__, PARTS, sys.argv[1:]))
