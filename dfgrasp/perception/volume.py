"""Coarse volume from the cleaned target cloud: the paper's box and better estimators.

The paper fits an oriented bounding box to one view's cloud (section 3.2.2). One view sees
only the near half of the produce, and its bottom never, so that box is a fraction of the
item's own box; it is registered as ``obb`` (``PAPER_ESTIMATOR``). Beside it:

- ``gravity-box``: a box with a vertical axis (produce rests on a level table), its footprint
  the smallest-area rectangle around the points, extended down to the table plane;
- ``hull``: the convex hull of the points and their shadow on the table;
- ``*-fused``: the same from all three views' clouds together;
- ``carved``: space carving: a voxel is solid unless some camera sees past it, i.e. its depth
  image shows a surface behind it. It needs no convexity, so it follows a banana's curve.
- ``learned`` / ``learned-fused``: a PointNet trained on generated produce predicts the volume
  from the primary view's cloud or the fused one (``dfgrasp.learned``).

Box volumes are the coarse volume the AdjustAgent corrects; hull and carved volumes are
estimates of the produce's own volume.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np
import open3d as o3d
from scipy import ndimage
from scipy.spatial import ConvexHull, QhullError

from dfgrasp.perception.cloud import project
from dfgrasp.registry import Registry
from dfgrasp.types import CameraFrame, OrientedBox, VolumeEstimate

PAPER_ESTIMATOR = "obb"
CARVE_VOXELS = 200_000  # grid size of the carving estimator: ~1 mm voxels for an apple
HOLE_FILL_PX = 3  # a one-pixel reach: more would erode small berries


@dataclass(frozen=True)
class MaskedView:
    frame: CameraFrame
    mask: np.ndarray  # (H, W) bool, the target's pixels in this view


@dataclass(frozen=True)
class TargetClouds:
    """What the volume estimators work from."""

    primary_m: np.ndarray  # (N, 3) cleaned cloud of the primary view, world frame
    fused_m: np.ndarray  # (M, 3) cleaned clouds of every view with a detection, merged
    table_z_m: float
    views: tuple[MaskedView, ...]  # the views behind fused_m


Estimator = Callable[[TargetClouds], VolumeEstimate]
ESTIMATORS: Registry[Estimator] = Registry("volume estimator", plugins="dfgrasp.estimators")


def oriented_box(points: np.ndarray) -> OrientedBox:
    """The paper's box: open3d's oriented bounding box (PCA axes) of the cloud."""
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    obb = pcd.get_oriented_bounding_box()
    return OrientedBox(tuple(np.asarray(obb.center)), tuple(np.asarray(obb.extent)),
                       np.asarray(obb.R).copy())


def _hull_2d(xy: np.ndarray) -> np.ndarray | None:
    """(K, 2) convex hull vertices, counter-clockwise; None for a degenerate footprint."""
    try:
        hull = ConvexHull(xy)
    except QhullError:
        return None
    return xy[hull.vertices]


def gravity_box(points: np.ndarray, table_z_m: float) -> OrientedBox:
    """Vertical box from the table to the top, footprint the minimum-area rectangle.

    OpenCV's ``minAreaRect`` (rotating calipers) picks the footprint's direction; it works in
    float32, so it gets the footprint about its mean (float32 then resolves ~1e-7 of its size)
    and only its angle is kept: the extents and centre are the points' float64 span along it,
    so the box encloses every point exactly.
    """
    xy = points[:, :2]
    angle = np.deg2rad(cv2.minAreaRect((xy - xy.mean(axis=0)).astype(np.float32))[2])
    axes = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])  # u, v
    along = xy @ axes  # (N, 2)
    lo, hi = along.min(axis=0), along.max(axis=0)
    centre_xy = axes @ ((lo + hi) / 2)
    top = float(points[:, 2].max())
    rotation = np.eye(3)
    rotation[:2, :2] = axes
    extents = (float(hi[0] - lo[0]), float(hi[1] - lo[1]), top - table_z_m)
    return OrientedBox((float(centre_xy[0]), float(centre_xy[1]), (top + table_z_m) / 2),
                       extents, rotation)


def hull_volume_to_table(points: np.ndarray, table_z_m: float) -> float:
    """Volume of the convex hull of the points and their vertical projection onto the table.

    Only the points' own hull vertices and the shadow of their footprint's outline can be
    vertices of that hull, so the final hull is taken over those few.
    """
    try:
        top = points[ConvexHull(points).vertices]
    except QhullError:
        top = points
    outline = _hull_2d(points[:, :2])
    if outline is None:
        return 0.0
    shadow = np.column_stack([outline, np.full(len(outline), table_z_m)])
    try:
        return float(ConvexHull(np.vstack([top, shadow])).volume)
    except QhullError:
        return 0.0


def fill_holes_farthest(depth_m: np.ndarray, size_px: int = HOLE_FILL_PX) -> np.ndarray:
    """(H, W) depth whose missing returns take the farthest valid depth around them.

    A stereo camera loses returns along silhouettes (edge and grazing dropout), just where
    carving learns the item's outline; the farthest neighbour there is the background behind
    the edge. This is librealsense's hole-filling filter in its "farthest from around" mode.
    """
    farthest = ndimage.maximum_filter(depth_m, size=size_px)
    return np.where(depth_m > 0, depth_m, farthest)


def carve(views: tuple[MaskedView, ...], bounds: OrientedBox, max_voxels: int = CARVE_VOXELS) -> float:
    """Space-carved volume of the target inside ``bounds`` (a gravity box), in m^3.

    A voxel centre is free when some view's depth at its pixel lies beyond it (the camera sees
    through it); it counts as the target's when it is not free and at least one view sees the
    target's surface in front of it. Voxels no camera can see (under an overhang, behind the
    target) stay solid, so the estimate errs high by what is hidden.
    """
    margin = 0.004  # the box came from points; the surface lies up to a pixel beyond them
    ext = np.array(bounds.extents_m) + [2 * margin, 2 * margin, margin]
    voxel = float(np.cbrt(np.prod(ext) / max_voxels))
    counts = np.maximum(np.ceil(ext / voxel).astype(int), 1)
    axes = [(np.arange(n) + 0.5) * voxel - e / 2 for n, e in zip(counts, ext)]
    local = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    local[:, 2] += margin / 2  # grow upward only: the table bounds the box below
    centres = np.asarray(bounds.center_m) + np.einsum("ij,nj->ni", np.asarray(bounds.rotation), local)
    free = np.zeros(len(centres), dtype=bool)
    seen = np.zeros(len(centres), dtype=bool)
    for view in views:
        k = view.frame.intrinsics
        uvz = project(centres, k, view.frame.cam_to_world)
        u = np.round(uvz[:, 0]).astype(int)
        v = np.round(uvz[:, 1]).astype(int)
        inside = (uvz[:, 2] > 0) & (u >= 0) & (u < k.width) & (v >= 0) & (v < k.height)
        idx = np.flatnonzero(inside)
        depth = fill_holes_farthest(view.frame.depth_m)[v[idx], u[idx]]
        has = depth > 0
        behind = uvz[idx, 2] >= depth
        free[idx[has & ~behind]] = True
        seen[idx[has & behind & view.mask[v[idx], u[idx]]]] = True
    return float(np.count_nonzero(seen & ~free)) * voxel**3


Measure = Callable[[np.ndarray, float], tuple[float, OrientedBox | None]]  # (points, table z)



def _box_volume(fit: Callable[[np.ndarray, float], OrientedBox]) -> Measure:
    def measure(points: np.ndarray, table_z_m: float) -> tuple[float, OrientedBox]:
        box = fit(points, table_z_m)
        return box.volume_m3, box

    return measure


# Each shape is registered twice: on the primary view's cloud, and on all views' as "-fused".
_MEASURES: dict[str, Measure] = {
    "obb": _box_volume(lambda points, _table_z_m: oriented_box(points)),
    "gravity-box": _box_volume(gravity_box),
    "hull": lambda points, table_z_m: (hull_volume_to_table(points, table_z_m), None),
}


def _estimator(name: str, measure: Measure, fused: bool) -> Estimator:
    def estimate(clouds: TargetClouds) -> VolumeEstimate:
        volume, box = measure(clouds.fused_m if fused else clouds.primary_m, clouds.table_z_m)
        return VolumeEstimate(name, volume, box)

    return estimate


for _shape, _measure in _MEASURES.items():
    ESTIMATORS.add(_shape, _estimator(_shape, _measure, fused=False))
    ESTIMATORS.add(f"{_shape}-fused", _estimator(f"{_shape}-fused", _measure, fused=True))


@ESTIMATORS.register("carved")
def _carved(clouds: TargetClouds) -> VolumeEstimate:
    box = gravity_box(clouds.fused_m, clouds.table_z_m)
    return VolumeEstimate("carved", carve(clouds.views, box), box)
