"""Deformation of a flex item: its best rigid motion, indentation and compressive strain.

Everything is measured on the flex's surface vertices against their rest positions (the
undeformed mesh at the placement pose, before gravity acts):

- best rigid motion: the rotation and translation that best map the rest surface onto the
  current one (Kabsch, least squares over all surface vertices);
- indentation of a vertex: how far it lies below the rigidly moved rest surface (its tangent
  plane there); the item's indentation is the largest over its vertices;
- compressive strain at a vertex: one minus the stretch of the material fibre normal to the
  surface, from the deformation gradient of the grid cell the vertex lies in. A pad pressed on
  the surface shortens exactly that fibre. It is read at the contact, i.e. at the vertices
  indented at least half as deep as the deepest: elsewhere a vertex may sit in a cell that the
  mesh barely fills, whose gradient says little about the material.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import scipy.sparse

from dfgrasp.errors import SimulationError
from dfgrasp.records import DeformationRecord
from dfgrasp.sim import deformable, names

_CORNERS = np.array([(a, b, c) for a in (0, 1) for b in (0, 1) for c in (0, 1)])  # (8, 3)
CONTACT_DEPTH_SHARE = 0.5  # vertices this share as deep as the deepest form the contact


def kabsch(rest: np.ndarray, current: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation (3, 3) and translation (3,) minimising sum |R rest_i + t - current_i|^2."""
    share = np.full(len(rest), 1.0 / len(rest))
    # matrix products: 10x faster than mean(axis=0)
    rot, shift = _fit((rest.T @ current)[None], share @ rest, (share @ current)[None], len(rest))
    return rot[0], shift[0]


def _fit(cross: np.ndarray, rest_c: np.ndarray, cur_c: np.ndarray, count: int
         ) -> tuple[np.ndarray, np.ndarray]:
    """Kabsch from the point sets' moments, for T sets at once: ``cross`` (T, 3, 3) = sum_i
    rest_i current_i^T, the rest centroid (3,), the current centroids (T, 3) and the number of
    points; returns (T, 3, 3) rotations and (T, 3) translations."""
    # sum_i (rest_i - rest_c)(current_i - cur_c)^T without forming the centred copies
    u, _, vt = np.linalg.svd(cross - count * np.einsum("i,tj->tij", rest_c, cur_c))
    v, ut = vt.transpose(0, 2, 1), u.transpose(0, 2, 1)
    flip = np.sign(np.linalg.det(v @ ut))  # a reflection is no rigid motion
    rot = v @ (np.concatenate([np.ones((len(flip), 2)), flip[:, None]], axis=1)[:, :, None]
               * ut)
    return rot, cur_c - np.einsum("tij,j->ti", rot, rest_c)


def _outward_normals(verts: np.ndarray, shell: np.ndarray, elems: np.ndarray) -> np.ndarray:
    """(V, 3) unit area-weighted vertex normals, each shell face turned away from the fourth
    corner of the tetrahedron it bounds (which lies inside the body)."""
    faces = np.sort(elems[:, [[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]]], axis=2)  # (T, 4, 3)
    keys = faces.reshape(-1, 3) @ (np.array([1, len(verts), len(verts) ** 2]))
    order = np.argsort(keys)
    found = order[np.searchsorted(keys[order], np.sort(shell, axis=1) @ np.array(
        [1, len(verts), len(verts) ** 2]))]
    inner = elems.reshape(-1)[found]  # face k of tetrahedron t is opposite corner k: index 4t+k
    tri = verts[shell]  # (F, 3, 3)
    face_n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    face_n *= np.sign(np.einsum("fi,fi->f", face_n, tri[:, 0] - verts[inner]))[:, None]
    normals = np.zeros_like(verts)
    for k in range(3):
        np.add.at(normals, shell[:, k], face_n)
    return normals / np.linalg.norm(normals, axis=1, keepdims=True).clip(1e-12)


