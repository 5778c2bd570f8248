"""The learned grasp planner: GG-CNN over the primary view's depth crop around the target.

Preprocessing as GG-CNN's: the D435 model's holes (depth 0) are inpainted with OpenCV
(Navier-Stokes), the ``CROP_PX`` square around the detected target is resized to the network's
``NET_PX`` (area interpolation), and depth becomes height above the crop's median (the table)
in units of ``DEPTH_SCALE_M``, clipped to [-1, 1]. The output maps are smoothed with OpenCV's
Gaussian (quality sigma 2, angle and width sigma 1, GG-CNN's post-processing); the best
quality inside the detected target mask gives the rectangle. The pad height is the geometric
planner's (half the bulk's height); the rectangle's centre and pinch axis become the pose where
their rays meet the horizontal plane at that height (the training rectangles are the poses'
projections, and the primary view looks 55 degrees down: the surface seen at the centre pixel
lies 25 mm nearer the camera than the pinch centre on an apple, 9 mm on a strawberry). The
opening is the network's, never below what the cloud's column needs plus the clearance.
"""

from __future__ import annotations

import functools

import numpy as np

from dfgrasp.learned.grasp_data import CROP_PX, crop_box
from dfgrasp.types import CameraFrame, GraspPose, GripperSpec

DEPTH_SCALE_M = 0.1
MIN_QUALITY = 0.1  # a best pixel below this: no grasp


def inpaint(depth_m: np.ndarray) -> np.ndarray:
    """Fill the zero-depth holes (OpenCV Navier-Stokes on the depth scaled to [-1, 1])."""
    import cv2

    holes = (depth_m <= 0).astype(np.uint8)
    if not holes.any():
        return depth_m.astype(np.float32)
    d = cv2.copyMakeBorder(depth_m.astype(np.float32), 1, 1, 1, 1, cv2.BORDER_DEFAULT)
    m = cv2.copyMakeBorder(holes, 1, 1, 1, 1, cv2.BORDER_DEFAULT)
    scale = float(np.abs(d).max())
    filled = cv2.inpaint(d / scale, m, 1, cv2.INPAINT_NS)
    return filled[1:-1, 1:-1] * scale


def preprocess(crop_m: np.ndarray) -> np.ndarray:
    """(CROP_PX, CROP_PX) depth with holes -> (NET_PX, NET_PX) float32 network input."""
    import cv2

    from dfgrasp.learned.grasp_net import NET_PX

    d = cv2.resize(inpaint(crop_m), (NET_PX, NET_PX), interpolation=cv2.INTER_AREA)
    return np.clip((np.median(d) - d) / DEPTH_SCALE_M, -1.0, 1.0).astype(np.float32)


def run_net(model, net_input: np.ndarray) -> np.ndarray:
    """(4, NET_PX, NET_PX) smoothed maps: quality, angle (rad), opening (crop px), raw quality."""
    import cv2
    import torch

    from dfgrasp.learned.grasp_net import WIDTH_NORM_PX

    with torch.inference_mode():
        out = model(torch.from_numpy(net_input)[None, None])[0].numpy()
    q = cv2.GaussianBlur(out[0], (0, 0), 2.0)
    angle = 0.5 * np.arctan2(cv2.GaussianBlur(out[2], (0, 0), 1.0),
                             cv2.GaussianBlur(out[1], (0, 0), 1.0))
    width = cv2.GaussianBlur(out[3], (0, 0), 1.0) * WIDTH_NORM_PX
    return np.stack([q, angle, width, out[0]])


def best_rect(maps: np.ndarray, mask_crop: np.ndarray,
              h_px: float) -> tuple[np.ndarray, float] | None:
    """The (x, y, theta, h, w) crop-pixel rectangle at the best quality inside the target
    mask (resized to the maps) and that quality; None when the mask misses the maps.
    ``h_px``: the jaw's size in the image (the network predicts no jaw size)."""
    import cv2

    from dfgrasp.learned.grasp_net import NET_PX, SCALE

    inside = cv2.resize(mask_crop.astype(np.uint8), (NET_PX, NET_PX),
                        interpolation=cv2.INTER_NEAREST).astype(bool)
    if not inside.any():
        return None
    q = np.where(inside, maps[0], -np.inf)
    r, c = np.unravel_index(int(np.argmax(q)), q.shape)
    w = float(maps[2, r, c])
    return np.array([(c + 0.5) / SCALE, (r + 0.5) / SCALE, maps[1, r, c], h_px, w]), float(q[r, c])


