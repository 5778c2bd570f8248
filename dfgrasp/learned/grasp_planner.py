"""The learned grasp planner: GG-CNN over the primary view's depth crop around the target.

Preprocessing as GG-CNN's, for an oblique camera: each pixel of the ``CROP_PX`` square around
the detected target becomes the height above the table of the surface it sees (its depth
unprojected through the view's camera), the D435 model's holes (depth 0) are inpainted with
OpenCV (Navier-Stokes), and the square is resized to the network's ``NET_PX`` (area
interpolation), in units of ``HEIGHT_SCALE_M`` clipped to [-1, 1]. GG-CNN's camera looks
straight down, where depth below the crop's median is that height; the primary view here looks
55 degrees down, where the table's own depth spans 0.21 m across a crop (the median over the
first dataset's crops, 1st to 99th percentile) and the first version's input (depth below the
median in units of 0.1 m, clipped to [-1, 1]) showed the table's slope, not the produce. The
output maps are smoothed with OpenCV's Gaussian (quality sigma 2, angle and width sigma 1,
GG-CNN's post-processing); the best quality inside the detected target mask gives the rectangle. The pad height is the geometric
planner's (half the bulk's height); the rectangle's centre and pinch axis become the pose where
their rays meet the horizontal plane at that height (the training rectangles are the poses'
projections, and the primary view looks 55 degrees down: the surface seen at the centre pixel
lies 25 mm nearer the camera than the pinch centre on an apple, 9 mm on a strawberry). The
opening is what the cloud's column along the pinch needs plus the clearance (``rect_pose``).
"""

from __future__ import annotations

import functools

import numpy as np

from dfgrasp.geometry import pinch_at, wrap_half_turn
from dfgrasp.learned.grasp_crop import (CropView, best_rect, crop_of, preprocess, quality_image,
                                        run_net)
from dfgrasp.learned.grasp_data import image_to_world_yaw, pixel_on_plane
from dfgrasp.learned.volume_model import deterministic
from dfgrasp.perception.grasp import (GRASP_PLANNERS, GraspInput, GraspResult, grasp_height_z,
                                      grasp_rect)
from dfgrasp.types import CameraFrame, GraspPose, GripperSpec

MIN_QUALITY = 0.1  # a best pixel below this: no grasp


def _model(path: str | None):
    """The network of ``path`` (None: the packaged one or ``$DFGRASP_GRASP_CHECKPOINT``'s)."""
    from dfgrasp.learned.grasp_net import checkpoint_path

    return _loaded(str(checkpoint_path()) if path is None else str(path))


@functools.lru_cache(maxsize=2)
def _loaded(path: str):
    """The network, loaded once per process; inference runs on one torch thread, as the
    learned volume estimators' does (a worker process is one core's job: torch's own default,
    a thread per core in each of two workers, oversubscribes a 2-core machine)."""
    from dfgrasp.learned.grasp_net import load  # deferred: imports torch

    deterministic(1)
    return load(path)[0]


def plan_learned(points_m: np.ndarray, table_z_m: float, gripper: GripperSpec,
                 frame: CameraFrame, mask: np.ndarray, clearance_m: float = 0.005,
                 checkpoint: str | None = None):
    """A top-down pinch from the network, or the reason there is none (a ``GraspResult``).
    ``table_z_m`` also places the crop's pixels above the table (the network's input)."""
    depth, sub, (top, left) = crop_of(frame, mask)
    if not (depth[sub] > 0).any():
        return GraspResult(None, None, "the depth crop around the target has no valid depth")
    maps = run_net(_model(checkpoint), preprocess(depth, CropView.of(frame, (top, left), table_z_m)))
    jaw_px = gripper.pad_size_m[0] * frame.intrinsics.fx / float(np.median(depth[sub & (depth > 0)]))
    best = best_rect(maps, sub, jaw_px)
    if best is None or best[1] < MIN_QUALITY:
        q = float("nan") if best is None else best[1]
        return GraspResult(None, None, f"the learned planner's best quality on the target is "
                                       f"{q:.2f}, below {MIN_QUALITY}")
    quality = quality_image(maps[0], mask.shape, top, left)
    pose, why = rect_pose(best[0], (top, left), points_m, table_z_m, gripper, frame, clearance_m)
    if pose is None:
        return GraspResult(None, None, why, quality)
    return GraspResult(grasp_rect(pose, gripper, frame), pose, quality=quality)


def rect_pose(rect: np.ndarray, origin: tuple[int, int], points_m: np.ndarray, table_z_m: float,
              gripper: GripperSpec, frame: CameraFrame,
              clearance_m: float = 0.005) -> tuple[GraspPose | None, str]:
    """The top-down pinch of a (x, y, theta, h, w) rectangle in crop pixels (the crop's
    top-left pixel ``origin``) over the fused target cloud, or None and why there is none.
    The opening is what the cloud's column along the pinch needs plus the clearance, as the
    labels' pinches opened: the network's opening (``w``) is not used. Regression: the first
    planner opened to the larger of the two, and on held-out berries the width map asked for
    54 to 62 mm where 27 to 34 mm held; opened that wide, the pads never both touched."""
    top, left = origin
    z = grasp_height_z(points_m, table_z_m, gripper)
    u, v = float(rect[0]) + left, float(rect[1]) + top
    point = pixel_on_plane(frame, u, v, z)
    yaw = wrap_half_turn(image_to_world_yaw(frame, float(rect[2]), u, v, z))
    pad_w, pad_h = gripper.pad_size_m
    centre, span, width = pinch_at(points_m, point[:2], yaw, z, pad_w / 2, pad_h / 2)
    if not np.isfinite(span):
        return None, "the learned pinch line misses the target's cloud"
    opening = span + 2 * clearance_m  # as the labels' pinches opened, not the width map's
    if opening > gripper.max_opening_m:
        return None, (f"the learned pinch needs {opening * 1000:.0f} mm; the gripper opens "
                      f"{gripper.max_opening_m * 1000:.0f} mm")
    return GraspPose((float(centre[0]), float(centre[1]), float(z)), float(yaw), float(opening),
                     float(width)), ""


@GRASP_PLANNERS.register("learned")
def _learned(g: GraspInput) -> GraspResult:
    return plan_learned(g.points_m, g.table_z_m, g.gripper, g.frame, g.mask, g.clearance_m)