def _node_slides(model: mujoco.MjModel, node_bodies: np.ndarray, index: int
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The grid nodes that move (MuJoCo pins some) and their joints (N', 3), three slides each."""
    moving = np.flatnonzero(model.body_jntnum[node_bodies] > 0)
    if not np.all(model.body_jntnum[node_bodies[moving]] == 3):
        raise SimulationError(f"{deformable.flex_name(index)}: a grid node has other "
                              "than three slide joints")
    joints = model.body_jntadr[node_bodies[moving]][:, None] + np.arange(3)
    if not np.all(model.jnt_type[joints] == mujoco.mjtJoint.mjJNT_SLIDE):
        raise SimulationError(f"{deformable.flex_name(index)}: a grid node's joint is "
                              "no slide")
    return moving, joints


def _trilinear(grid_xyz: np.ndarray, count: np.ndarray, cell_m: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Corner nodes (P, 8), weights (P, 8) and weight gradients (P, 8, 3) in 1/m of points.

    ``grid_xyz``: (P, 3) normalised grid coordinates (0..1 over the grid, MuJoCo's
    ``flex_vert0``). Nodes are numbered z fastest, then y, then x, as MuJoCo lays them out.
    """
    scaled = grid_xyz * count
    cell = np.clip(np.floor(scaled).astype(int), 0, count - 1)  # vertices on the far faces
    local = scaled - cell  # (P, 3) in [0, 1]
    ijk = cell[:, None, :] + _CORNERS[None]  # (P, 8, 3)
    nodes = (ijk[..., 0] * (count[1] + 1) + ijk[..., 1]) * (count[2] + 1) + ijk[..., 2]
    factors = np.where(_CORNERS[None], local[:, None, :], 1 - local[:, None, :])  # (P, 8, 3)
    grads = np.empty_like(factors)
    for k in range(3):  # d/dx_k: the factor of axis k becomes +-1 / cell size
        others = np.prod(np.delete(factors, k, axis=2), axis=2)
        grads[..., k] = np.where(_CORNERS[None, :, k], 1.0, -1.0) * others / cell_m[k]
    return nodes, np.prod(factors, axis=2), grads


PAD_REACH_M = 0.005  # how far past a pad's sensor box into the item its squeeze is judged


@dataclass(frozen=True)
class FlexItem:
    """Addresses and rest geometry of one compiled flex item."""

    mocap: int  # mocap index of the body carrying the visual meshes
    node_bodies: np.ndarray  # (N,) body ids of the grid nodes
    node_mass_kg: np.ndarray  # (N,)
    dofs: np.ndarray  # (3N',) dof addresses of the slide joints of the N' nodes that move
    # Node positions are affine in qpos (slides on static parents): node_rest_m (N, 3) at qpos0,
    # plus, for the N' moving nodes (node_moving, (N',)), their three slides' displacements
    # (qpos addresses node_qpos (N', 3), rest values node_qpos0) along their world axes
    # (node_axes (N', 3, 3), one axis a column).
    node_rest_m: np.ndarray
    node_moving: np.ndarray
    node_qpos: np.ndarray
    node_qpos0: np.ndarray
    node_axes: np.ndarray
    rest_m: np.ndarray  # (S, 3) surface vertices at rest, world frame
    rest_normals: np.ndarray  # (S, 3) outward unit normals at rest
    rest_support_m: np.ndarray  # (S,) rest_normals . rest_m: the offset of each tangent plane
    # (2S, N) sparse, 8 entries a row (the corners of the vertex's cell): rows 0..S-1 are
    # MuJoCo's trilinear map from nodes to vertices, rows S..2S-1 map nodes to F n, the deformed
    # fibre along each rest normal n (F the deformation gradient).
    interp_and_fibre: scipy.sparse.csr_matrix
    # The best rigid fit over the S vertices from the N nodes, without the vertices: sum_i
    # rest_i vertex_i^T = fit_cross.T @ nodes and the vertices' centroid = fit_centre @ nodes.
    fit_cross: np.ndarray  # (N, 3)
    fit_centre: np.ndarray  # (N,)
    rest_centre_m: np.ndarray  # (3,) the rest vertices' centroid
    rest_pos_m: np.ndarray  # (3,) the mocap body's rest pose
    rest_quat_wxyz: np.ndarray  # (4,)
    resolution: int

    @classmethod
    def of(cls, model: mujoco.MjModel, index: int, resolution: int) -> FlexItem:
        """Read item ``index`` of a compiled model; its qpos0 is the rest state."""
        fid = names.lookup(model, mujoco.mjtObj.mjOBJ_FLEX, deformable.flex_name(index))
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        mujoco.mj_flex(model, data)
        vadr, vnum = model.flex_vertadr[fid], model.flex_vertnum[fid]
        nadr, nnum = model.flex_nodeadr[fid], model.flex_nodenum[fid]
        sadr, snum = model.flex_shelldataadr[fid], model.flex_shellnum[fid]
        verts = data.flexvert_xpos[vadr : vadr + vnum]
        shell = model.flex_shell[sadr : sadr + 3 * snum].reshape(-1, 3)
        eadr, enum = model.flex_elemdataadr[fid], model.flex_elemnum[fid]
        elems = model.flex_elem[eadr : eadr + 4 * enum].reshape(-1, 4)
        surface = np.unique(shell)
        normals = _outward_normals(verts, shell, elems)[surface]

        # The grid is axis-aligned in the rest body's frame: gradients are taken in that frame.
        rest = names.lookup(model, mujoco.mjtObj.mjOBJ_BODY, deformable.rest_body(index))
        rest_rot = data.xmat[rest].reshape(3, 3)
        node_bodies = model.flex_nodebodyid[nadr : nadr + nnum].copy()
        count = model.flex_cellnum[fid]
        cell_m = np.ptp((data.xpos[node_bodies] - data.xpos[rest]) @ rest_rot, axis=0) / count
        corners, weights, grads = _trilinear(model.flex_vert0[vadr + surface], count, cell_m)
        rows = np.repeat(np.arange(len(surface)), 8)

        def sparse(values: np.ndarray) -> scipy.sparse.csr_matrix:
            return scipy.sparse.csr_matrix((values.ravel(), (rows, corners.ravel())),
                                           shape=(len(surface), nnum))

        interp = sparse(weights)
        rest_m = verts[surface].copy()

        body = names.lookup(model, mujoco.mjtObj.mjOBJ_BODY, names.item_body(index))
        moving, joints = _node_slides(model, node_bodies, index)
        node_qpos = model.jnt_qposadr[joints]
        node_rot = data.xmat[node_bodies[moving]].reshape(-1, 3, 3)
        return cls(
            mocap=int(model.body_mocapid[body]),
            node_bodies=node_bodies,
            node_mass_kg=model.body_mass[node_bodies].copy(),
            dofs=model.jnt_dofadr[joints].ravel(),
            node_rest_m=data.xpos[node_bodies].copy(),
            node_moving=moving,
            node_qpos=node_qpos,
            node_qpos0=model.qpos0[node_qpos].copy(),
            # world axis of slide k of moving node i: its body's rotation times the joint axis
            node_axes=np.einsum("nij,nkj->nik", node_rot, model.jnt_axis[joints]),
            rest_m=rest_m,
            rest_normals=normals,
            rest_support_m=np.einsum("si,si->s", normals, rest_m),
            interp_and_fibre=scipy.sparse.vstack(
                [interp, sparse(np.einsum("sak,sk->sa", grads, normals @ rest_rot))]).tocsr(),
            fit_cross=np.asarray(interp.T @ rest_m),
            fit_centre=np.asarray(interp.mean(axis=0)).ravel(),
            rest_centre_m=rest_m.mean(axis=0),
            rest_pos_m=data.xpos[body].copy(),
            rest_quat_wxyz=data.xquat[body].copy(),
            resolution=resolution,
        )

    def nodes_of(self, qpos: np.ndarray) -> np.ndarray:
        """(T, N, 3) node positions of the (T, nq) qpos rows (as MuJoCo's kinematics puts
        them, to rounding)."""
        out = np.repeat(self.node_rest_m[None], len(qpos), axis=0)
        out[:, self.node_moving] += np.einsum("nik,tnk->tni", self.node_axes,
                                              qpos[:, self.node_qpos] - self.node_qpos0)
        return out

    def nodes(self, data: mujoco.MjData) -> np.ndarray:
        return self.nodes_of(data.qpos[None])[0]

    def com_of(self, nodes: np.ndarray) -> np.ndarray:
        """(..., 3) centre of mass of the lumped node masses of (..., N, 3) nodes."""
        return np.einsum("n,...ni->...i", self.node_mass_kg, nodes) / self.node_mass_kg.sum()

    def com(self, data: mujoco.MjData) -> np.ndarray:
        return self.com_of(self.nodes(data))

    def rigid_fit(self, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """`kabsch` of the rest surface onto the surface these (N, 3) nodes carry, from the
        nodes (the vertices' moments are linear in them)."""
        rot, shift = self.rigid_fits(nodes[None])
        return rot[0], shift[0]

    def rigid_fits(self, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """`rigid_fit` of (T, N, 3) nodes: (T, 3, 3) rotations and (T, 3) translations."""
        return _fit(np.einsum("ni,tnj->tij", self.fit_cross, nodes), self.rest_centre_m,
                    np.einsum("n,tni->ti", self.fit_centre, nodes), len(self.rest_m))

    def pose(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        return self.pose_of(self.nodes(data))

    def pose_of(self, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Position and quaternion of the item frame moved by the best rigid motion of these
        (N, 3) nodes."""
        rot, shift = self.rigid_fit(nodes)
        quat, out = np.empty(4), np.empty(4)
        mujoco.mju_mat2Quat(quat, rot.ravel())
        mujoco.mju_mulQuat(out, quat, self.rest_quat_wxyz)
        return rot @ self.rest_pos_m + shift, out

    def sync_visuals(self, data: mujoco.MjData) -> None:
        """Put the visual meshes' mocap body at the best rigid fit (seen from the next forward)."""
        data.mocap_pos[self.mocap], data.mocap_quat[self.mocap] = self.pose(data)

    def surface(self, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(S, 3) vertices and (S, 3) deformed fibres along the rest normals of (N, 3) nodes."""
        current, fibre = self.surfaces(nodes[None])
        return current[0], fibre[0]

    def deformation(self, data: mujoco.MjData,
                    near: np.ndarray | None = None) -> tuple[float, float]:
        """Current indentation (metres) and compressive strain at the contact, among the
        surface vertices where ``near`` (S,) is true (all when None)."""
        nodes = self.nodes(data)[None]
        current, fibre = self.surfaces(nodes)
        among = np.ones((1, len(self.rest_m)), bool) if near is None else near[None]
        indentation, strain = self.deformation_of(nodes, current, fibre, among)
        return float(indentation[0]), float(strain[0])

    def surfaces(self, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """`surface` of (T, N, 3) nodes: (T, S, 3) vertices and fibres, one sparse product."""
        t, n, _ = nodes.shape
        both = (self.interp_and_fibre @ nodes.transpose(1, 0, 2).reshape(n, 3 * t)
                ).reshape(-1, t, 3).transpose(1, 0, 2)
        return both[:, : len(self.rest_m)], both[:, len(self.rest_m):]

    def deformation_of(self, nodes: np.ndarray, current: np.ndarray, fibre: np.ndarray,
                       among: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """`deformation` of T states at once: (T, N, 3) nodes, their `surfaces` and (T, S)
        masks of the vertices that count; returns (T,) indentations and strains (0 where no
        vertex counts or none is pressed in)."""
        rot, shift = self.rigid_fits(nodes)
        t, v = np.nonzero(among)  # the (state, vertex) pairs that count, by state
        # depth below the moved rest tangent plane: (R n) . (R rest + t) - (R n) . current,
        # i.e. the rest support less n . R^T (current - t)
        back = np.einsum("pj,pji->pi", current[t, v] - shift[t], rot[t])
        depth = self.rest_support_m[v] - np.einsum("pi,pi->p", back, self.rest_normals[v])
        indentation, strain = np.zeros(len(among)), np.zeros(len(among))
        if not len(t):
            return indentation, strain
        states, starts = np.unique(t, return_index=True)
        deepest = np.maximum.reduceat(depth, starts)
        pressed = deepest > 0.0  # else nothing pressed in (the pads only graze the surface)
        limit = np.repeat(np.where(pressed, CONTACT_DEPTH_SHARE * deepest, np.inf),
                          np.diff(np.append(starts, len(t))))
        contact = fibre[t, v]
        squeezed = np.where(depth >= limit, 1.0 - np.sqrt(np.einsum("pi,pi->p", contact,
                                                                    contact)), -np.inf)
        indentation[states] = np.where(pressed, deepest, 0.0)
        strain[states] = np.where(pressed, np.maximum.reduceat(squeezed, starts), 0.0)
        return indentation, strain


class DeformationTracker:
    """Keeps the peak indentation and strain under the pads over every physics step.

    Only surface vertices inside a pad's reach count (its touch-sensor box, deepened by
    ``PAD_REACH_M`` into the item): damage from the squeeze, not from the item's own weight on
    the table (a strawberry's tip on the table read 0.30 strain under a 0.2 N pinch whose
    pads strained it 0.03).
    """

    def __init__(self, item: FlexItem, model: mujoco.MjModel, pad_sites: np.ndarray) -> None:
        self.item = item
        self.sites = np.asarray(pad_sites)
        self.reach = model.site_size[self.sites] + [0.0, PAD_REACH_M, 0.0]
        self.peak_indentation_m = 0.0
        self.peak_strain = 0.0

    # states judged in one batch: (T, S, 3) arrays of a few megabytes
    BATCH = 64

    def _near_pads(self, verts: np.ndarray, pad_pos: np.ndarray, pad_axes: np.ndarray
                   ) -> np.ndarray:
        """(T, S) whether each of the (T, S, 3) vertices lies in a pad's reach, the pads at
        (T, P, 3) with (T, P, 3, 3) axes (one axis a row)."""
        local = verts[:, None] @ pad_axes.transpose(0, 1, 3, 2) - (
            pad_pos[:, :, None] @ pad_axes.transpose(0, 1, 3, 2))  # (T, P, S, 3)
        return (np.abs(local) <= self.reach[None, :, None]).all(axis=3).any(axis=1)

    def update(self, data: mujoco.MjData) -> None:
        """The current state (a physics step run in Python)."""
        axes = data.site_xmat[self.sites].reshape(-1, 3, 3).transpose(0, 2, 1)
        self.update_many(data.qpos[None], data.site_xpos[self.sites][None], axes[None])

    def update_many(self, qpos: np.ndarray, pad_pos: np.ndarray, pad_axes: np.ndarray) -> None:
        """T states at once (the steps of a rollout): (T, nq) qpos, the pads' positions
        (T, P, 3) and axes (T, P, 3, 3), one axis a row."""
        for k in range(0, len(qpos), self.BATCH):
            nodes = self.item.nodes_of(qpos[k : k + self.BATCH])
            current, fibre = self.item.surfaces(nodes)
            near = self._near_pads(current, pad_pos[k : k + self.BATCH],
                                   pad_axes[k : k + self.BATCH])
            some = near.any(axis=1)
            if not some.any():
                continue
            indentation, strain = self.item.deformation_of(nodes[some], current[some],
                                                           fibre[some], near[some])
            self.peak_indentation_m = max(self.peak_indentation_m, float(indentation.max()))
            self.peak_strain = max(self.peak_strain, float(strain.max()))

    def record(self) -> DeformationRecord:
        return DeformationRecord(self.peak_indentation_m, self.peak_strain, self.item.resolution)
