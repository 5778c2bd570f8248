"""Does the grasp dataset's cheap label (geometry and statics) agree with full episodes?

Draws ``--sample`` labelled pinches from a grasp dataset (half positive, half negative, the
negatives among those the statics refused: geometric refusals are not simulated), replays
each observation's scene (``grasp_data.observation_scene``) and runs the whole episode
(approach, guarded close, lift, hold, shake) at ``grasp_data.episode_force`` with
``dfgrasp.env.hold`` (the benchmark's episode). Prints each pinch, the confusion counts
and the agreement.

    python benchmarks/grasp_labels.py --data /work/data/grasp --sample 12
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from dfgrasp.learned.grasp_data import episode_force, load_grasp_dataset, observation_scene
from dfgrasp.env import hold
from dfgrasp.sim.reference import holds
from dfgrasp.types import ExecutionConfig, GraspPose


def replay(ds, data_dir: Path, c: int, types: tuple[str, ...]) -> bool:
    """Whether candidate ``c`` holds through a full episode at its observation's label force."""
    i = int(ds.owner[c])
    scene, _ = observation_scene(str(ds.produce[i]), int(ds.seed[i]), str(ds.scene[i]),
                                 int(ds.placement[i]), data_dir / "instances", types)
    x, y, z, yaw, opening, width = (float(v) for v in ds.poses[c])
    cfg = ExecutionConfig(release=False)
    inst = scene.target
    trace = hold(scene, GraspPose((x, y, z), yaw, opening, width),
                 episode_force(inst.mass_kg, inst.friction), cfg, record=False)
    return holds(trace, cfg)


def main() -> None:
    import json

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--sample", type=int, default=12)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    ds = load_grasp_dataset(args.data)
    types = tuple(json.loads((args.data / "grasp_dataset.json").read_text())["spec"]["types"])
    rng = np.random.default_rng(args.seed)
    pos = np.flatnonzero(ds.labels)
    neg = np.flatnonzero(~ds.labels & np.isfinite(ds.forces))  # refused by the statics
    half = args.sample // 2
    picks = np.concatenate([rng.choice(pos, min(half, len(pos)), replace=False),
                            rng.choice(neg, min(args.sample - half, len(neg)), replace=False)])
    counts = {(a, b): 0 for a in (True, False) for b in (True, False)}
    t0 = time.perf_counter()
    for c in picks:
        i = int(ds.owner[c])
        held = replay(ds, args.data, int(c), types)
        counts[bool(ds.labels[c]), held] += 1
        print(f"{ds.instance[i]:>22} {ds.scene[i]:>8}  label {'+' if ds.labels[c] else '-'}  "
              f"statics {ds.forces[c]:6.2f} N  label threshold {ds.label_force[i]:6.2f} N  "
              f"episode {'holds' if held else 'fails'}")
    n = len(picks)
    agree = counts[True, True] + counts[False, False]
    print(f"\n{n} pinches in {time.perf_counter() - t0:.0f} s: label+/episode holds "
          f"{counts[True, True]}, label+/fails {counts[True, False]}, label-/holds "
          f"{counts[False, True]}, label-/fails {counts[False, False]}; agreement {agree}/{n} "
          f"= {100 * agree / n:.0f} %")


if __name__ == "__main__":
    main()
