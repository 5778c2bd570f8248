"""The grasp dataset's cheap label agrees with full episodes, and its data round-trips."""

from __future__ import annotations

import numpy as np
import pytest

from dfgrasp.learned.grasp_data import episode_force, label_force, label_pinch, scene_truth
from dfgrasp.env import hold
from dfgrasp.sim.reference import holds, reference_pose
from dfgrasp.sim.scene import Placement, Scene
from dfgrasp.types import ExecutionConfig


@pytest.fixture(scope="module")
def apple_scene(generated):
    scene = Scene("tabletop", [Placement(generated["apple"], (0.0, 0.0), 0.0)])
    scene.settle()
    return scene, scene.state()


def test_label_agrees_with_full_episodes_on_and_off_the_centre(apple_scene):
    """The canonical pinch is a positive that holds; the same pinch 25 mm to the side of the
    centre of mass needs more than the label force by the statics, and fails in the episode."""
    scene, start = apple_scene
    truth = scene_truth(scene)
    force = label_force(truth, scene)
    pose = reference_pose(scene)
    rng = np.random.default_rng(0)
    across = np.array([-np.sin(pose.yaw_rad), np.cos(pose.yaw_rad)])
    cfg = ExecutionConfig(release=False)
    outcomes = []
    for offset in (0.0, 0.025):
        cand = label_pinch(truth, np.asarray(pose.position_m[:2]) + offset * across, pose.yaw_rad,
                           force, rng)
        scene.restore(start)
        trace = hold(scene, cand.pose, episode_force(truth.mass_kg, truth.friction), cfg,
                     record=False)
        held = holds(trace, cfg)
        outcomes.append((cand.label, held, cand.reason))
    assert outcomes[0][:2] == (True, True), outcomes
    assert outcomes[1][:2] == (False, False), outcomes
    assert outcomes[1][2] == "needs more than the label force"


def test_a_pinch_off_the_item_is_negative(apple_scene):
    scene, _ = apple_scene
    truth = scene_truth(scene)
    off = label_pinch(truth, truth.com[:2] + [0.0, 0.3], 0.0, 10.0, np.random.default_rng(0))
    assert not off.label and off.reason == "the pads' band misses the target"
