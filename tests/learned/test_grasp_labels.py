"""The grasp dataset's labels are the benchmark's episodes; the cheap label beside them."""

from __future__ import annotations

import numpy as np
import pytest

from dfgrasp.env import EpisodeSetup, GraspEnvironment, HoldForce, run_policy
from dfgrasp.learned.grasp_labels import (GEOMETRIC_REFUSALS, episode_force, episode_label,
                                          label_environment, label_force, label_pinch, scene_truth)
from dfgrasp.env.reference import reference_pose
from dfgrasp.sim.scene import Placement, Scene
from dfgrasp.types import ExecutionConfig


@pytest.fixture(scope="module")
def apple_scene(generated):
    scene = Scene("tabletop", [Placement(generated["apple"], (0.0, 0.0), 0.0)])
    scene.settle()
    return scene, scene.state()


def test_labels_agree_with_the_benchmark_episode_on_and_off_the_centre(apple_scene):
    """The canonical pinch is a positive; the same pinch 25 mm to the side of the centre of
    mass drops. Each label (the dataset's environment, reused, no release) is the outcome of a
    fresh benchmark episode (default execution) of the same pinch, and the cheap statics label
    agrees on both."""
    scene, start = apple_scene
    scene.restore(start)
    truth = scene_truth(scene)
    pose = reference_pose(scene)
    force = episode_force(truth.mass_kg, truth.friction)
    env = label_environment(scene)
    across = np.array([-np.sin(pose.yaw_rad), np.cos(pose.yaw_rad)])
    rng = np.random.default_rng(0)
    labels, fresh, cheap = [], [], []
    for offset in (0.0, 0.025):
        cand = label_pinch(truth, np.asarray(pose.position_m[:2]) + offset * across, pose.yaw_rad,
                           label_force(truth, scene), rng)
        labels.append(episode_label(env, cand, force))
        bench = GraspEnvironment(EpisodeSetup(scene, start, cand.pose, "apple", scene.target),
                                 ExecutionConfig(), record=False)
        run_policy(bench, HoldForce(force))
        fresh.append(bench.score.outcome.value)
        cheap.append(cand.label)
    assert [positive for positive, _ in labels] == [True, False], labels
    assert labels[1][1].startswith("slip"), labels
    assert fresh == ["success", "slip"]
    assert cheap == [True, False]


def test_a_pinch_off_the_item_is_negative_without_an_episode(apple_scene):
    scene, start = apple_scene
    scene.restore(start)
    truth = scene_truth(scene)
    off = label_pinch(truth, truth.com[:2] + [0.0, 0.3], 0.0, 10.0, np.random.default_rng(0))
    assert off.reason in GEOMETRIC_REFUSALS
    # no environment: an episode would fail on it
    assert episode_label(None, off, 1.0) == (False, "no_grasp: the pads' band misses the target")
