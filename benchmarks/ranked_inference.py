"""The ``ranked`` grasp planner's time per observation on one core (target: 20 ms to rank).

Replays ``--observations`` observations spread evenly over a ranked dataset (`bench dataset ranked`:
each scene settled, rendered with the D435 noise and perceived, as the builder did) and times,
per observation, with the packaged checkpoint on one torch thread: the geometric planner
(``plan_grasp`` over the fused cloud), the candidate grid (``sample_candidates``, which runs the
geometric planner for candidate 0), the candidates' features (aligned height images and numbers)
and the network's forward pass over them and the pick, and the whole planner. Prints the median
process CPU time (and wall time: on a loaded machine it includes waiting for the core); numpy's
BLAS is held to one thread as torch is (else the geometric planner's matrix products take two).

    python benchmarks/ranked_inference.py --data data/ranked1 --observations 20
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"  # one thread for numpy's BLAS too, set before numpy loads

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

from dfgrasp.errors import DfgraspError
from dfgrasp.learned.grasp_data import observed_scene
from dfgrasp.learned.ranked_candidates import cloud_frame, features, sample_candidates
from dfgrasp.learned.ranked_data import META_FILE, load_ranked_dataset, perceived_input
from dfgrasp.learned.ranked_net import choose, load, probabilities
from dfgrasp.learned.ranked_planner import plan_ranked
from dfgrasp.perception.grasp import plan_grasp
from dfgrasp.readers import read_json

TARGET_MS = 20.0


def timed(fn, repeats: int = 5) -> tuple[float, float, object]:
    """Median (wall, CPU) ms of ``fn()`` over ``repeats`` calls after one warm-up, and its value."""
    value = fn()
    wall, cpu = [], []
    for _ in range(repeats):
        w, c = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - w)
        cpu.append(time.process_time() - c)
    return 1000 * float(np.median(wall)), 1000 * float(np.median(cpu)), value


def stages(g, model, margin: float) -> dict[str, tuple[float, float]]:
    f = cloud_frame(g)
    out = {"geometric planner": timed(lambda: plan_grasp(g.points_m, g.table_z_m, g.gripper,
                                                         g.frame, g.clearance_m))[:2]}
    w, c, pinches = timed(lambda: sample_candidates(g, cloud_frame(g)))
    out["frame + candidates"] = (w, c)
    w, c, (img, num) = timed(lambda: features(g, f, pinches))
    out["features"] = (w, c)
    geo = np.array([p.geometric for p in pinches])
    out["network + pick"] = timed(lambda: choose(probabilities(model, img, num), geo, margin))[:2]
    out["features + network (ranking)"] = tuple(a + b for a, b in zip(out["features"],
                                                                      out["network + pick"]))
    out["whole ranked planner"] = timed(lambda: plan_ranked(g))[:2]
    out["candidates"] = (len(pinches), len(pinches))
    out["cloud points"] = (len(g.points_m), len(g.points_m))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, required=True, help="a ranked dataset to replay")
    ap.add_argument("--observations", type=int, default=20)
    args = ap.parse_args()
    torch.set_num_threads(1)
    model, payload = load()
    ds = load_ranked_dataset(args.data)
    spec = read_json(args.data / META_FILE, "ranked dataset file", keys=("spec",))["spec"]
    rows, kinds = [], []
    n = len(ds["seed"])
    for i in np.unique(np.linspace(0, n - 1, min(args.observations, n)).astype(int)):
        _, obs, _ = observed_scene(str(ds["produce"][i]), int(ds["seed"][i]), str(ds["scene"][i]),
                                   int(ds["placement"][i]), args.data / "instances",
                                   tuple(spec["types"]), spec)
        rows.append(stages(perceived_input(obs), model, payload["margin"]))
        kinds.append(f"{ds['produce'][i]} {ds['scene'][i]}")
    print(f"per observation, one thread, median over {len(rows)} observations of {args.data} "
          f"({', '.join(kinds)}):")
    for key in rows[0]:
        wall = np.median([r[key][0] for r in rows])
        cpu = np.median([r[key][1] for r in rows])
        if key in ("candidates", "cloud points"):
            print(f"  {key}: {cpu:.0f}")
        else:
            print(f"  {key}: CPU {cpu:.1f} ms, wall {wall:.1f} ms")
    rank = np.median([r["features + network (ranking)"][1] for r in rows])
    print(f"ranking CPU / target {rank / TARGET_MS:.2f} (target {TARGET_MS:.0f} ms)")


if __name__ == "__main__":
    try:
        main()
    except DfgraspError as exc:
        sys.exit(f"ranked_inference: error: {exc}")
