"""The contact recipe's figures (docs/physics_recipe.md): holding force against Coulomb, faceting,
the guarded close against a step command, and the convex decomposition's cost.

- ``recipe``: F_min / (m g / 2 mu) for generated instances under the benchmark's physics
  (dfgrasp/mjcf/scenes/tabletop.xml and the gripper's pads);
- ``faceting``: the same ratio for an apple-sized sphere at 162, 642, 2562 and 10242 vertices;
- ``close``: the peak closing force over the command, guarded close (the default: 0.3 x the
  command until contact, then a 0.3 s ramp) against a step (the full command at once);
- ``coacd``: parts and seconds of the collision decomposition of a banana and a broccoli.

    python benchmarks/physics_recipe.py [--parts recipe,faceting,close,coacd]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import tempfile
import time
from pathlib import Path

import trimesh

from dfgrasp.produce.decompose import COACD_PARAMS, convex_parts
from dfgrasp.produce.generate import generate_instance
from dfgrasp.produce.importer import import_mesh
from dfgrasp.produce.objio import read_obj
from dfgrasp.env import hold
from dfgrasp.env.reference import find_reference_force, reference_pose
from dfgrasp.sim.scene import Placement, Scene
from dfgrasp.types import ExecutionConfig

RECIPE_TYPES = ("strawberry", "cherry-tomato", "apple", "tomato", "orange", "lemon", "banana",
                "cucumber", "bell-pepper", "button-mushroom")
SPHERE_RADIUS_M = 0.038  # an apple's size
COACD_TYPES = ("banana", "broccoli")  # types whose generated body is decomposed by coacd
CLOSE_CASES = (("strawberry", 0.2), ("strawberry", 2.0), ("apple", 2.5), ("apple", 10.0))


def recipe(root: Path) -> None:
    print("F_min / Coulomb (m g / 2 mu), seed 0 of each type:")
    ratios = []
    for name in RECIPE_TYPES:
        ref = find_reference_force(generate_instance(name, 0, root))
        ratios.append(ref.ratio)
        print(f"  {name:16s} F_min {ref.force_n:6.3f} N  Coulomb {ref.coulomb_n:6.3f} N  "
              f"ratio {ref.ratio:.3f}")
    near = sum(abs(r - 1) <= 0.03 for r in ratios)
    print(f"  median {statistics.median(ratios):.3f}, {near} of {len(ratios)} within 3%, "
          f"range {min(ratios):.3f} to {max(ratios):.3f}")


def faceting(root: Path) -> None:
    print("F_min / Coulomb of an apple-sized sphere (r 38 mm) by vertex count:")
    for subdivisions in (2, 3, 4, 5):
        sphere = trimesh.creation.icosphere(subdivisions=subdivisions, radius=SPHERE_RADIUS_M)
        path = root / f"sphere-{subdivisions}.stl"
        sphere.export(path)
        inst = import_mesh(path, "apple", name=f"sphere-{subdivisions}", root=root, units="m")
        ref = find_reference_force(inst)
        print(f"  {len(sphere.vertices):6d} vertices  ratio {ref.ratio:.3f}")


def close(root: Path) -> None:
    print("peak closing force / command: guarded close against a step command:")
    cfg = ExecutionConfig(release=False, lift_m=0.0, shake_cycles=0)
    step = dataclasses.replace(cfg, close_force_fraction=1.0, ramp_s=cfg.timestep_s)
    for name, force in CLOSE_CASES:
        inst = generate_instance(name, 0, root)
        peaks = []
        for config in (cfg, step):
            scene = Scene("tabletop", [Placement(inst, (0.0, 0.0), 0.0)])
            scene.settle()
            trace = hold(scene, reference_pose(scene), force, config)
            peaks.append(trace.peak_force_closing_n / force)
        print(f"  {name:10s} {force:5.1f} N  guarded {peaks[0]:.3f}  step {peaks[1]:.3f}")


def coacd(root: Path) -> None:
    print(f"coacd {COACD_PARAMS}:")
    for name in COACD_TYPES:
        body = read_obj(generate_instance(name, 0, root).body_mesh)
        wall, cpu = time.perf_counter(), time.process_time()
        parts = convex_parts(body, seed=0)
        print(f"  {name:16s} {len(parts)} parts in {time.perf_counter() - wall:.1f} s "
              f"({time.process_time() - cpu:.1f} s of CPU)")


PARTS = {"recipe": recipe, "faceting": faceting, "close": close, "coacd": coacd}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", default=",".join(PARTS))
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for part in args.parts.split(","):
            PARTS[part](Path(tmp))


if __name__ == "__main__":
    main()
