"""Learned grasp inference time per 300 x 300 depth crop on one core (target: 20 ms).

Times the whole stage on a synthetic crop with D435-like holes: OpenCV inpainting and
resizing, the GG-CNN forward pass (the packaged checkpoint, one torch thread) and the
smoothing and argmax. Prints the median wall time and the median process CPU time per crop:
on a loaded machine the wall time includes waiting for the core, the CPU time does not.

    python benchmarks/grasp_inference.py --repeats 50
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from dfgrasp.learned.grasp_data import CROP_PX
from dfgrasp.learned.grasp_net import load
from dfgrasp.perception.grasp_learned import best_rect, preprocess, run_net

TARGET_MS = 20.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=50)
    args = ap.parse_args()
    torch.set_num_threads(1)
    model, _ = load()
    rng = np.random.default_rng(0)
    yy, xx = np.mgrid[:CROP_PX, :CROP_PX]
    crop = np.full((CROP_PX, CROP_PX), 0.55, np.float32)
    disk = (xx - 150) ** 2 + (yy - 150) ** 2 < 40 ** 2
    crop[disk] = 0.50
    crop[rng.random(crop.shape) < 0.01] = 0.0  # holes
    wall, cpu = [], []
    for _ in range(args.repeats + 3):
        w, c = time.perf_counter(), time.process_time()
        best_rect(run_net(model, preprocess(crop)), disk, 20.0)
        wall.append(time.perf_counter() - w)
        cpu.append(time.process_time() - c)
    wall_ms, cpu_ms = 1000 * np.median(wall[3:]), 1000 * np.median(cpu[3:])
    print(f"per 300x300 crop, one thread: wall {wall_ms:.1f} ms, CPU {cpu_ms:.1f} ms "
          f"(target {TARGET_MS:.0f} ms: CPU/target {cpu_ms / TARGET_MS:.2f}, "
          f"wall/target {wall_ms / TARGET_MS:.2f})")


if __name__ == "__main__":
    main()