def quality_image(q: np.ndarray, shape: tuple[int, int], top: int, left: int) -> np.ndarray:
    """The (NET_PX, NET_PX) quality map placed back into a (H, W) image (0 outside the crop)."""
    import cv2

    out = np.zeros(shape, np.float32)
    full = cv2.resize(q, (CROP_PX, CROP_PX), interpolation=cv2.INTER_LINEAR)
    h, w = out[top:top + CROP_PX, left:left + CROP_PX].shape
    out[top:top + h, left:left + w] = full[:h, :w]
    return out


@functools.lru_cache(maxsize=2)
def _model(path: str | None):
    from dfgrasp.learned.grasp_net import load

    return load(None if path is None else path)[0]


def crop_of(frame: CameraFrame, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
    """The ``CROP_PX`` depth and mask squares around the target, and their top-left pixel."""
    top, left = crop_box(mask)
    depth = np.zeros((CROP_PX, CROP_PX), np.float32)
    sub = np.zeros((CROP_PX, CROP_PX), bool)
    piece = frame.depth_m[top:top + CROP_PX, left:left + CROP_PX]
    depth[:piece.shape[0], :piece.shape[1]] = piece
    sub[:piece.shape[0], :piece.shape[1]] = mask[top:top + CROP_PX, left:left + CROP_PX]
    return depth, sub, (top, left)


def plan_learned(points_m: np.ndarray, table_z_m: float, gripper: GripperSpec,
                 frame: CameraFrame, mask: np.ndarray, clearance_m: float = 0.005,
                 checkpoint: str | None = None):
    """A top-down pinch from the network, or the reason there is none (a ``GraspResult``)."""
    from dfgrasp.geometry import pinch_at, wrap_half_turn
    from dfgrasp.learned.grasp_data import image_to_world_yaw, pixel_on_plane
    from dfgrasp.perception.cloud import to_camera
    from dfgrasp.perception.grasp import GraspResult, grasp_height_z, grasp_rect

    depth, sub, (top, left) = crop_of(frame, mask)
    if not (depth[sub] > 0).any():
        return GraspResult(None, None, "the depth crop around the target has no valid depth")
    maps = run_net(_model(checkpoint), preprocess(depth))
    jaw_px = gripper.pad_size_m[0] * frame.intrinsics.fx / float(np.median(depth[sub & (depth > 0)]))
    best = best_rect(maps, sub, jaw_px)
    if best is None or best[1] < MIN_QUALITY:
        q = float("nan") if best is None else best[1]
        return GraspResult(None, None, f"the learned planner's best quality on the target is "
                                       f"{q:.2f}, below {MIN_QUALITY}")
    rect, _ = best
    quality = quality_image(maps[0], mask.shape, top, left)
    z = grasp_height_z(points_m, table_z_m, gripper)
    u, v = float(rect[0]) + left, float(rect[1]) + top
    point = pixel_on_plane(frame, u, v, z)
    yaw = wrap_half_turn(image_to_world_yaw(frame, float(rect[2]), u, v, z))
    pad_w, pad_h = gripper.pad_size_m
    centre, span, width = pinch_at(points_m, point[:2], yaw, z, pad_w / 2, pad_h / 2)
    if not np.isfinite(span):
        return GraspResult(None, None, "the learned pinch line misses the target's cloud",
                           quality)
    range_m = float(to_camera(point[None], frame.cam_to_world)[0, 2])
    net_opening = float(rect[4]) * range_m / frame.intrinsics.fx
    opening = max(net_opening, span + 2 * clearance_m)
    if opening > gripper.max_opening_m:
        return GraspResult(None, None, f"the learned pinch needs {opening * 1000:.0f} mm; the "
                                       f"gripper opens {gripper.max_opening_m * 1000:.0f} mm",
                           quality)
    pose = GraspPose((float(centre[0]), float(centre[1]), float(z)), float(yaw), float(opening),
                     float(width))
    return GraspResult(grasp_rect(pose, gripper, frame), pose, quality=quality)
