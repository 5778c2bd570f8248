"""The GG-CNN grasp network: training maps, rectangle geometry, training, the checkpoint."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dfgrasp.errors import ConfigError
from dfgrasp.learned import grasp_net as gn
from dfgrasp.learned import grasp_crop
from dfgrasp.learned.grasp_crop import (CROP_PX, HEIGHT_SCALE_M, CropView, best_rect, inpaint,
                                        preprocess, run_net)
from dfgrasp.learned.grasp_data import cornell_corners


def test_cornell_corners_put_the_opening_on_the_first_edge():
    corners = cornell_corners(np.array([100.0, 80.0, np.pi / 6, 20.0, 60.0]))
    first, second = corners[1] - corners[0], corners[2] - corners[1]
    assert np.linalg.norm(first) == pytest.approx(60, abs=0.01)
    assert np.linalg.norm(second) == pytest.approx(20, abs=0.01)
    assert gn.angle_gap(np.arctan2(first[1], first[0]), np.pi / 6) < 1e-4
    assert corners.mean(axis=0) == pytest.approx([100, 80], abs=1e-3)


def test_rectangle_metric():
    r = np.array([150.0, 150.0, 0.3, 20.0, 60.0])
    assert gn.rect_iou(r, r) == pytest.approx(1.0, abs=1e-3)
    assert gn.rect_iou(r, r + [200, 0, 0, 0, 0]) == 0.0
    assert gn.rect_correct(r, r[None] + [5, 0, np.radians(20), 0, 0])
    assert not gn.rect_correct(r, r[None] + [0, 0, np.radians(40), 0, 0])  # angle off by 40 deg
    assert gn.angle_gap(np.pi / 2 - 0.05, -np.pi / 2 + 0.05) == pytest.approx(0.1)


def test_training_maps_paint_positives():
    maps = gn.training_maps(np.array([[150.0, 150.0, 0.5, 20.0, 90.0]]))
    c = int(150 * grasp_crop.SCALE)
    assert maps[0, c, c] == 1.0 and maps[0, int(60 * grasp_crop.SCALE), int(60 * grasp_crop.SCALE)] == 0.0
    assert maps[1, c, c] == pytest.approx(np.cos(1.0)) and maps[2, c, c] == pytest.approx(np.sin(1.0))
    assert maps[3, c, c] == pytest.approx(90 / grasp_crop.WIDTH_NORM_PX)
    # the middle third along the opening: 30 px of 90 at crop scale, about 15 at the net's
    assert 10 < (maps[0] > 0).sum(axis=None) ** 0.5 * 2 < 60


def test_augmentation_moves_the_rectangles_with_the_crop():
    """A raised bar under its rectangle: after a random rotation, zoom, shift and mirror the
    painted positive lies on the bar and its angle is the bar's long axis (OpenCV minAreaRect)."""
    import cv2

    rect = np.array([[140.0, 160.0, 0.3, 24.0, 90.0]])
    x = (gn.training_maps(rect * [1, 1, 1, 2, 3])[0] > 0).astype(np.float32)[None]  # the bar
    rng = np.random.default_rng(4)
    for _ in range(8):
        img, maps = gn.augment(x, rect, gn.GraspTrainConfig(), rng)
        bar = img[0] > 0.5
        on = maps[0] > 0
        assert on.any() and bar[on].mean() > 0.97
        assert np.argwhere(on).mean(axis=0) == pytest.approx(np.argwhere(bar).mean(axis=0), abs=0.5)
        (_, _), (w, h), deg = cv2.minAreaRect(np.argwhere(bar)[:, ::-1].astype(np.float32))
        long_axis = np.radians(deg if w >= h else deg + 90)
        theta = 0.5 * np.arctan2(maps[2][on].mean(), maps[1][on].mean())
        assert gn.angle_gap(theta, long_axis) < np.radians(4)


def test_inpainting_fills_holes_from_their_surroundings():
    depth = np.full((40, 40), 0.55, np.float32)
    depth[10:14, 10:14] = 0.0
    filled = inpaint(depth, depth <= 0)
    assert filled[12, 12] == pytest.approx(0.55, abs=1e-3)
    assert (filled > 0).all()


