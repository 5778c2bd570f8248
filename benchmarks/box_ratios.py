"""The box figures of docs/perception.md: how much of an item's true box the paper's single-view
box holds, on a sphere where the truth is exact.

A 70 mm sphere (2562 vertices) is placed at several points of the table, each seen by the three
cameras without depth noise; for each placement the script prints the primary view's oriented
box (``obb``, the paper's) and the fused gravity-aligned box over the sphere's true box (d^3),
and the sphere's volume over each box (the share a correction factor must infer: pi/6 = 0.524
for a perfect box). Per category figures over the generated produce come from
``bench perception`` (its "box/true box" column).

    python benchmarks/box_ratios.py
"""

from __future__ import annotations

import math
import statistics
import tempfile
from pathlib import Path

import numpy as np
import trimesh

from dfgrasp.perception import perceive
from dfgrasp.produce.catalog import catalog, label
from dfgrasp.produce.importer import import_mesh
from dfgrasp.sim.camera import Cameras
from dfgrasp.sim.observe import observe
from dfgrasp.sim.scene import Placement, Scene

DIAMETER_M = 0.070
PLACEMENTS = ((0.0, 0.0), (-0.01, 0.005), (0.03, 0.0), (0.0, 0.03), (-0.03, -0.02), (0.02, -0.03))


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "sphere.stl"
        trimesh.creation.icosphere(subdivisions=4, radius=DIAMETER_M / 2).export(path)
        sphere = import_mesh(path, "apple", name="sphere", root=Path(tmp), units="m")
        true_box = DIAMETER_M**3
        labels = tuple(label(n) for n in catalog())
        ratios = {"obb": [], "gravity-box-fused": []}
        print(f"{DIAMETER_M * 1000:.0f} mm sphere; box / true box and volume / box per placement:")
        for xy in PLACEMENTS:
            scene = Scene("tabletop", [Placement(sphere, xy, 0.0)])
            scene.settle()
            with Cameras(scene) as cams:
                obs = observe(scene, cams, labels, depth_noise=None, rng=np.random.default_rng(0))
            p = perceive(obs, estimators=tuple(ratios))
            cells = []
            for name in ratios:
                box = p.volume(name).box.volume_m3
                ratios[name].append(box / true_box)
                cells.append(f"{name} {box / true_box:.3f} (volume/box {sphere.volume_m3 / box:.3f})")
            print(f"  at ({xy[0]:+.2f}, {xy[1]:+.2f}) m: " + ", ".join(cells))
        for name, values in ratios.items():
            print(f"{name}: box / true box {min(values):.3f} to {max(values):.3f}, "
                  f"median {statistics.median(values):.3f}")
        print(f"a perfect box holds pi/6 = {math.pi / 6:.3f} of it in sphere volume")


if __name__ == "__main__":
    main()
