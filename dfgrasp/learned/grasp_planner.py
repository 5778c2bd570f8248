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
from dataclasses import dataclass

import numpy as np

from dfgrasp.geometry import pinch_at, wrap_half_turn
from dfgrasp.learned.grasp_data import CROP_PX, crop_box, image_to_world_yaw, pixel_on_plane
from dfgrasp.learned.volume_model import deterministic
from dfgrasp.perception.grasp import GRASP_PLANNERS, GraspInput, GraspResult, grasp_height_z, grasp_rect
from dfgrasp.types import CameraFrame, GraspPose, GripperSpec

HEIGHT_SCALE_M = 0.2  # network input: height above the table in these units, clipped to [-1, 1]
MIN_QUALITY = 0.1  # a best pixel below this: no grasp


@dataclass(frozen=True)
class CropView:
    """Where a depth crop sits: its top-left pixel in the view, the view's camera, the table."""

    top: int
    left: int
    intrinsics: tuple[float, float, float, float]  # fx, fy, cx, cy
    cam_to_world: np.ndarray  # (4, 4)
    table_z_m: float

    @classmethod
    def of(cls, frame: CameraFrame, origin: tuple[int, int], table_z_m: float) -> CropView:
        k = frame.intrinsics
        return cls(int(origin[0]), int(origin[1]), (k.fx, k.fy, k.cx, k.cy),
                   np.asarray(frame.cam_to_world, float), float(table_z_m))


def height_above_table(crop_m: np.ndarray, view: CropView) -> np.ndarray:
    """(H, W) float32 height above the table of the surface each crop pixel sees (its depth
    unprojected through the view's camera); 0 at the holes (depth 0)."""
    fx, fy, cx, cy = view.intrinsics
    rows, cols = np.indices(crop_m.shape, dtype=np.float64)
    z = crop_m.astype(np.float64)
    world_z = (view.cam_to_world[2, :3] @ np.stack([(cols + view.left - cx) / fx * z,
                                                    (rows + view.top - cy) / fy * z, z]
                                                   ).reshape(3, -1)).reshape(z.shape)
    height = world_z + view.cam_to_world[2, 3] - view.table_z_m
    return np.where(crop_m > 0, height, 0.0).astype(np.float32)


def inpaint(values: np.ndarray, holes: np.ndarray) -> np.ndarray:
    """Fill the ``holes`` ((H, W) bool) of ``values`` from their surroundings (OpenCV
    Navier-Stokes on the values scaled to [-1, 1])."""
    import cv2

    if not holes.any():
        return values.astype(np.float32)
    d = cv2.copyMakeBorder(np.where(holes, 0, values).astype(np.float32), 1, 1, 1, 1,
                           cv2.BORDER_DEFAULT)
    m = cv2.copyMakeBorder(holes.astype(np.uint8), 1, 1, 1, 1, cv2.BORDER_DEFAULT)
    scale = float(np.abs(d).max()) or 1.0
    filled = cv2.inpaint(d / scale, m, 1, cv2.INPAINT_NS)
    return filled[1:-1, 1:-1] * scale


def preprocess(crop_m: np.ndarray, view: CropView) -> np.ndarray:
    """(CROP_PX, CROP_PX) depth with holes -> (NET_PX, NET_PX) float32 network input: the
    height above the table (holes inpainted) resized to the network's square."""
    import cv2

    from dfgrasp.learned.grasp_net import NET_PX

    h = inpaint(height_above_table(crop_m, view), crop_m <= 0)
    h = cv2.resize(h, (NET_PX, NET_PX), interpolation=cv2.INTER_AREA)
    return np.clip(h / HEIGHT_SCALE_M, -1.0, 1.0).astype(np.float32)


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
