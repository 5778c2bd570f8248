"""Deterministic OBJ files: fixed float formatting so the same seed gives byte-identical meshes.

Vertices are rounded to the written precision (1 micrometre) *before* anything is computed
from them, so volume, mass and inertia in meta.json describe exactly the mesh on disk.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

DECIMALS = 6  # metres: 1 um, far below any produce feature


def round_points(points: np.ndarray) -> np.ndarray:
    """Coordinates as written (``+ 0.0`` turns -0.0 into 0.0)."""
    return np.round(np.asarray(points, float), DECIMALS) + 0.0


def rounded(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The mesh as it will be read back from its OBJ file."""
    return trimesh.Trimesh(round_points(mesh.vertices), mesh.faces, process=False)


def obj_text(mesh: trimesh.Trimesh, comment: str = "") -> str:
    fmt = f"v %.{DECIMALS}f %.{DECIMALS}f %.{DECIMALS}f"
    lines = [f"# {comment}"] if comment else []
    lines += [fmt % tuple(v) for v in round_points(mesh.vertices)]
    lines += ["f %d %d %d" % tuple(f) for f in np.asarray(mesh.faces) + 1]
    return "\n".join(lines) + "\n"


def write_obj(path: Path, mesh: trimesh.Trimesh, comment: str = "") -> Path:
    Path(path).write_text(obj_text(mesh, comment))
    return Path(path)


def read_obj(path: Path) -> trimesh.Trimesh:
    """Read an OBJ exactly as written (no vertex merging or reordering)."""
    return trimesh.load(path, force="mesh", process=False)


def write_textured_obj(path: Path, mesh: trimesh.Trimesh, uv: np.ndarray, face_uv: np.ndarray,
                       comment: str = "") -> Path:
    """An OBJ whose face ``i`` takes texture coordinate ``uv[face_uv[i]]`` at all three corners."""
    lines = obj_text(trimesh.Trimesh(mesh.vertices, [], process=False), comment).splitlines()
    lines += ["vt %.6f %.6f" % tuple(t) for t in uv]
    lines += ["f %d/%d %d/%d %d/%d" % (a, t, b, t, c, t)
              for (a, b, c), t in zip(np.asarray(mesh.faces) + 1, np.asarray(face_uv) + 1)]
    Path(path).write_text("\n".join(lines) + "\n")
    return Path(path)


def read_textured_obj(path: Path) -> tuple[trimesh.Trimesh, np.ndarray, np.ndarray]:
    """The mesh, texture coordinates and per-face coordinate index of :func:`write_textured_obj`."""
    verts, uv, faces, face_uv = [], [], [], []
    for line in Path(path).read_text().splitlines():
        head, _, rest = line.partition(" ")
        if head == "v":
            verts.append([float(x) for x in rest.split()])
        elif head == "vt":
            uv.append([float(x) for x in rest.split()])
        elif head == "f":
            corners = [c.split("/") for c in rest.split()]
            faces.append([int(c[0]) - 1 for c in corners])
            face_uv.append(int(corners[0][1]) - 1)
    mesh = trimesh.Trimesh(np.array(verts), np.array(faces, dtype=np.int64), process=False)
    return mesh, np.array(uv), np.array(face_uv, dtype=np.int64)
