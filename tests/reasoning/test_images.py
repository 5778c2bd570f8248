"""The image a vision method sends: the camera's pixels around the box, at the asked size, and
a clear error for every input that cannot give one."""

from __future__ import annotations

import hashlib

import cv2
import numpy as np
import pytest

from dfgrasp.errors import ConfigError, PerceptionError
from dfgrasp.reasoning import images
from dfgrasp.reasoning.images import target_image

H, W = 120, 160
RGB = np.random.default_rng(0).integers(0, 256, (H, W, 3), dtype=np.uint8)


def decoded(image) -> np.ndarray:
    return cv2.cvtColor(cv2.imdecode(np.frombuffer(image.png, np.uint8), cv2.IMREAD_COLOR),
                        cv2.COLOR_BGR2RGB)


def test_at_its_own_size_the_crop_is_the_box_and_its_margin_pixel_for_pixel():
    # a 40 x 20 px box: 4 px of margin (10% of its longer side) on every side, 48 x 28 px
    image = target_image(RGB, (10.0, 20.0, 50.0, 40.0), long_side_px=64)
    assert (image.width, image.height) == (64, 37)
    exact = target_image(RGB, (10.0, 20.0, 50.0, 40.0), long_side_px=images.MIN_LONG_SIDE_PX)
    raw = RGB[16:44, 6:54]
    assert raw.shape[:2] == (28, 48)
    assert (exact.width, exact.height) == (64, 37)
    resized = cv2.resize(raw, (64, 37), interpolation=cv2.INTER_LINEAR)
    np.testing.assert_array_equal(decoded(exact), resized)  # PNG: what was made is what is sent
    assert image.sha256 == hashlib.sha256(image.png).hexdigest() and image.png[:4] == b"\x89PNG"


@pytest.mark.parametrize(("box", "size"), [
    ((10.0, 20.0, 50.0, 40.0), (512, 299)),  # wide: scaled up to 512 across
    # tall: 40 x 115 px once its margin is cut at the image's top edge (10 px above y0 = 5)
    ((70.0, 5.0, 90.0, 105.0), (178, 512)),
    ((0.0, 0.0, 160.0, 120.0), (512, 384)),  # the whole frame
])
def test_the_long_side_is_the_asked_size_and_the_short_side_in_proportion(box, size):
    image = target_image(RGB, box)
    assert (image.width, image.height) == size
    assert decoded(image).shape == (size[1], size[0], 3)


def test_a_large_crop_is_scaled_down_by_area():
    big = np.random.default_rng(1).integers(0, 256, (1200, 1600, 3), dtype=np.uint8)
    image = target_image(big, (0.0, 0.0, 1600.0, 1200.0), long_side_px=400)
    expected = cv2.resize(big, (400, 300), interpolation=cv2.INTER_AREA)
    np.testing.assert_array_equal(decoded(image), expected)


@pytest.mark.parametrize(("rgb", "box", "error", "message"), [
    (RGB, None, PerceptionError, "no detection box of the target"),
    (RGB, (50.0, 20.0, 50.0, 40.0), PerceptionError, r"is empty; a box is \(x0, y0, x1, y1\)"),
    (RGB, (10.0, 20.0, float("nan"), 40.0), PerceptionError, "is empty"),
    (RGB, (400.0, 300.0, 500.0, 400.0), PerceptionError, "lies outside the 160x120 camera image"),
    (RGB.astype(np.float32), (10.0, 20.0, 50.0, 40.0), PerceptionError,
     r"must be an \(H, W, 3\) uint8 RGB array, got ndarray float32 \(120, 160, 3\)"),
    (RGB[..., 0], (10.0, 20.0, 50.0, 40.0), PerceptionError, r"got ndarray uint8 \(120, 160\)"),
    (RGB[:0], (10.0, 20.0, 50.0, 40.0), PerceptionError, r"\(0, 160, 3\)"),
])
def test_inputs_that_give_no_image_are_refused_with_what_is_valid(rgb, box, error, message):
    with pytest.raises(error, match=message):
        target_image(rgb, box)


@pytest.mark.parametrize("size", [63, 2049, 512.0, True])
def test_a_size_out_of_range_is_refused(size):
    with pytest.raises(ConfigError, match="image_px must be a whole number of pixels from 64 "
                                          "to 2048"):
        target_image(RGB, (10.0, 20.0, 50.0, 40.0), long_side_px=size)


def test_a_png_larger_than_the_apis_take_is_refused(monkeypatch):
    monkeypatch.setattr(images, "MAX_IMAGE_BYTES", 1000)
    with pytest.raises(ConfigError, match=r"the 512x384 px crop is 0\.\d MiB as PNG; the APIs "
                                          r"take at most 0 MiB per image: lower "
                                          r"\[method_settings\] image_px \(now 512\)"):
        target_image(RGB, (0.0, 0.0, 160.0, 120.0))
