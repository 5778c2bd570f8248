"""The one place an instance folder is made, for generated and imported produce alike.

It takes a :class:`Shape` (meshes in a design pose) and the item's physical properties, settles
the meshes into the resting-pose convention, rounds them to the written precision, computes
mass properties from exactly those vertices, adds collision parts and writes the folder
atomically (a half-written instance never looks complete to a resuming run).
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from PIL import Image
from scipy.cluster.vq import kmeans2
from scipy.spatial import cKDTree

from dfgrasp.produce import store
from dfgrasp.produce.decompose import COACD_PARAMS, convex_parts
from dfgrasp.produce.massprops import centre_of_mass, mass_properties
from dfgrasp.produce.objio import rounded, write_obj, write_textured_obj
from dfgrasp.produce.pose import rest_transform
from dfgrasp.produce.shapes.mesh import check_solid, drop_degenerate_faces
from dfgrasp.produce.shapes.parts import Colours, Part, Shape
from dfgrasp.types import ProduceInstance, ProduceType, VisualPart

# Bump when any change alters generated files: instances of another version are regenerated.
GENERATOR_VERSION = "produce-3"


@dataclass(frozen=True)
class Physical:
    """Per-instance properties that do not come from the mesh."""

    density_kg_m3: float
    friction: float
    crush_force_n: float


def settle(shape: Shape, keep_design: bool) -> tuple[Shape, dict[str, Any]]:
    """Move every mesh into the resting-pose frame and onto the written precision grid."""
    com = centre_of_mass(shape.body, shape.cavity)
    transform, info = rest_transform(shape.body, com, np.asarray(shape.down) if keep_design else None)
    moved = [drop_degenerate_faces(rounded(m.copy().apply_transform(transform))) for m in shape.meshes()]
    shape = shape.with_meshes(moved)
    visuals = tuple(p if p.colours is None else replace(p, colours=p.colours.moved(transform))
                    for p in shape.visuals)
    return replace(shape, visuals=visuals), info


PALETTE_SIDE = 16  # texture palette: up to 16 x 16 colours
TEXEL_BLOCK = 4  # each colour a 4 x 4 block, so filtering at its centre reads it exactly


def palette_texture(mesh: trimesh.Trimesh, colours: Colours) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-face colours as a palette texture: (uv (K, 2), face_uv (F,), RGBA image uint8).

    Each vertex takes its nearest colour sample, each face the mean of its three vertices'; the
    face colours are reduced to at most 256 (k-means, seeded) and each face's three corners
    address the centre of its colour's block, so a face is drawn in one flat colour.
    """
    _, nearest = cKDTree(colours.points).query(mesh.vertices)
    face_rgba = colours.rgba[nearest][np.asarray(mesh.faces)].mean(axis=1)
    exact, inverse = np.unique(np.round(face_rgba * 255), axis=0, return_inverse=True)
    if len(exact) <= PALETTE_SIDE**2:
        palette, face_uv = exact / 255, inverse.ravel()
    else:
        palette, face_uv = kmeans2(face_rgba, PALETTE_SIDE**2, seed=0, minit="++")
    side = PALETTE_SIDE * TEXEL_BLOCK
    image = np.zeros((side, side, 4), np.uint8)
    k = np.arange(len(palette))
    row, col = k // PALETTE_SIDE, k % PALETTE_SIDE
    for i in k:
        image[row[i] * TEXEL_BLOCK:(row[i] + 1) * TEXEL_BLOCK,
              col[i] * TEXEL_BLOCK:(col[i] + 1) * TEXEL_BLOCK] = np.clip(palette[i] * 255, 0, 255)
    centre = (np.column_stack([col, row]) + 0.5) * TEXEL_BLOCK / side
    uv = np.column_stack([centre[:, 0], 1 - centre[:, 1]])  # OBJ's v runs up the image
    return uv, np.asarray(face_uv, np.int64), image


def _write_textured(directory: Path, part: Part, comment: str) -> tuple[str, str]:
    """``<part>.obj`` with texture coordinates and ``<part>.png`` beside it."""
    uv, face_uv, image = palette_texture(part.mesh, part.colours)
    obj, png = f"{part.name}.obj", f"{part.name}.png"
    write_textured_obj(directory / obj, part.mesh, uv, face_uv, comment)
    Image.fromarray(image, "RGBA").save(directory / png)
    return obj, png


def _hull(points: np.ndarray) -> trimesh.Trimesh:
    hull = trimesh.convex.convex_hull(points)
    return trimesh.Trimesh(hull.vertices, hull.faces, process=False)


def _file_for(mesh: trimesh.Trimesh, name: str, files: dict[str, trimesh.Trimesh]) -> str:
    """The file a mesh goes to: an identical mesh already listed (the skin is often the body) is reused."""
    for existing, other in files.items():
        if np.array_equal(other.faces, mesh.faces) and np.array_equal(other.vertices, mesh.vertices):
            return existing
    files[name] = mesh
    return name


