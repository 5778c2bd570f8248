"""Volume estimators: exact on synthetic clouds, and a box and a sphere recovered from renders."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from dfgrasp.perception import ESTIMATORS, PAPER_ESTIMATOR, perceive
from dfgrasp.perception.volume import gravity_box, hull_volume_to_table, oriented_box
from tests.perception.conftest import BOX_DIMS_M, SPHERE_DIAMETER_M


def _box_corners(dims: tuple[float, float, float], yaw: float, centre_xy: tuple[float, float]) -> np.ndarray:
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (0, 1)], dtype=float)
    local = signs * [dims[0] / 2, dims[1] / 2, dims[2]]
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    return local @ rot.T + [*centre_xy, 0.0]


def test_gravity_box_of_a_turned_box_is_that_box():
    pts = _box_corners((0.08, 0.05, 0.04), 0.7, (0.1, -0.05))
    box = gravity_box(pts[pts[:, 2] > 0], table_z_m=0.0)  # only the top corners: the table closes it
    assert sorted(box.extents_m) == pytest.approx(sorted((0.08, 0.05, 0.04)))
    assert box.center_m == pytest.approx((0.1, -0.05, 0.02))
    assert box.rotation[:, 2] == pytest.approx([0, 0, 1])


def test_gravity_box_footprint_is_the_minimum_area_rectangle():
    """OpenCV's minAreaRect picks the direction in float32; against trimesh's float64 rotating
    calipers the footprint area agrees to 1e-6 (measured: 1.1e-7 in volume, 7 nm in extents on
    52 clouds of generated produce against the float64 implementation it replaced), far below
    the millimetres a volume estimate is off by, and the box still encloses every point."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        yaw = rng.uniform(-np.pi, np.pi)
        c, s = np.cos(yaw), np.sin(yaw)
        local = rng.normal(size=(500, 3)) * rng.uniform(0.005, 0.05, 3)
        pts = np.abs(local) @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T + [0.45, -0.1, 0.7]
        box = gravity_box(pts, table_z_m=0.7)
        _, rect = trimesh.bounds.oriented_bounds_2D(pts[:, :2])
        assert box.extents_m[0] * box.extents_m[1] == pytest.approx(rect[0] * rect[1], rel=1e-6)
        local_box = (pts - box.center_m) @ box.rotation
        assert (np.abs(local_box) <= np.asarray(box.extents_m) / 2 + 1e-12).all()


def test_oriented_box_of_a_tilted_box_cloud_is_that_box():
    rng = np.random.default_rng(0)
    local = rng.uniform(-0.5, 0.5, (4000, 3)) * [0.09, 0.05, 0.02]
    c, s = np.cos(0.4), np.sin(0.4)
    tilt = np.array([[1, 0, 0], [0, c, -s], [0, s, c]]) @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    world = local @ tilt.T + [0.1, 0.0, 0.05]
    box = oriented_box(world)
    # open3d fits PCA axes to the hull, so the box encloses the cloud but is not the tightest.
    inside = np.abs((world - box.center_m) @ box.rotation) <= np.asarray(box.extents_m) / 2 + 1e-9
    assert inside.all()
    assert sorted(box.extents_m) == pytest.approx([0.02, 0.05, 0.09], rel=0.25)
    assert 1.0 <= box.volume_m3 / (0.02 * 0.05 * 0.09) < 1.35


def test_hull_to_table_of_a_box_top_is_the_box():
    pts = _box_corners((0.08, 0.05, 0.04), 0.3, (0.0, 0.0))
    assert hull_volume_to_table(pts[pts[:, 2] > 0], 0.0) == pytest.approx(0.08 * 0.05 * 0.04)


def test_registry_names_and_paper_default():
    names = ESTIMATORS.names()
    assert PAPER_ESTIMATOR == "obb" and names[0] == "obb"
    assert {"gravity-box-fused", "hull-fused", "carved"} <= set(names)


def test_gravity_box_recovers_a_box_within_5_percent(box_scene):
    _, obs = box_scene
    est = perceive(obs, estimators=("gravity-box-fused",)).volume("gravity-box-fused")
    assert sorted(est.box.extents_m) == pytest.approx(sorted(BOX_DIMS_M), rel=0.05)
    assert est.volume_m3 == pytest.approx(np.prod(BOX_DIMS_M), rel=0.05)


def test_gravity_box_recovers_a_sphere_within_5_percent(sphere_scene):
    _, obs = sphere_scene
    est = perceive(obs, estimators=("gravity-box-fused",)).volume("gravity-box-fused")
    assert est.box.extents_m == pytest.approx([SPHERE_DIAMETER_M] * 3, rel=0.05)


def test_single_view_box_sees_a_fraction_and_carving_the_whole(sphere_scene):
    scene, obs = sphere_scene
    p = perceive(obs)
    true_box = SPHERE_DIAMETER_M**3
    assert 0.25 < p.volume("obb").volume_m3 / true_box < 0.5  # docs/perception.md: 0.35 to 0.37
    assert p.volume("carved").volume_m3 == pytest.approx(scene.target.volume_m3, rel=0.08)
    assert p.volume("hull-fused").volume_m3 > scene.target.volume_m3  # the skirt under the sphere
    assert p.box is not None and p.volume("obb").box.volume_m3 == pytest.approx(p.box.volume_m3)
