"""The learned grasp planner: bad input, and the planner end to end in an episode."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dfgrasp.learned import grasp_planner as grasp_learned
from dfgrasp.perception.grasp import GRASP_PLANNERS, GraspInput
from dfgrasp.perception.pipeline import PerceptionConfig, perceive


def test_an_empty_depth_crop_is_no_grasp_with_its_reason(sphere_scene):
    _, obs = sphere_scene
    frame = obs.frames[0]
    mask = frame.segmentation == 1
    blank = dataclasses.replace(frame, depth_m=np.zeros_like(frame.depth_m))
    points = np.array([[0.0, 0.0, 0.02]] * 10)
    out = GRASP_PLANNERS.get("learned")(GraspInput(points, obs.table_z_m, obs.gripper, blank, mask))
    assert out.pose is None and out.reason == "the depth crop around the target has no valid depth"


def test_unknown_planner_is_refused_with_the_known_ones():
    from dfgrasp.bench.suite import PerceptionSettings, Suite
    from dfgrasp.errors import UnknownNameError

    with pytest.raises(UnknownNameError, match="geometric, learned"):
        Suite(perception=PerceptionSettings(grasp_planner="vmgnet"))


def test_learned_planner_plans_on_the_target(sphere_scene):
    """Perception with the packaged GG-CNN: a pose on the sphere, or no grasp with a reason."""
    scene, obs = sphere_scene
    p = perceive(obs, config=PerceptionConfig(grasp_planner="learned"))
    assert p.grasp is not None, p.no_grasp_reason
    com = scene.data.xipos[scene.target_body]
    assert np.linalg.norm(np.asarray(p.grasp.position_m[:2]) - com[:2]) < 0.03
    assert p.grasp.opening_m <= obs.gripper.max_opening_m


def test_the_learned_planner_infers_on_one_torch_thread():
    """As the learned volume estimators do: two workers on two cores, a thread each."""
    import torch

    before = torch.get_num_threads()
    grasp_learned._loaded.cache_clear()
    torch.set_num_threads(2)
    try:
        grasp_learned._model(None)
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)


def test_the_learned_planner_runs_in_an_episode(generated, tmp_path, monkeypatch):
    from dfgrasp.bench.results import read_rows
    from dfgrasp.bench.runner import run
    from dfgrasp.bench.suite import PerceptionSettings, Suite
    from dfgrasp.produce.store import write_meta
    from tests.bench.hermetic import copy_instances, offline_env

    offline_env(monkeypatch, tmp_path)
    calls = []
    real = grasp_learned.plan_learned
    monkeypatch.setattr(grasp_learned, "plan_learned",
                        lambda *a, **k: calls.append(1) or real(*a, **k))
    assets = tmp_path / "assets"
    for inst in copy_instances(generated, ["apple"], assets).values():
        force = 1.05 * inst.mass_kg * 9.81 / (2 * inst.friction)  # stand-in F_min: not measured
        write_meta(dataclasses.replace(inst, ref_force_n=force),
                   extra={"reference_force": {"force_n": force, "reason": "test stand-in"}})
    suite = Suite(name="learned-grasp", produce=("apple",), instances=1, methods=("oracle",),
                  perception=PerceptionSettings(grasp_planner="learned"))
    run(suite, tmp_path / "run", workers=1, progress=False, asset_root=assets)
    (row,) = read_rows(tmp_path / "run")
    assert calls, "the episode did not plan with the learned planner"
    assert row.outcome != "error", row


def test_the_pose_opens_as_the_labels_did_not_as_the_width_map_asks():
    """Regression: the pose opened to the larger of the network's opening and the cloud's
    column; on held-out berries the width map asked for 54 to 62 mm where 27 to 34 mm held,
    and opened that wide the pads never both touched. The rectangle's centre and axis place
    the pinch; its opening is the cloud's column plus the clearance."""
    from dfgrasp.perception.grasp import grasp_rect
    from dfgrasp.sim.gripper import GRIPPER
    from dfgrasp.types import GraspPose
    from tests.learned.test_grasp_net import oblique_frame

    rng = np.random.default_rng(0)
    d = rng.normal(size=(4000, 3))
    cloud = 0.015 * d / np.linalg.norm(d, axis=1, keepdims=True) + [0.0, 0.0, 0.015]  # a berry
    frame = oblique_frame()
    pose = GraspPose((0.0, 0.0, 0.015), 0.4, 0.04, 0.0)
    g = grasp_rect(pose, GRIPPER, frame)
    wide = np.array([g.x_px, g.y_px, g.theta_rad, g.h_px, 3 * g.w_px])  # the width map's 120 mm
    out, why = grasp_learned.rect_pose(wide, (0, 0), cloud, 0.0, GRIPPER, frame, clearance_m=0.005)
    assert out is not None, why
    assert np.hypot(*out.position_m[:2]) < 0.001 and abs(out.yaw_rad - 0.4) < 1e-6
    assert out.opening_m == pytest.approx(0.030 + 0.010, abs=0.002)
