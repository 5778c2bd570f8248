"""The learned volume estimators on imported instances: meshes that the generator did not make.

No real scan ships with the repository, so this script makes stand-ins: for each of a few
types it writes a mesh that is NOT from ``dfgrasp.produce.shapes`` (an ellipsoid, an egg or a
capsule of the type's catalog size, +-10% per axis, in millimetres, with 0.3 mm of vertex
noise along the normals like a structured-light scan), imports them through the CLI's
``bench assets import DIR --manifest`` route (repair, units, decimation, CoACD, F_min) into a
temporary store, and scores every registered volume estimator on them with the perception
report (D435 depth noise on, as in the dataset). These are synthetic meshes, not real scans:
the figure measures how the estimators do on shapes outside the training generator's families,
not on real produce.

    python benchmarks/learned_volume_imported.py [--per-type 2] [--keep DIR]
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import trimesh

# (type, shape): shapes simple enough to write without the generator
SCANS = (("apple", "ellipsoid"), ("orange", "ellipsoid"), ("tomato", "ellipsoid"),
         ("lemon", "ellipsoid"), ("kiwi-fruit", "ellipsoid"), ("avocado", "egg"),
         ("cucumber", "capsule"), ("baby-cabbage", "ellipsoid"), ("grape", "ellipsoid"),
         ("king-oyster-mushroom", "capsule"))
NOISE_MM = 0.3


def stand_in(shape: str, dims_mm: np.ndarray, rng: np.random.Generator) -> trimesh.Trimesh:
    """A closed mesh of ``shape`` with extents ``dims_mm`` (L, W, H), vertex noise added."""
    if shape == "capsule":
        radius = dims_mm[1:].mean() / 2
        mesh = trimesh.creation.capsule(height=dims_mm[0] - 2 * radius, radius=radius, count=[48, 48])
        mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    else:
        mesh = trimesh.creation.icosphere(subdivisions=4)
        if shape == "egg":  # one end fuller than the other
            v = mesh.vertices.copy()
            v[:, 0] *= np.where(v[:, 0] > 0, 1.15, 0.85)
            mesh = trimesh.Trimesh(v, mesh.faces)
    mesh.apply_scale(dims_mm / mesh.extents)
    normals = mesh.vertex_normals
    v = mesh.vertices + normals * rng.normal(0, NOISE_MM, size=(len(mesh.vertices), 1))
    return trimesh.Trimesh(v, mesh.faces)


def write_scans(folder: Path, per_type: int, seed: int = 0) -> Path:
    from dfgrasp.produce.catalog import produce_type

    rng = np.random.default_rng(seed)
    manifest = folder / "scans.csv"
    with manifest.open("w", newline="") as f:
        out = csv.writer(f)
        out.writerow(["file", "type", "mass_g", "name"])
        for type_name, shape in SCANS:
            nominal = 1000 * np.asarray(produce_type(type_name).dims_m)
            for k in range(per_type):
                dims = nominal * rng.uniform(0.9, 1.1, size=3)
                dims[1:] = np.sort(dims[1:])[::-1]
                name = f"standin-{type_name}-{k}"
                stand_in(shape, dims, rng).export(folder / f"{name}.ply")
                out.writerow([f"{name}.ply", type_name, "", name])
    return manifest


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--per-type", type=int, default=2, help="stand-in meshes per type")
    ap.add_argument("--keep", type=Path, help="keep the store and report here (default: a temp folder)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = args.keep or Path(tmp)
        scans, store = root / "scans", root / "store"
        scans.mkdir(parents=True, exist_ok=True)
        os.environ["DFGRASP_ASSETS_DIR"] = str(store)
        from dfgrasp.bench.perception_report import perception_report
        from dfgrasp.cli import main as bench
        from dfgrasp.produce import store as instances
        from dfgrasp.sim.depth_noise import D435

        manifest = write_scans(scans, args.per_type)
        if bench(["assets", "import", str(scans), "--manifest", str(manifest)]) not in (0, 1):
            return 2
        imported = [instances.load_instance(d) for d in instances.list_instances(store)]
        report = perception_report(imported, root / "report", depth_noise=D435)
        print(f"\n{len(imported)} imported stand-in meshes (synthetic, not real scans), "
              f"D435 noise on:\n")
        print(report.markdown())
    return 0


if __name__ == "__main__":
    sys.exit(main())