def top_down_view():
    """A camera 0.55 m above the table looking straight down (GG-CNN's view)."""
    pose = np.eye(4)
    pose[:3, :3] = np.diag([1.0, -1.0, -1.0])
    pose[2, 3] = 0.55
    return CropView(0, 0, (625.0, 625.0, 150.0, 150.0), pose, 0.0)


def table_depth(frame, top: int, left: int, box_m: float = 0.0) -> np.ndarray:
    """The crop's z depth of a flat table (z = 0) seen through ``frame``, with a ``box_m`` high
    box over |x|, |y| < 3 cm."""
    k, pose = frame.intrinsics, frame.cam_to_world
    v, u = np.mgrid[top:top + CROP_PX, left:left + CROP_PX].astype(float)
    rays = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones_like(u)], axis=-1)
    world = rays @ pose[:3, :3].T
    z = -pose[2, 3] / world[..., 2]  # the ray's depth where it meets the table
    hit = pose[:3, 3] + world * z[..., None]
    on_box = (np.abs(hit[..., 0]) < 0.03) & (np.abs(hit[..., 1]) < 0.03)
    z_box = (box_m - pose[2, 3]) / world[..., 2]  # where it meets the box's top
    return np.where(on_box & (box_m > 0), z_box, z).astype(np.float32)


def test_the_input_is_the_height_above_the_table_through_an_oblique_view():
    """Regression: the input was depth below the crop's median, which through the 55-degree
    view is the table's slope (over 1 unit across the crop) and hides a 4 cm box on it."""
    frame = oblique_frame()
    top, left = 90, 170
    view = CropView.of(frame, (top, left), 0.0)
    table = preprocess(table_depth(frame, top, left), view)
    assert np.abs(table).max() < 0.01
    boxed = preprocess(table_depth(frame, top, left, 0.04), view)
    assert boxed.max() == pytest.approx(0.04 / HEIGHT_SCALE_M, abs=0.01)
    old = (np.median(table_depth(frame, top, left)) - table_depth(frame, top, left)) / 0.1
    assert old.max() - old.min() > 1.0  # what the first version fed the network


def disk_scenes(count: int, rng: np.random.Generator):
    """Height crops of a disk on a table, positives across the disk through its centre."""
    xs, positives = [], []
    yy, xx = np.mgrid[:CROP_PX, :CROP_PX]
    for _ in range(count):
        cx, cy, r = rng.uniform(90, 210), rng.uniform(90, 210), rng.uniform(25, 45)
        depth = np.full((CROP_PX, CROP_PX), 0.55, np.float32)
        depth[(xx - cx) ** 2 + (yy - cy) ** 2 < r * r] = 0.50
        xs.append(preprocess(depth, top_down_view())[None])
        positives.append(np.array([[cx, cy, t, 20.0, 2 * r + 10]
                                   for t in rng.uniform(-np.pi / 2, np.pi / 2, 4)]))
    return np.stack(xs), positives


def test_a_few_epochs_lower_the_loss():
    x, positives = disk_scenes(16, np.random.default_rng(0))
    model, losses = gn.fit(x, positives, gn.GraspTrainConfig(lr=3e-3), epochs=12)
    # augmented batches are noisy: the last three epochs against the first three
    assert np.mean(losses[-3:]) < 0.9 * np.mean(losses[:3]), losses  # 1.79 to 1.46 measured


def test_training_twice_gives_the_same_weights():
    x, positives = disk_scenes(8, np.random.default_rng(1))
    a = gn.fit(x, positives, gn.GraspTrainConfig(seed=3), epochs=1)[0].state_dict()
    b = gn.fit(x, positives, gn.GraspTrainConfig(seed=3), epochs=1)[0].state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_ggcnn_size_and_shape():
    from dfgrasp.learned.models import parameter_count

    model = gn.build_ggcnn(gn.GraspTrainConfig())
    assert parameter_count(model) == 30_812  # GG-CNN's 62,036 less 3/4 of its last layer
    out = model(torch.zeros(2, 1, grasp_crop.NET_PX, grasp_crop.NET_PX))
    assert out.shape == (2, 4, grasp_crop.NET_PX, grasp_crop.NET_PX)