def _collision(shape: Shape, decompose: bool, coacd_seed: int, label: str
               ) -> tuple[dict[str, trimesh.Trimesh], dict[str, Any]]:
    """Collision meshes by file name, and how they were made: the shape's own convex parts if it
    has them, else coacd parts of the body if ``decompose``, else the body itself (MuJoCo
    collides with its hull)."""
    if shape.convex_parts:
        # re-hulled after rounding, so each written part is exactly convex
        collision = {f"collision_{i:02d}.obj": _hull(m.vertices) for i, m in enumerate(shape.convex_parts)}
        method: dict[str, Any] = {"method": "convex hulls of the shape's own parts"}
    elif decompose:
        parts = convex_parts(shape.body, coacd_seed)
        collision = {f"collision_{i:02d}.obj": m for i, m in enumerate(parts)}
        method = {"method": "coacd", "seed": coacd_seed, **COACD_PARAMS}
    else:
        collision = {"body.obj": shape.body}
        method = {"method": "convex hull of the body mesh"}
    if shape.collision_note:
        method["note"] = shape.collision_note
    for name, mesh in collision.items():
        check_solid(mesh, f"{label}: collision part {name}")
    return collision, method


def _build_record(shape: Shape, files: dict[str, trimesh.Trimesh], pose: dict[str, Any],
                  collision: dict[str, Any]) -> dict[str, Any]:
    """meta.json's account of how the files were made: version, format, pose, mass, collision."""
    volume = float(shape.body.volume)
    return {
        "generator_version": GENERATOR_VERSION,
        "mesh_format": "OBJ, metres, 6 decimals; mass properties computed from the written vertices",
        "vertex_counts": {name: len(m.vertices) for name, m in files.items()},
        "pose": pose,
        "mass_model": {
            "volume_from": shape.volume_from,
            "inertia_from": "uniform over the body mesh"
            if shape.cavity is None
            else f"wall between body.obj and cavity.obj (wall volume {volume - shape.cavity.volume:.4g} m^3)",
        },
        "collision": collision,
    }


def _write_meshes(partial: Path, files: dict[str, trimesh.Trimesh], shape: Shape,
                  visual_files: dict[str, str], header: str) -> dict[str, str]:
    """Write ``files`` and the textured visuals into a fresh ``partial`` folder; the textured
    visuals' file names go into ``visual_files``, their textures' are returned."""
    shutil.rmtree(partial, ignore_errors=True)
    partial.mkdir(parents=True)
    for name, mesh in files.items():
        write_obj(partial / name, mesh, f"{header}: {name[:-4]}, metres")
    textures: dict[str, str] = {}
    for p in shape.visuals:
        if p.colours is not None:
            visual_files[p.name], textures[p.name] = _write_textured(
                partial, p, f"{header}: {p.name}, metres, textured")
    return textures


def write_instance(
    directory: Path,
    *,
    ptype: ProduceType,
    source: str,
    seed: int | None,
    shape: Shape,
    physical: Physical,
    decompose: bool,
    coacd_seed: int,
    keep_design_pose: bool,
    notes: tuple[str, ...] = (),
    extra: dict[str, Any] | None = None,
) -> ProduceInstance:
    """Write ``directory`` (replacing an older one) and return the instance as loaded from it."""
    shape, pose = settle(shape, keep_design_pose)
    check_solid(shape.body, f"{directory.name}: body mesh")
    if shape.cavity is not None:
        check_solid(shape.cavity, f"{directory.name}: cavity mesh")
    volume = float(shape.body.volume)
    mass = mass_properties(shape.body, physical.density_kg_m3 * volume, shape.cavity)
    files = {"body.obj": shape.body}
    plain = [p for p in shape.visuals if p.colours is None]
    visual_files = {p.name: _file_for(p.mesh, f"{p.name}.obj", files) for p in plain}
    if shape.cavity is not None:  # kept so the wall inertia in meta.json can be recomputed from files
        files["cavity.obj"] = shape.cavity
    collision, method = _collision(shape, decompose, coacd_seed, directory.name)
    files.update(collision)
    partial = directory.with_name(f".{directory.name}.partial")
    textures = _write_meshes(partial, files, shape, visual_files, f"dfgrasp {ptype.name} {directory.name}")
    inst = ProduceInstance(
        name=directory.name,
        produce=ptype.name,
        category=ptype.category,
        source=source,
        seed=seed,
        directory=partial,
        body_mesh=partial / "body.obj",
        visual_parts=tuple(
            VisualPart(partial / visual_files[p.name], p.rgba,
                       partial / textures[p.name] if p.name in textures else None)
            for p in shape.visuals
        ),
        collision_meshes=tuple(partial / name for name in collision),
        volume_m3=volume,
        density_kg_m3=physical.density_kg_m3,
        mass=mass,
        friction=physical.friction,
        crush_force_n=physical.crush_force_n,
        dims_m=tuple(float(x) for x in np.ptp(shape.body.vertices, axis=0)),
        ref_force_n=None,
        notes=notes,
    )
    method["hull_volume_ratio"] = float(shape.body.convex_hull.volume / volume)
    store.write_meta(inst, extra={**_build_record(shape, files, pose, method), **(extra or {})})
    shutil.rmtree(directory, ignore_errors=True)
    partial.rename(directory)
    return store.load_instance(directory)
