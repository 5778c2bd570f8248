"""Convex collision parts for non-convex produce (coacd), computed once and stored with the instance.

MuJoCo collides a mesh geom through its convex hull, which bridges a banana's curve or a
pepper's lobes exactly where pads touch; a convex decomposition restores those surfaces.

coacd decides *where to cut* on a decimated copy (about 1k vertices: 3-10x faster than on the
5-8k-vertex body, which matters on a 2-core machine); each part is then the hull of the
full-resolution body vertices it covers, so the faceting a pad meets is the body's own and not
the decimated copy's. coacd is seeded, so the parts are deterministic.
"""

from __future__ import annotations

import numpy as np
import trimesh

from dfgrasp.produce.objio import round_points

# threshold 0.05 (coacd's concavity measure): banana 3 parts, broccoli 16 (the cap), figures and
# times in docs/physics_recipe.md; the cap bounds simulation cost for scans with many concavities
COACD_PARAMS = {"threshold": 0.05, "max_convex_hull": 16, "preprocess_mode": "auto", "mcts_iterations": 60}
COARSE_VERTICES = 800


def _coarse(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """A decimated watertight copy for coacd, or the mesh itself if decimation would open it."""
    import fast_simplification

    if len(mesh.vertices) <= 1.5 * COARSE_VERTICES:
        return mesh
    verts, faces = fast_simplification.simplify(
        mesh.vertices, mesh.faces, target_reduction=1 - COARSE_VERTICES / len(mesh.vertices)
    )
    coarse = trimesh.Trimesh(verts, faces, process=False)
    return coarse if coarse.is_watertight and coarse.volume > 0 else mesh


def _outside(points: np.ndarray, hull: trimesh.Trimesh) -> np.ndarray:
    """Distance of each point outside a convex hull (0 or negative inside), from its face planes."""
    offsets = np.einsum("ij,ij->i", hull.face_normals, hull.triangles[:, 0])
    return (points @ hull.face_normals.T - offsets).max(axis=1)


def convex_parts(mesh: trimesh.Trimesh, seed: int) -> list[trimesh.Trimesh]:
    """Convex parts covering ``mesh``, vertices on the written precision grid, largest first."""
    import coacd  # heavy native module: imported only when a decomposition is needed

    coacd.set_log_level("error")
    coarse = _coarse(mesh)
    cut = coacd.run_coacd(coacd.Mesh(coarse.vertices, coarse.faces), seed=seed, **COACD_PARAMS)
    verts = round_points(mesh.vertices)
    if len(cut) == 1:
        groups = [verts]
    else:
        # each body vertex joins the part it is deepest in, and every part it lies within one edge
        # length of, so that neighbouring parts overlap across the cut instead of leaving a gap
        reach = 1.5 * float(np.median(mesh.edges_unique_length))
        outside = np.column_stack([_outside(verts, trimesh.convex.convex_hull(v)) for v, _ in cut])
        member = (outside <= reach) | (outside == outside.min(axis=1, keepdims=True))
        groups = [verts[member[:, k]] for k in range(len(cut)) if member[:, k].sum() >= 4]
    hulls = [trimesh.convex.convex_hull(g) for g in groups]
    hulls = [trimesh.Trimesh(h.vertices, h.faces, process=False) for h in hulls]
    order = np.argsort([-h.volume for h in hulls], kind="stable")
    return [hulls[i] for i in order]