def test_checkpoint_round_trip(tmp_path):
    cfg = gn.GraspTrainConfig(seed=5)
    torch.manual_seed(5)
    model = gn.build_ggcnn(cfg).eval()
    path = gn.save(tmp_path / "grasp.pt", model, cfg, {"command": "test"})
    loaded, payload = gn.load(path)
    x = torch.randn(1, 1, grasp_crop.NET_PX, grasp_crop.NET_PX)
    with torch.no_grad():
        assert torch.equal(model(x), loaded(x))
    assert payload["command"] == "test" and payload["input"] == gn.input_spec()


def test_missing_or_foreign_checkpoint_names_the_rebuild_command(tmp_path):
    with pytest.raises(ConfigError, match="bench dataset grasp .*bench train grasp"):
        gn.load(tmp_path / "none.pt")
    torch.save({"format": 99}, tmp_path / "old.pt")
    with pytest.raises(ConfigError, match="format 99"):
        gn.load(tmp_path / "old.pt")


def test_best_rect_stays_inside_the_target_mask():
    maps = np.zeros((4, grasp_crop.NET_PX, grasp_crop.NET_PX), np.float32)
    maps[0, 10, 10] = 5.0  # the best pixel overall, outside the mask
    maps[0, 100, 80] = 1.0
    maps[2] = 90.0
    mask = np.zeros((CROP_PX, CROP_PX), bool)
    mask[180:220, 140:180] = True
    rect, q = best_rect(maps, mask, 20.0)
    assert q == 1.0 and rect[:2] == pytest.approx([(80 + 0.5) / grasp_crop.SCALE, (100 + 0.5) / grasp_crop.SCALE])
    assert rect[3] == 20.0 and rect[4] == 90.0


def test_run_net_returns_smoothed_maps():
    model = gn.build_ggcnn(gn.GraspTrainConfig()).eval()
    maps = run_net(model, np.zeros((grasp_crop.NET_PX, grasp_crop.NET_PX), np.float32))
    assert maps.shape == (4, grasp_crop.NET_PX, grasp_crop.NET_PX)
    assert np.abs(maps[1]).max() <= np.pi / 2 + 1e-6


def oblique_frame():
    """The tabletop's primary view: 0.55 m from the workspace, looking 55 degrees down."""
    from dfgrasp.types import CameraFrame, CameraIntrinsics

    pos, target = np.array([0.32, 0.0, 0.45]), np.array([0.0, 0.0, 0.03])
    forward = (target - pos) / np.linalg.norm(target - pos)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    pose = np.eye(4)
    pose[:3, :3] = np.stack([right, np.cross(forward, right), forward], axis=1)
    pose[:3, 3] = pos
    k = CameraIntrinsics(640, 480, 625.0, 625.0, 319.5, 239.5)
    return CameraFrame("primary", np.zeros((480, 640, 3), np.uint8), np.zeros((480, 640), np.float32),
                       np.zeros((480, 640), np.int32), k, pose)


def test_a_rectangle_maps_back_to_its_pinch_through_the_oblique_view():
    """Regression: the learned planner took the pinch centre from the surface seen at the
    rectangle's centre pixel (25 mm nearer the camera than the pinch on an apple) and
    the yaw from rotating the image direction (11 degrees off at 45 degrees in the image)."""
    from dfgrasp.learned.grasp_data import image_to_world_yaw, pixel_on_plane
    from dfgrasp.perception.grasp import grasp_rect
    from dfgrasp.sim.gripper import GRIPPER
    from dfgrasp.types import GraspPose

    frame = oblique_frame()
    for yaw in np.linspace(-1.5, 1.5, 7):
        pose = GraspPose((0.01, -0.02, 0.05), float(yaw), 0.06, 0.01)
        g = grasp_rect(pose, GRIPPER, frame)
        point = pixel_on_plane(frame, g.x_px, g.y_px, 0.05)
        assert point == pytest.approx([0.01, -0.02, 0.05], abs=1e-9)
        back = image_to_world_yaw(frame, g.theta_rad, g.x_px, g.y_px, 0.05)
        assert gn.angle_gap(back, yaw) < 1e-6
