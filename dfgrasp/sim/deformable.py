"""Deformable produce: the target item as a MuJoCo flex whose stiffness is its flesh's modulus.

For item ``i`` a deformable scene holds, instead of one free rigid body:

- ``item{i}_rest``: a static body at the placement pose, the parent of the flex. MuJoCo requires
  an unpinned flex's parent to have no joints; the flex nodes carry all the motion.
- ``item{i}_flex``: the instance's watertight body mesh filled with tetrahedra (``tetrahedra``:
  fanned from an interior point where the body is star-shaped, TetGen's otherwise, as for a
  mushroom's cap over its gills) as a volumetric flex with trilinear dofs on a background grid of cells. Its total mass
  is the instance's mass, lumped onto the grid nodes over the mesh volume (MuJoCo's finite cell
  method); its contact recipe is the rigid produce's (``scene.produce_contact``) with a harder
  impedance.
- ``item{i}``: a mocap body with the instance's coloured visual meshes and no collision, moved to
  the flex's best rigid fit, so that cameras and segmentation see what a rigid scene shows.

The flex is hidden from rendering (group 3, like collision geoms). Scenes with a flex run the
``discrete`` integrator without noslip: MuJoCo 4 integrates flex elasticity only there.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import mujoco
import numpy as np
import pymeshfix
import trimesh

from dfgrasp.errors import SimulationError
from dfgrasp.produce import elastic
from dfgrasp.sim import names
from dfgrasp.types import ProduceInstance

# Cells of the interpolation grid along the item's longest extent (the other axes get cells of
# about the same size), against the converged model (benchmarks/deformable_accuracy.py,
# docs/damage_model.md). Mean indentation errors at the crush force with 5 cells: 22%
# (strawberry), 13% (tomato), 18% (box); with 3: 45%, 38%, 25%. 5 is the cheapest near the 20%
# mark; the only finer grid is the converged one. A tomato episode takes 16.7 s at 186 steps/s
# (rigid: 0.11 s; 3 cells: 5.4 s; 7 cells: 50 s).
RESOLUTION = 5
CONVERGED_RESOLUTION = 7  # the finest grid that runs: at 7 the mushroom probe is ill-conditioned
# Rayleigh damping (seconds). An item's first squeeze mode is near 250 Hz (sqrt(E / rho) over
# twice its width: 226 Hz for a tomato, 250 Hz for a strawberry), which 1 ms damps at a ratio of
# about 0.75; the pads' 0.3 s force ramp is a hundred times slower and meets no damping to speak of.
DAMPING_S = 1e-3
# Contact impedance of the flex against pads and table, near hard. MuJoCo scales a soft contact's
# stiffness with the effective mass at the contact, here the light grid nodes: with the rigid
# recipe's solimp the pads sink 4.0 mm into a blueberry flex at its crush force (the flex itself
# indents 0.36 mm), 1.0 and 1.1 mm into a strawberry and a tomato; with this, 0.58, 0.08 and
# 0.17 mm, and the blueberry indents 0.69 mm.
FLEX_SOLIMP = (0.999, 0.9999, 0.001, 0.5, 2.0)
FLEX_GROUP = 3  # hidden like the collision geoms; the mocap body shows the visual meshes
# Grid nodes lighter than this share of the heaviest carry no weight of their own (theirs is
# spread over the others, the total unchanged; `balance_weight`). The finite cell method lumps
# mass by the material in a node's cells, and a node of a barely filled cell keeps its mass
# longer than its stiffness as the fill shrinks, so its own weight sagged it away from the body
# and the flex ran away on the table: generated strawberry-001 and -002, avocado-001, button
# mushroom-002, the shiitake probe (benchmarks/deformable_accuracy.py --parts stability). At 0.1%
# and 0.3% strawberry-001 still does; 1% settles all five.
WEIGHTLESS_NODE_SHARE = 0.01
MIN_TET_SHARE = 1e-3  # a fan tetrahedron thinner than this share of the mean one is degenerate


def rest_body(index: int) -> str:
    return f"{names.item_body(index)}_rest"


def flex_name(index: int) -> str:
    return f"{names.item_body(index)}_flex"


def supported_types() -> tuple[str, ...]:
    """Types with a flex variant: those with an elastic modulus. Suites run these."""
    return elastic.deformable_types()


def supports(produce: str) -> bool:
    return produce in supported_types()


def check_supported(instance: ProduceInstance) -> None:
    """The type needs an elastic modulus; the body mesh is checked by `tetrahedralise`."""
    if instance.produce not in elastic.deformable_types():
        raise SimulationError(
            f"{instance.name}: produce type {instance.produce!r} has no elastic modulus, so no "
            f"deformable variant; types with one: {', '.join(supported_types())}"
        )


def cell_counts(dims_m: tuple[float, float, float], resolution: int) -> list[int]:
    """Odd cells per axis: ``resolution`` along the longest extent, cells of similar size elsewhere.

    Odd counts put the middle of every axis inside a cell, so the reference pinch (through the
    middle) meets the grid the same way at every resolution; with even counts it meets a node,
    which takes the whole pad load and indents the surface up to twice as far.
    """
    if resolution < 1 or resolution % 2 == 0:
        raise SimulationError(f"flex resolution must be an odd number of cells, got {resolution}")
    longest = max(dims_m)
    return [max(1, 2 * int(round((resolution * d / longest - 1) / 2)) + 1) for d in dims_m]


def fan_origin(mesh: trimesh.Trimesh, com_m: np.ndarray, candidates: int = 7
               ) -> np.ndarray | None:
    """An interior point from which every face is seen from inside, or None if none is found.

    From such a point (the mesh is star-shaped about it) the surface triangles joined to it fill
    the body with one tetrahedron per face, the fewest possible; from a point that sees a face
    from outside, that tetrahedron would be inverted. The centre of mass works for convex
    produce; otherwise the candidates are grid points of the bounding box, nearest it first.
    """
    tri = mesh.triangles  # (F, 3, 3), wound outwards
    lo, hi = mesh.bounds
    axes = [np.linspace(lo[k], hi[k], candidates + 2)[1:-1] for k in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    grid = grid[np.argsort(np.linalg.norm(grid - com_m, axis=1))]
    for origin in np.vstack([com_m, grid]):
        rel = tri - origin
        six_vol = np.einsum("fi,fi->f", rel[:, 0], np.cross(rel[:, 1], rel[:, 2]))
        if six_vol.min() > MIN_TET_SHARE * six_vol.mean():
            return origin
    return None


def tetrahedra(mesh: trimesh.Trimesh, com_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and tetrahedra filling the closed body ``mesh``: fanned from an interior point
    where the body is star-shaped about one (5120 tetrahedra for a generated body), else
    TetGen's (a mushroom's cap over its gills; about 1.6 per face, and a step costs about as
    much more)."""
    origin = fan_origin(mesh, com_m)
    if origin is None:
        return tetrahedralise(mesh)
    fan = np.column_stack([np.full(len(mesh.faces), len(mesh.vertices)), mesh.faces])
    return np.vstack([mesh.vertices, origin]), fan


