"""The learned grasp planner's crop: the depth square around the target, the network's input
made from it, and the network's output maps read back as a rectangle (GG-CNN's pre- and
post-processing; see ``grasp_planner``). Training (``grasp_net``), the dataset
(``grasp_data``) and the planner all read crops through this module."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from dfgrasp.types import CameraFrame

CROP_PX = 300
NET_PX = 150
SCALE = NET_PX / CROP_PX
WIDTH_NORM_PX = 150.0  # opening in crop pixels / this = the width map (GG-CNN's 150)
HEIGHT_SCALE_M = 0.2  # network input: height above the table in these units, clipped to [-1, 1]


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
    h = inpaint(height_above_table(crop_m, view), crop_m <= 0)
    h = cv2.resize(h, (NET_PX, NET_PX), interpolation=cv2.INTER_AREA)
    return np.clip(h / HEIGHT_SCALE_M, -1.0, 1.0).astype(np.float32)


def run_net(model, net_input: np.ndarray) -> np.ndarray:
    """(4, NET_PX, NET_PX) smoothed maps: quality, angle (rad), opening (crop px), raw quality."""
    import torch  # optional heavy dependency: loaded with the first crop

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
    out = np.zeros(shape, np.float32)
    full = cv2.resize(q, (CROP_PX, CROP_PX), interpolation=cv2.INTER_LINEAR)
    h, w = out[top:top + CROP_PX, left:left + CROP_PX].shape
    out[top:top + h, left:left + w] = full[:h, :w]
    return out


def crop_box(mask: np.ndarray, size: int = CROP_PX) -> tuple[int, int]:
    """Top-left (row, col) of the ``size`` square centred on ``mask``'s pixels, kept inside."""
    rows, cols = np.nonzero(mask)
    h, w = mask.shape
    top = int(np.clip(round(rows.mean()) - size // 2, 0, max(h - size, 0)))
    left = int(np.clip(round(cols.mean()) - size // 2, 0, max(w - size, 0)))
    return top, left


def crop_of(frame: CameraFrame, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
    """The ``CROP_PX`` depth and mask squares around the target, and their top-left pixel."""
    top, left = crop_box(mask)
    depth = np.zeros((CROP_PX, CROP_PX), np.float32)
    sub = np.zeros((CROP_PX, CROP_PX), bool)
    piece = frame.depth_m[top:top + CROP_PX, left:left + CROP_PX]
    depth[:piece.shape[0], :piece.shape[1]] = piece
    sub[:piece.shape[0], :piece.shape[1]] = mask[top:top + CROP_PX, left:left + CROP_PX]
    return depth, sub, (top, left)
