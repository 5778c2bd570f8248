"""Learned grasp inference time per 300 x 300 depth crop on one core (target: 20 ms).

Times the whole stage: the height above the table, OpenCV inpainting and resizing, the GG-CNN forward pass (the packaged
checkpoint, one torch thread) and the smoothing and argmax. The crops are a grasp dataset's
D435-noised depth crops (``--data``, the first ``--repeats``) or, without one, a synthetic crop
with D435-like holes. The same pipeline is timed with GG-CNN's published widths (the last
transposed convolution at 32 channels, untrained: the cost does not depend on the weights) for
the ratio. Prints the median wall time and the median process CPU time per crop: on a loaded
machine the wall time includes waiting for the core, the CPU time does not.

    python benchmarks/grasp_inference.py --repeats 50 --data data/grasp2
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from dfgrasp.errors import DfgraspError
from dfgrasp.learned.grasp_data import load_grasp_dataset
from dfgrasp.learned.grasp_net import build_ggcnn, load
from dfgrasp.learned.grasp_crop import CROP_PX, CropView, best_rect, preprocess, run_net

TARGET_MS = 20.0


def synthetic_crop() -> tuple[np.ndarray, np.ndarray, CropView]:
    """A disk 5 cm above the table under a camera 0.55 m above it looking straight down."""
    rng = np.random.default_rng(0)
    yy, xx = np.mgrid[:CROP_PX, :CROP_PX]
    crop = np.full((CROP_PX, CROP_PX), 0.55, np.float32)
    disk = (xx - 150) ** 2 + (yy - 150) ** 2 < 40 ** 2
    crop[disk] = 0.50
    crop[rng.random(crop.shape) < 0.01] = 0.0  # holes
    pose = np.eye(4)
    pose[:3, :3] = np.diag([1.0, -1.0, -1.0])
    pose[2, 3] = 0.55
    return crop, disk, CropView(0, 0, (625.0, 625.0, 150.0, 150.0), pose, 0.0)


def time_stage(model, crops: list[tuple[np.ndarray, np.ndarray, CropView]]) -> tuple[float, float]:
    """Median (wall, CPU) milliseconds per crop, after three warm-up crops."""
    wall, cpu = [], []
    for depth, mask, view in crops[:3] + crops:
        w, c = time.perf_counter(), time.process_time()
        best_rect(run_net(model, preprocess(depth, view)), mask, 20.0)
        wall.append(time.perf_counter() - w)
        cpu.append(time.process_time() - c)
    return 1000 * float(np.median(wall[3:])), 1000 * float(np.median(cpu[3:]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=50)
    ap.add_argument("--data", type=Path, help="a grasp dataset whose crops to time")
    args = ap.parse_args()
    torch.set_num_threads(1)
    model, payload = load()
    if args.data is None:
        crops = [synthetic_crop()] * args.repeats
        what = "synthetic crop"
    else:
        ds = load_grasp_dataset(args.data)
        crops = [(ds.depth[i], ds.mask[i], ds.view(i)) for i in range(min(args.repeats, len(ds)))]
        holes = np.mean([(d <= 0).mean() for d, _, _ in crops])
        what = f"{len(crops)} crops of {args.data} ({100 * holes:.1f} % holes)"
    published = build_ggcnn(replace(payload["cfg"], head_width=32)).eval()
    wall_ms, cpu_ms = time_stage(model, crops)
    base_wall, base_cpu = time_stage(published, crops)
    print(f"per 300x300 crop, one thread, {what}:")
    print(f"  shipped net (head width {payload['cfg'].head_width}): wall {wall_ms:.1f} ms, "
          f"CPU {cpu_ms:.1f} ms (CPU/target {cpu_ms / TARGET_MS:.2f}, "
          f"wall/target {wall_ms / TARGET_MS:.2f}; target {TARGET_MS:.0f} ms)")
    print(f"  GG-CNN widths (head width 32): wall {base_wall:.1f} ms, CPU {base_cpu:.1f} ms "
          f"(shipped/published CPU {cpu_ms / base_cpu:.2f})")


if __name__ == "__main__":
    try:
        main()
    except DfgraspError as exc:
        sys.exit(f"grasp_inference: error: {exc}")
