"""The image a vision-language model is shown: the camera's RGB cut to the target's box.

``target_image(rgb, box_px, long_side_px)`` takes the primary view's RGB exactly as the
benchmark rendered it (no segmentation colours, masks or drawings on it), cuts out the
detector's box of the target widened by ``MARGIN`` of its longer side on every side (so the
item's outline and a little of the table around it are in view), and scales it to
``long_side_px`` on its long side, the short side in proportion (down with area averaging,
up bilinearly: the same pixel size for every provider, whatever the camera's resolution).
It is sent as PNG, lossless, so a server sees exactly these pixels.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from dfgrasp.errors import ConfigError, PerceptionError
from dfgrasp.types import PromptImage

MARGIN = 0.1  # of the box's longer side, added on every side
LONG_SIDE_PX = 512  # the default (``[method_settings] image_px``)
MIN_LONG_SIDE_PX, MAX_LONG_SIDE_PX = 64, 2048  # 2048: OpenAI scales larger images down to it
# Anthropic's limit per image, the lowest of the APIs the clients speak (OpenAI: 20 MB)
MAX_IMAGE_BYTES = 5 * 1024 * 1024


def target_image(rgb: np.ndarray, box_px: tuple[float, float, float, float] | None,
                 long_side_px: int = LONG_SIDE_PX) -> PromptImage:
    """The crop of ``rgb`` ((H, W, 3) uint8) around ``box_px`` (x0, y0, x1, y1), scaled to
    ``long_side_px`` on its long side, as PNG. PerceptionError for a missing or empty box or
    an image that is not RGB; ConfigError for a size out of range or a PNG too large to send."""
    if not (isinstance(long_side_px, int) and MIN_LONG_SIDE_PX <= long_side_px <= MAX_LONG_SIDE_PX):
        raise ConfigError(f"image_px must be a whole number of pixels from {MIN_LONG_SIDE_PX} to "
                          f"{MAX_LONG_SIDE_PX}, got {long_side_px!r}")
    if not (isinstance(rgb, np.ndarray) and rgb.dtype == np.uint8 and rgb.ndim == 3
            and rgb.shape[2] == 3 and rgb.shape[0] > 0 and rgb.shape[1] > 0):
        shape = getattr(rgb, "shape", None)
        raise PerceptionError(f"the camera image must be an (H, W, 3) uint8 RGB array, got "
                              f"{type(rgb).__name__} {getattr(rgb, 'dtype', '')} {shape}")
    x0, y0, x1, y1 = _crop_box(rgb.shape[1], rgb.shape[0], box_px)
    crop = rgb[y0:y1, x0:x1]
    scale = long_side_px / max(crop.shape[:2])
    size = (max(1, round(crop.shape[1] * scale)), max(1, round(crop.shape[0] * scale)))
    resized = cv2.resize(crop, size, interpolation=cv2.INTER_AREA if scale < 1
                         else cv2.INTER_LINEAR)
    ok, png = cv2.imencode(".png", cv2.cvtColor(resized, cv2.COLOR_RGB2BGR))
    if not ok:  # cv2 fails only on images it cannot hold; a uint8 RGB array it can
        raise PerceptionError(f"could not encode the {size[0]}x{size[1]} crop as PNG")
    data = png.tobytes()
    if len(data) > MAX_IMAGE_BYTES:
        raise ConfigError(f"the {size[0]}x{size[1]} px crop is {len(data) / 2**20:.1f} MiB as PNG; "
                          f"the APIs take at most {MAX_IMAGE_BYTES / 2**20:.0f} MiB per image: "
                          f"lower [method_settings] image_px (now {long_side_px})")
    return PromptImage(data, size[0], size[1])


def _crop_box(width: int, height: int,
              box_px: tuple[float, float, float, float] | None) -> tuple[int, int, int, int]:
    """Whole-pixel bounds of the box widened by MARGIN, clipped to the image."""
    if box_px is None:
        raise PerceptionError("perception gave no detection box of the target in the primary "
                              "view, so there is nothing to show the model")
    x0, y0, x1, y1 = (float(v) for v in box_px)
    if not all(math.isfinite(v) for v in (x0, y0, x1, y1)) or x1 <= x0 or y1 <= y0:
        raise PerceptionError(f"the detection box {box_px!r} is empty; a box is (x0, y0, x1, y1) "
                              "with x0 < x1 and y0 < y1, in pixels")
    pad = MARGIN * max(x1 - x0, y1 - y0)
    left, top = max(0, math.floor(x0 - pad)), max(0, math.floor(y0 - pad))
    right, bottom = min(width, math.ceil(x1 + pad)), min(height, math.ceil(y1 + pad))
    if right <= left or bottom <= top:
        raise PerceptionError(f"the detection box {box_px!r} lies outside the {width}x{height} "
                              "camera image")
    return left, top, right, bottom