def repaired(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """``mesh`` with its self-intersections removed by MeshFix (the generated button and
    shiitake caps touch themselves where they meet the stipe), for TetGen to fill."""
    fix = pymeshfix.MeshFix(np.asarray(mesh.vertices), np.asarray(mesh.faces))
    fix.repair()
    return trimesh.Trimesh(fix.points, fix.faces, process=False)


def tetrahedralise(mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
    """Nodes (P, 3) and positively oriented tetrahedra (T, 4) filling the closed ``mesh``;
    a surface that TetGen finds intersecting itself is repaired (``repaired``) and tried once
    more.

    Raises SimulationError with TetGen's reason when the surface cannot be filled.
    """
    try:
        return _fill(mesh)
    except SimulationError as exc:
        if "self-intersect" not in str(exc):
            raise
    return _fill(repaired(mesh))


def _fill(mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
    # TetGen aborts its process on some bad input (a surface through itself): it runs in a
    # child interpreter (`tetgen_fill`), whose end becomes the error.
    with tempfile.TemporaryDirectory(prefix="dfgrasp-tetgen-") as tmp:
        surface, filled = Path(tmp) / "surface.npz", Path(tmp) / "filled.npz"
        np.savez(surface, vertices=np.asarray(mesh.vertices), faces=np.asarray(mesh.faces))
        env = dict(os.environ)
        package_root = str(Path(__file__).resolve().parents[2])  # the child imports this package
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [package_root, env.get("PYTHONPATH")]))
        done = subprocess.run([sys.executable, "-m", "dfgrasp.sim.tetgen_fill", str(surface),
                               str(filled)], env=env, capture_output=True, text=True)
        if done.returncode < 0:  # killed by a signal: TetGen's abort
            raise SimulationError("TetGen aborted on the body mesh (does its surface intersect "
                                  "itself?)")
        if done.returncode != 0 or not filled.exists():  # the child itself failed
            last = (done.stderr.strip().splitlines() or ["no output"])[-1]
            raise SimulationError(f"the TetGen child process failed: {last}")
        with np.load(filled) as out:
            if "error" in out:
                raise SimulationError(
                    f"TetGen cannot tetrahedralise the body mesh: {out['error']}")
            nodes, tets = out["nodes"], out["tets"]
    if len(tets) == 0:
        raise SimulationError("TetGen cannot tetrahedralise the body mesh: no tetrahedra")
    corner = nodes[tets]
    six_vol = np.einsum("ti,ti->t", corner[:, 1] - corner[:, 0],
                        np.cross(corner[:, 2] - corner[:, 0], corner[:, 3] - corner[:, 0]))
    tets = np.where((six_vol < 0)[:, None], tets[:, [0, 2, 1, 3]], tets)  # all positive
    volume = float(np.abs(six_vol).sum() / 6)
    if not np.isclose(volume, mesh.volume, rtol=1e-6):
        raise SimulationError(f"TetGen's tetrahedra fill {volume:.3e} m^3 of the body's "
                              f"{mesh.volume:.3e} m^3")
    return np.asarray(nodes, dtype=float), np.asarray(tets, dtype=int)


def write_gmsh(path: Path, nodes: np.ndarray, tets: np.ndarray) -> None:
    """Tetrahedra as a Gmsh 2.2 ASCII file, the volumetric format MuJoCo's flex reads."""
    lines = ["$MeshFormat", "2.2 0 8", "$EndMeshFormat", "$Nodes", str(len(nodes))]
    lines += [f"{i} {x:.10g} {y:.10g} {z:.10g}" for i, (x, y, z) in enumerate(nodes, start=1)]
    lines += ["$EndNodes", "$Elements", str(len(tets))]
    lines += [f"{i} 4 2 0 1 {a} {b} {c} {d}" for i, (a, b, c, d) in enumerate(tets + 1, start=1)]
    lines += ["$EndElements", ""]
    path.write_text("\n".join(lines))


def configure_options(spec: mujoco.MjSpec) -> None:
    """Physics options a flex needs in MuJoCo 4; the rest of the recipe stays as for rigid items."""
    # Flex elasticity is integrated only by the discrete integrator, which rejects noslip with
    # flexes; the elliptic cone and impratio keep the pads from creeping without it.
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_DISCRETE
    spec.option.noslip_iterations = 0


def add_flex_item(spec: mujoco.MjSpec, index: int, pos_m: list[float], quat_wxyz: list[float],
                  instance: ProduceInstance, resolution: int) -> mujoco.MjsFlex:
    """Add the rest body and the flex of item ``index``; returns the flex for its contact settings.

    The caller adds the mocap body with the visual meshes (named ``names.item_body(index)``).
    """
    check_supported(instance)
    mesh = trimesh.load(instance.body_mesh, force="mesh", process=False)
    if not mesh.is_watertight or mesh.volume <= 0:
        raise SimulationError(f"{instance.body_mesh} is not a closed, outward-wound solid")
    try:
        nodes, tets = tetrahedra(mesh, np.asarray(instance.mass.com_m, dtype=float))
    except SimulationError as exc:
        raise SimulationError(f"{instance.name}: {exc}") from None
    parent = spec.worldbody.add_body(name=rest_body(index), pos=pos_m, quat=quat_wxyz)
    with tempfile.TemporaryDirectory(prefix="dfgrasp-flex-") as tmp:
        path = Path(tmp) / "body.msh"  # MuJoCo reads it here, while the flex is made
        write_gmsh(path, nodes, tets)
        flex = parent.make_flex(
            flex_name(index), type="gmsh", dim=3, dof="trilinear",
            cellcount=cell_counts(instance.dims_m, resolution), mass=instance.mass_kg,
            file=str(path), radius=0.0,
        )
    flex.young = elastic.young_modulus_pa(instance)
    flex.poisson = elastic.elasticity(instance.produce).poisson
    flex.damping = DAMPING_S
    flex.group = FLEX_GROUP
    return flex


def balance_weight(model: mujoco.MjModel, node_bodies: np.ndarray,
                   share: float | None = None) -> None:
    """Spread the weight of the grid nodes lighter than ``share`` of the heaviest (default
    `WEIGHTLESS_NODE_SHARE`; 0 gives every node its own weight) over the others by gravity
    compensation: +1 on the light ones, minus their share of the mass on the rest, so the flex
    weighs what the instance does and every node keeps its inertia."""
    share = WEIGHTLESS_NODE_SHARE if share is None else share
    if model.ngravcomp == 0:  # MuJoCo applies body_gravcomp only to a model compiled with some
        raise SimulationError("the scene has no gravity-compensated body, so the flex's "
                              "light nodes cannot be made weightless")
    mass = model.body_mass[node_bodies]
    light = mass < share * mass.max()
    model.body_gravcomp[node_bodies[light]] = 1.0
    model.body_gravcomp[node_bodies[~light]] = -mass[light].sum() / mass[~light].sum()
