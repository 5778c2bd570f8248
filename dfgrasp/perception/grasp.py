"""Grasp pose from the target cloud: the planar grasp rectangle (paper eq. 4) and its pinch.

The pinch goes through the estimated centre of mass (``centroid_xy``) at half the height of
the item's bulk (a stem or calyx tip above it does not count; raised so the pad's lower edge
clears the table), across the narrowest horizontal extent the open fingers must clear on their
way down: ``dfgrasp.geometry.plan_pinch``, the same code the simulator's reference grasp uses
on the true geometry. The rectangle ``(x, y, theta, h, w)`` is that pinch seen in the primary
view: centre pixel, pinch-axis angle against the image rows, pad width and opening in pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from dfgrasp.geometry import plan_pinch, wrap_half_turn
from dfgrasp.perception.cloud import project
from dfgrasp.registry import Registry
from dfgrasp.types import CameraFrame, GraspPose, GraspRect, GripperSpec

TABLE_CLEARANCE_M = 0.002  # the pad's lower edge stays this far above the table
FOOTPRINT_CELLS = 40  # grid cells across the footprint: coarser than the cloud's voxels
SLICE_M = 0.002  # height slices that find the top of the bulk
BULK_SHARE = 0.1  # a slice belongs to the bulk when its footprint is this share of the widest


@dataclass(frozen=True)
class GraspResult:
    rect: GraspRect | None
    pose: GraspPose | None
    reason: str | None = None  # why there is no grasp
    quality: np.ndarray | None = None  # (H, W) per-pixel grasp quality (the learned planner)


def centroid_xy(points_m: np.ndarray, table_z_m: float) -> np.ndarray:
    """(2,) horizontal centroid of the solid under the (N, 3) cloud's top surface.

    The cloud is rasterised into a height map, its gaps closed, and each cell weighted by
    its height: an estimate of the centre of mass that does not lean toward the side the
    cameras sample densest, stays on a curved banana and leans toward its thicker end.
    """
    xy = points_m[:, :2]
    lo = xy.min(axis=0)
    cell = max(float(np.ptp(xy, axis=0).max()) / FOOTPRINT_CELLS, 1e-4)
    ij = np.floor((xy - lo) / cell).astype(int) + 2  # room for the closing at the border
    height = np.zeros(ij.max(axis=0) + 3)
    # A point at (or, by noise, below) the table still marks its cell.
    np.maximum.at(height, (ij[:, 0], ij[:, 1]), np.maximum(points_m[:, 2] - table_z_m, SLICE_M))
    covered = ndimage.binary_fill_holes(ndimage.binary_closing(height > 0, iterations=2))
    weight = np.where(covered, ndimage.grey_closing(height, size=5), 0.0)
    i, j = np.indices(weight.shape)
    centre = np.array([(i * weight).sum(), (j * weight).sum()]) / weight.sum()
    return lo + (centre - 2 + 0.5) * cell


def bulk_top_z(points_m: np.ndarray, table_z_m: float) -> float:
    """Height of the top of the bulk: the highest slice whose footprint is wide enough."""
    index = np.maximum(np.floor((points_m[:, 2] - table_z_m) / SLICE_M).astype(int), 0)
    area = np.zeros(index.max() + 1)
    for k in np.unique(index):
        xy = points_m[index == k, :2]
        area[k] = np.prod(np.ptp(xy, axis=0))
    top = int(np.flatnonzero(area >= BULK_SHARE * area.max()).max())
    return table_z_m + (top + 1) * SLICE_M


def grasp_height_z(points_m: np.ndarray, table_z_m: float, gripper: GripperSpec,
                   top_z_m: float | None = None) -> float:
    """Pad centres at half the bulk's height, high enough that the pads clear the table
    (``top_z_m``: the bulk's top when the caller has it, ``bulk_top_z``)."""
    top = bulk_top_z(points_m, table_z_m) if top_z_m is None else top_z_m
    return max((top + table_z_m) / 2, table_z_m + gripper.pad_size_m[1] / 2 + TABLE_CLEARANCE_M)


def grasp_rect(pose: GraspPose, gripper: GripperSpec, frame: CameraFrame) -> GraspRect:
    """The pinch drawn in ``frame``: centre, axis angle, pad width (h) and opening (w)."""
    c = np.asarray(pose.position_m)
    axis = np.array([np.cos(pose.yaw_rad), np.sin(pose.yaw_rad), 0.0])
    across = np.array([-axis[1], axis[0], 0.0])
    half_w, half_h = pose.opening_m / 2, gripper.pad_size_m[0] / 2
    pts = np.stack([c, c - half_w * axis, c + half_w * axis, c - half_h * across, c + half_h * across])
    uv = project(pts, frame.intrinsics, frame.cam_to_world)[:, :2]
    d_w, d_h = uv[2] - uv[1], uv[4] - uv[3]
    return GraspRect(
        x_px=float(uv[0, 0]),
        y_px=float(uv[0, 1]),
        theta_rad=wrap_half_turn(float(np.arctan2(d_w[1], d_w[0]))),
        h_px=float(np.linalg.norm(d_h)),
        w_px=float(np.linalg.norm(d_w)),
    )


def pinch_pose(points_m: np.ndarray, centre_xy: np.ndarray, z: float, gripper: GripperSpec,
               clearance_m: float) -> tuple[GraspPose | None, float, str | None]:
    """The geometric planner's pinch of the cloud through ``centre_xy`` with the pads at height
    ``z``: its pose, or None and why there is none; and the pinch's yaw either way."""
    pad_w, pad_h = gripper.pad_size_m
    centre, yaw, span, width = plan_pinch(points_m, centre_xy, z, pad_w / 2, pad_h / 2)
    if not np.isfinite(width):
        return None, yaw, "no pinch direction through the footprint centre meets the target"
    opening = span + 2 * clearance_m
    if opening > gripper.max_opening_m:
        return None, yaw, (f"narrowest pinch needs {opening * 1000:.0f} mm ({span * 1000:.0f} mm "
                           f"to clear on the way down + {clearance_m * 1000:.0f} mm each side); "
                           f"the gripper opens {gripper.max_opening_m * 1000:.0f} mm")
    return GraspPose((float(centre[0]), float(centre[1]), float(z)), yaw, float(opening),
                     float(width)), yaw, None


def plan_grasp(points_m: np.ndarray, table_z_m: float, gripper: GripperSpec,
               frame: CameraFrame, clearance_m: float = 0.005) -> GraspResult:
    """A top-down pinch of the (N, 3) world cloud, or the reason there is none.

    ``clearance_m`` is the gap left on each side of the measured width when the fingers open:
    room for the error of a width measured from a partial, noisy cloud.
    """
    pad_h = gripper.pad_size_m[1]
    top = bulk_top_z(points_m, table_z_m)
    z = grasp_height_z(points_m, table_z_m, gripper)
    if not (np.abs(points_m[:, 2] - z) <= pad_h / 2).any():
        return GraspResult(None, None, f"no target points within the pad's reach at z = {z * 1000:.0f} mm "
                                       f"(the target is {(top - table_z_m) * 1000:.0f} mm tall)")
    pose, _, why = pinch_pose(points_m, centroid_xy(points_m, table_z_m), z, gripper,
                              clearance_m)
    if pose is None:
        return GraspResult(None, None, why)
    return GraspResult(grasp_rect(pose, gripper, frame), pose)


@dataclass(frozen=True)
class GraspInput:
    """What a grasp planner sees: the fused target cloud, the primary view and its target mask."""

    points_m: np.ndarray  # (N, 3) world
    table_z_m: float
    gripper: GripperSpec
    frame: CameraFrame  # the primary view
    mask: np.ndarray  # (H, W) bool, the detector's target pixels in ``frame``
    clearance_m: float = 0.005


def _geometric(g: GraspInput) -> GraspResult:
    return plan_grasp(g.points_m, g.table_z_m, g.gripper, g.frame, g.clearance_m)


# The learned planners (``dfgrasp.learned``) register themselves here: "learned" (GG-CNN) and
# "ranked" (a candidate ranker).
GRASP_PLANNERS: Registry = Registry("grasp planner", plugins="dfgrasp.grasp_planners")
GRASP_PLANNERS.add("geometric", _geometric)
DEFAULT_PLANNER = "geometric"  # until the learned planner is better (docs/learned_grasp.md)
