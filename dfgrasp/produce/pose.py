"""The mesh-frame convention: resting pose on a table, lowest point z = 0, x along the long axis
of the footprint, centred in x/y on the bounding-box centre.

With face normal n pointing down, a rigid body's centre of mass sits at the height of its hull's
support function h(n) = max over vertices of (v - com) . n; the rests it can stay in are the
local minima of h. On a finely faceted near-round fruit nearly every hull face passes the
textbook test (the centre of mass above the face), most of them only because of the faceting,
and MuJoCo rolls straight out of those. So the rest is found by descending h over a grid of
directions about 3 degrees apart, coarser than the facets: generated produce starts from its
designed orientation (a banana designed on its side stays on its side, a prolate nectarine
designed upright rolls onto its side, as it would), an imported scan takes the global minimum
(its lowest-energy rest). The hull face that the body rests on there fixes the final tilt.
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

DOWN = np.array([0.0, 0.0, -1.0])
N_DIRECTIONS = 4000  # about 3.2 deg apart


def _directions() -> np.ndarray:
    """(N, 3) near-uniform unit vectors on a Fibonacci sphere."""
    k = np.arange(N_DIRECTIONS) + 0.5
    z = 1 - 2 * k / N_DIRECTIONS
    ang = np.pi * (3 - np.sqrt(5)) * k
    r = np.sqrt(1 - z**2)
    return np.column_stack([r * np.cos(ang), r * np.sin(ang), z])


def _rest_direction(points: np.ndarray, com: np.ndarray, start: np.ndarray | None) -> np.ndarray:
    """Downward direction of the rest reached by descending h from ``start`` (global minimum if None)."""
    dirs = _directions()
    height = ((points - com) @ dirs.T).max(axis=0)
    if start is None:
        return dirs[np.argmin(height)]
    _, neighbours = cKDTree(dirs).query(dirs, k=9)
    i = int(np.argmax(dirs @ start))
    while True:
        best = int(neighbours[i][np.argmin(height[neighbours[i]])])
        if height[best] >= height[i]:
            return dirs[i]
        i = best


def _resting_face(hull: trimesh.Trimesh, com: np.ndarray, near: np.ndarray) -> int:
    """The hull face nearest ``near`` that has the centre of mass above it: the face it rests on."""
    tri, normal = hull.triangles, hull.face_normals
    height = np.einsum("ij,ij->i", tri[:, 0] - com, normal)
    foot = com + height[:, None] * normal
    stable = np.flatnonzero(
        (trimesh.triangles.points_to_barycentric(tri, foot) >= -1e-9).all(axis=1) & (height > 0)
    )
    return int(stable[np.argmax(normal[stable] @ near)])  # a convex hull always has one


def _rotation_to_down(n: np.ndarray) -> np.ndarray:
    """The smallest rotation taking unit vector ``n`` onto -z (a half turn about x if n is +z)."""
    axis = np.cross(n, DOWN)
    s, c = np.linalg.norm(axis), float(np.dot(n, DOWN))
    unit = axis / s if s >= 1e-12 else np.array([1.0, 0.0, 0.0])
    return Rotation.from_rotvec(unit * np.arctan2(s, c)).as_matrix()


def _footprint_yaw(xy: np.ndarray) -> float:
    """Yaw that turns the footprint's long axis onto x, the smaller of the two turns that do.

    The long axis is the principal axis of the footprint's area, not of the vertices, so the
    vertex layout does not bias it: the hull polygon's second moments of area are those of a
    unit-height prism over it, whose in-plane inertia is least about that axis (trimesh's
    mass properties, in float64; OpenCV's moments work in float32, which turns the yaw by up
    to 1.4e-6 rad and moves vertices across the 1 um grid the meshes are written on). If the
    turned footprint's box is still wider in y (a near-round footprint), a quarter turn is
    added.
    """
    lifted = np.column_stack([np.vstack([xy, xy]), np.repeat([0.0, 1.0], len(xy))])
    inertia = trimesh.convex.convex_hull(lifted).moment_inertia[:2, :2]
    major = np.linalg.eigh(inertia)[1][:, 0]
    yaw = -np.arctan2(major[1], major[0])
    c, s = np.cos(yaw), np.sin(yaw)
    turned = xy @ np.array([[c, s], [-s, c]])
    if np.ptp(turned[:, 1]) > np.ptp(turned[:, 0]):
        yaw += np.pi / 2
    return float((yaw + np.pi / 2) % np.pi - np.pi / 2)


def rest_transform(
    body: trimesh.Trimesh, com: np.ndarray, set_down: np.ndarray | None
) -> tuple[np.ndarray, dict]:
    """4x4 transform into the mesh-frame convention, and a record of how it was chosen.

    ``set_down``: the body-frame direction it is set down along (a generated item's design), or
    None for the lowest-energy rest (an imported scan).
    """
    hull = body.convex_hull
    down = _rest_direction(hull.vertices, com, set_down)
    face = _resting_face(hull, com, down)
    normal = hull.face_normals[face]
    rot = _rotation_to_down(normal)
    yaw = _footprint_yaw((body.vertices @ rot.T)[:, :2])
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]) @ rot
    verts = body.vertices @ rot.T
    lo, hi = verts.min(0), verts.max(0)
    transform = np.eye(4)
    transform[:3, :3] = rot
    transform[:3, 3] = [-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]]
    info = {
        "rule": "rest reached from the designed orientation"
        if set_down is not None
        else "lowest-energy rest",
        "tilt_deg": float(np.degrees(np.arccos(np.clip(normal @ DOWN, -1, 1)))),
        "yaw_deg": float(np.degrees(yaw)),
        "com_height_m": float(np.dot(hull.triangles[face, 0] - com, normal)),
    }
    return transform, info
