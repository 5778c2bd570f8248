"""What a recording draws of a scene, read once per instance: produce meshes, gripper boxes.

The gripper is drawn from the compiled model's own box geoms (sizes, positions, colours), so
a change to gripper.xml shows up in recordings without touching this module. Its pose over an
episode follows from the trace: the palm from the grasp-centre position and yaw, each finger
from its travel along its slide axis.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import trimesh
from PIL import Image

from dfgrasp.produce.objio import read_textured_obj
from dfgrasp.sim import names
from dfgrasp.sim.scene import Scene
from dfgrasp.types import ProduceInstance, VisualPart

VISUAL_GROUP = 2  # gripper.xml's `visual` class; pads are collision-only and drawn too
MAX_MESH_FACES = 2500  # per produce part: the shape reads clearly, and the recording stays small


@dataclass(frozen=True)
class Mesh:
    vertices_m: np.ndarray  # (V, 3) float32, in the body frame
    faces: np.ndarray  # (F, 3) uint32
    normals: np.ndarray  # (V, 3) float32
    rgba: tuple[float, float, float, float]
    vertex_rgba: np.ndarray | None = None  # (V, 4) float32: an imported scan's colours


@dataclass(frozen=True)
class Boxes:
    """Box geoms of one body, in that body's frame (or the world's, for the table)."""

    centers_m: np.ndarray  # (N, 3)
    half_sizes_m: np.ndarray  # (N, 3)
    quats_xyzw: np.ndarray  # (N, 4)
    rgba: np.ndarray  # (N, 4) in [0, 1]


@dataclass(frozen=True)
class Finger:
    boxes: Boxes
    open_offset_m: np.ndarray  # (3,) finger body origin in the palm frame, fully open
    axis: np.ndarray  # (3,) direction of travel in the palm frame


@dataclass(frozen=True)
class Item:
    """A produce item: its meshes and the pose it rests in before the episode."""

    meshes: tuple[Mesh, ...]
    pos_m: np.ndarray  # (3,)
    quat_xyzw: np.ndarray  # (4,)

    @property
    def size_m(self) -> float:
        """The largest extent of its meshes."""
        verts = np.concatenate([m.vertices_m for m in self.meshes])
        return float(np.ptp(verts, axis=0).max())


@dataclass(frozen=True)
class SceneGeometry:
    target: Item
    distractors: tuple[Item, ...]
    table: Boxes
    palm: Boxes
    fingers: tuple[Finger, Finger]  # left, right
    grasp_site_m: np.ndarray  # (3,) the grasp centre in the palm frame


def xyzw(quat_wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo quaternions are (w, x, y, z); rerun's are (x, y, z, w)."""
    return np.asarray(quat_wxyz)[..., [1, 2, 3, 0]]


def load_mesh(path: Path, rgba: tuple[float, float, float, float]) -> Mesh:
    mesh = trimesh.load(path, force="mesh")
    if len(mesh.faces) > MAX_MESH_FACES:
        mesh = mesh.simplify_quadric_decimation(face_count=MAX_MESH_FACES)
    return Mesh(mesh.vertices.astype(np.float32), mesh.faces.astype(np.uint32),
                mesh.vertex_normals.astype(np.float32), tuple(rgba))


def load_textured_mesh(path: Path, png: Path) -> Mesh:
    """A mesh written with a palette texture (an imported scan), each face in its own colour."""
    mesh, uv, face_uv = read_textured_obj(path)
    image = np.asarray(Image.open(png).convert("RGBA"))
    h, w = image.shape[:2]
    col = np.clip((uv[:, 0] * w).astype(int), 0, w - 1)
    row = np.clip(((1 - uv[:, 1]) * h).astype(int), 0, h - 1)
    face_rgba = image[row, col][face_uv].astype(np.float32) / 255
    corners = mesh.vertices[mesh.faces].reshape(-1, 3)  # faces unshared: one colour each
    return Mesh(corners.astype(np.float32), np.arange(len(corners), dtype=np.uint32).reshape(-1, 3),
                np.repeat(mesh.face_normals, 3, axis=0).astype(np.float32),
                tuple(float(c) for c in face_rgba.mean(axis=0)), np.repeat(face_rgba, 3, axis=0))


