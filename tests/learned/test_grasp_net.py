"""The GG-CNN grasp network: training maps, rectangle geometry, training, the checkpoint."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dfgrasp.errors import ConfigError
from dfgrasp.learned import grasp_net as gn
from dfgrasp.learned.grasp_data import CROP_PX, cornell_corners
from dfgrasp.perception.grasp_learned import best_rect, inpaint, preprocess, run_net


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


def test_training_maps_paint_positives_only():
    rects = np.array([[150.0, 150.0, 0.5, 20.0, 90.0], [60.0, 60.0, 0.0, 20.0, 90.0]])
    maps = gn.training_maps(rects, np.array([True, False]))
    c = int(150 * gn.SCALE)
    assert maps[0, c, c] == 1.0 and maps[0, int(60 * gn.SCALE), int(60 * gn.SCALE)] == 0.0
    assert maps[1, c, c] == pytest.approx(np.cos(1.0)) and maps[2, c, c] == pytest.approx(np.sin(1.0))
    assert maps[3, c, c] == pytest.approx(90 / gn.WIDTH_NORM_PX)
    # the middle third along the opening: 30 px of 90 at crop scale, about 15 at the net's
    assert 10 < (maps[0] > 0).sum(axis=None) ** 0.5 * 2 < 60


def test_a_mirror_negates_sin_two_theta():
    x = np.zeros((1, 1, gn.NET_PX, gn.NET_PX), np.float32)
    y = gn.training_maps(np.array([[100.0, 120.0, 0.4, 20.0, 90.0]]), np.array([True]))[None]
    _, flipped = gn.flip(x, y, horizontal=True, vertical=False)
    col = int(100 * gn.SCALE)
    row = int(120 * gn.SCALE)
    assert flipped[0, 2, row, gn.NET_PX - 1 - col] == pytest.approx(-np.sin(0.8))


def test_inpainting_fills_holes_from_their_surroundings():
    depth = np.full((40, 40), 0.55, np.float32)
    depth[10:14, 10:14] = 0.0
    filled = inpaint(depth)
    assert filled[12, 12] == pytest.approx(0.55, abs=1e-3)
    assert (filled > 0).all()


def disk_scenes(count: int, rng: np.random.Generator):
    """Depth crops of a disk on a table, positives across the disk through its centre."""
    xs, rects, labels, owner = [], [], [], []
    yy, xx = np.mgrid[:CROP_PX, :CROP_PX]
    for i in range(count):
        cx, cy, r = rng.uniform(90, 210), rng.uniform(90, 210), rng.uniform(25, 45)
        depth = np.full((CROP_PX, CROP_PX), 0.55, np.float32)
        depth[(xx - cx) ** 2 + (yy - cy) ** 2 < r * r] = 0.50
        xs.append(preprocess(depth)[None])
        for theta in rng.uniform(-np.pi / 2, np.pi / 2, 4):
            rects.append([cx, cy, theta, 20.0, 2 * r + 10])
            labels.append(True)
            owner.append(i)
    return np.stack(xs), np.array(rects), np.array(labels), np.array(owner)


def test_a_few_epochs_lower_the_loss():
    x, rects, labels, owner = disk_scenes(16, np.random.default_rng(0))
    y = np.stack([gn.training_maps(rects[owner == i], labels[owner == i]) for i in range(len(x))])
    model, losses = gn.fit(x, y, gn.GraspTrainConfig(lr=3e-3), epochs=6)
    assert losses[-1] < 0.85 * losses[0], losses  # 1.36 to 1.03 when measured


def test_training_twice_gives_the_same_weights():
    x, rects, labels, owner = disk_scenes(8, np.random.default_rng(1))
    y = np.stack([gn.training_maps(rects[owner == i], labels[owner == i]) for i in range(len(x))])
    a = gn.fit(x, y, gn.GraspTrainConfig(seed=3), epochs=1)[0].state_dict()
    b = gn.fit(x, y, gn.GraspTrainConfig(seed=3), epochs=1)[0].state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_ggcnn_size_and_shape():
    from dfgrasp.learned.models import parameter_count

    model = gn.build_ggcnn(gn.GraspTrainConfig())
    assert parameter_count(model) == 30_812  # GG-CNN's 62,036 less 3/4 of its last layer
    out = model(torch.zeros(2, 1, gn.NET_PX, gn.NET_PX))
    assert out.shape == (2, 4, gn.NET_PX, gn.NET_PX)


def test_checkpoint_round_trip(tmp_path):
    cfg = gn.GraspTrainConfig(seed=5)
    torch.manual_seed(5)
    model = gn.build_ggcnn(cfg).eval()
    path = gn.save(tmp_path / "grasp.pt", model, cfg, {"command": "test"})
    loaded, payload = gn.load(path)
    x = torch.randn(1, 1, gn.NET_PX, gn.NET_PX)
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
    maps = np.zeros((4, gn.NET_PX, gn.NET_PX), np.float32)
    maps[0, 10, 10] = 5.0  # the best pixel overall, outside the mask
    maps[0, 100, 80] = 1.0
    maps[2] = 90.0
    mask = np.zeros((CROP_PX, CROP_PX), bool)
    mask[180:220, 140:180] = True
    rect, q = best_rect(maps, mask, 20.0)
    assert q == 1.0 and rect[:2] == pytest.approx([(80 + 0.5) / gn.SCALE, (100 + 0.5) / gn.SCALE])
    assert rect[3] == 20.0 and rect[4] == 90.0


def test_run_net_returns_smoothed_maps():
    model = gn.build_ggcnn(gn.GraspTrainConfig()).eval()
    maps = run_net(model, np.zeros((gn.NET_PX, gn.NET_PX), np.float32))
    assert maps.shape == (4, gn.NET_PX, gn.NET_PX)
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