def load_part(part: VisualPart) -> Mesh:
    return load_mesh(part.mesh, part.rgba) if part.texture is None else \
        load_textured_mesh(part.mesh, part.texture)


def _rgba(model: mujoco.MjModel, geom: int) -> np.ndarray:
    mat = model.geom_matid[geom]
    return model.mat_rgba[mat].copy() if mat >= 0 else model.geom_rgba[geom].copy()


def _boxes(model: mujoco.MjModel, geoms: list[int]) -> Boxes:
    """Box geoms, and mesh geoms (the curved pads) as their bounding boxes, in their bodies'
    frames."""
    # ints: a numpy integer is never `in` a tuple of MuJoCo's enum members
    box, mesh = int(mujoco.mjtGeom.mjGEOM_BOX), int(mujoco.mjtGeom.mjGEOM_MESH)
    geoms = [g for g in geoms if int(model.geom_type[g]) in (box, mesh)]
    centres, halves = [], []
    for g in geoms:
        if model.geom_type[g] == box:
            centres.append(model.geom_pos[g].copy())
            halves.append(model.geom_size[g].copy())
        else:  # geom_aabb: centre offset and half extents in the geom's frame
            rot = np.empty(9)
            mujoco.mju_quat2Mat(rot, model.geom_quat[g])
            centres.append(model.geom_pos[g] + rot.reshape(3, 3) @ model.geom_aabb[g, :3])
            halves.append(model.geom_aabb[g, 3:].copy())
    return Boxes(np.array(centres).reshape(-1, 3), np.array(halves).reshape(-1, 3),
                 xyzw(model.geom_quat[geoms]), np.array([_rgba(model, g) for g in geoms]))


def _drawn_geoms(model: mujoco.MjModel, body: int, pads: set[int]) -> list[int]:
    return [g for g in range(model.ngeom) if model.geom_bodyid[g] == body
            and (model.geom_group[g] == VISUAL_GROUP or g in pads)]


def _finger(model: mujoco.MjModel, body: int, joint: str, pads: set[int]) -> Finger:
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, model.body_quat[body])
    axis = model.jnt_axis[names.lookup(model, mujoco.mjtObj.mjOBJ_JOINT, joint)]
    return Finger(_boxes(model, _drawn_geoms(model, body, pads)), model.body_pos[body].copy(),
                  rot.reshape(3, 3) @ axis)


def _item(scene: Scene, index: int, inst: ProduceInstance) -> Item:
    pos, quat = scene.item_pose(index)
    return Item(tuple(load_part(p) for p in inst.visual_parts), pos, xyzw(quat))


def scene_geometry(scene: Scene, target: ProduceInstance) -> SceneGeometry:
    """Read from the scene in its settled state, before any episode moves it; ``target`` is
    its item 1."""
    model, ids = scene.model, scene.ids
    pads = set(ids.pad_geoms.tolist())
    table = ids.table_geom
    return SceneGeometry(
        target=_item(scene, 1, target),
        distractors=tuple(_item(scene, i, p.instance)
                          for i, p in enumerate(scene.placements[1:], start=2)),
        table=Boxes(scene.data.geom_xpos[[table]].copy(), model.geom_size[[table]].copy(),
                    xyzw(_mat_quat(scene.data.geom_xmat[table]))[None], _rgba(model, table)[None]),
        palm=_boxes(model, _drawn_geoms(model, ids.palm_body, pads)),
        fingers=tuple(_finger(model, body, joint, pads)  # type: ignore[arg-type]
                      for body, joint in zip(ids.finger_bodies, names.FINGER_JOINTS)),
        grasp_site_m=model.site_pos[ids.grasp_site].copy(),
    )


def _mat_quat(mat: np.ndarray) -> np.ndarray:
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.asarray(mat, float).ravel())
    return quat


def palm_positions(geometry: SceneGeometry, grasp_centre_m: np.ndarray,
                   yaw_rad: float) -> np.ndarray:
    """(T, 3) palm origins from the (T, 3) traced grasp-centre positions."""
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return np.asarray(grasp_centre_m) - rot @ geometry.grasp_site_m


def finger_offsets(finger: Finger, travel_m: np.ndarray) -> np.ndarray:
    """(T, 3) finger body origins in the palm frame for its (T,) travel from fully open."""
    return finger.open_offset_m + np.asarray(travel_m)[:, None] * finger.axis
