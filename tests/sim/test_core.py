"""Simulation core: scenes compile and step cleanly, the reference force matches statics, and
grasps slip, hold and crush where the reference and crush forces say they should."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from dfgrasp.env import hold
from dfgrasp.env.reference import G, coulomb_force, find_reference_force, reference_pose
from dfgrasp.paths import gripper_dir
from dfgrasp.records import Outcome
from dfgrasp.scoring.outcome import score_episode
from dfgrasp.sim.camera import MAX_HEIGHT_PX, MAX_WIDTH_PX
from dfgrasp.sim.contacts import pad_contacts
from dfgrasp.sim.episode import GraspEpisode
from dfgrasp.sim.placement import place
from dfgrasp.sim.scene import PATCH_RADIUS_M, SCENES, Placement, Scene, check_stable
from dfgrasp.sim.statics import minimal_grip_force
from dfgrasp.types import ExecutionConfig
from tests import primitives
from tests.conftest import TYPES

NO_RELEASE = ExecutionConfig(release=False)


def _step(model: mujoco.MjModel, data: mujoco.MjData, seconds: float) -> None:
    mujoco.mj_step(model, data, nstep=int(round(seconds / model.opt.timestep)))
    check_stable(data, "the test")  # raises on any MuJoCo warning
    assert all(data.warning[i].number == 0 for i in range(len(data.warning)))


@pytest.mark.parametrize("scene_name", SCENES.names())
def test_scene_compiles_and_steps_without_warnings(generated, scene_name):
    others = [generated[t] for t in ("tomato", "banana", "strawberry", "lemon")]
    placements = place(scene_name, generated["apple"], others, np.random.default_rng(0))
    assert len(placements) == 1 + SCENES.get(scene_name).distractors
    scene = Scene(scene_name, placements)
    _step(scene.model, scene.data, 1.0)
    # the image size settings are checked against these before any work
    assert (scene.model.vis.global_.offwidth, scene.model.vis.global_.offheight) == (
        MAX_WIDTH_PX, MAX_HEIGHT_PX)


def test_gripper_demo_scene_compiles_and_steps():
    model = mujoco.MjModel.from_xml_path(str(gripper_dir() / "scene.xml"))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    _step(model, data, 1.0)


@pytest.mark.parametrize("produce", TYPES)
def test_every_produce_type_steps_one_second_without_warnings(generated, produce):
    scene = Scene("tabletop", [Placement(generated[produce], (0.0, 0.0), 0.3)])
    _step(scene.model, scene.data, 1.0)
    z = scene.data.xipos[scene.target_body][2]
    assert 0 < z < generated[produce].dims_m[2]  # resting on the table, not through it


def test_reference_force_of_a_primitive_ellipsoid_is_coulomb(tmp_path):
    inst = primitives.instance(tmp_path, "ellipsoid-test", "tomato", "ellipsoid",
                               (0.076, 0.072, 0.070), density_kg_m3=985.0, crush_force_n=40.0)
    ref = find_reference_force(inst)
    assert ref.force_n == pytest.approx(inst.mass_kg * G / (2 * inst.friction), rel=0.05)
    assert ref.confirmed


def test_reference_force_of_a_generated_apple_is_coulomb(generated):
    apple = generated["apple"]
    ref = find_reference_force(apple)
    assert ref.force_n == pytest.approx(apple.mass_kg * G / (2 * apple.friction), rel=0.05)


def test_banana_reference_force_matches_moment_corrected_statics(generated):
    """Quasi-static lift (4 s, no shake): F_min equals the statics of the contacts the pads
    actually make. A curved banana's centre of mass lies off them (on its concave side, and
    the self-centring fingers close on the flesh), so it needs more than Coulomb's force. The
    statics are those of the geometry the holding grasp reached; a 2.5 mm slip tolerance lets
    the pads seat (0.5 mm of compliance, a few degrees of rotation) but not swing the banana.
    Measured on seeds 0, 1, 2: F_min / statics = 1.00, 1.03, 1.05."""
    banana = generated["banana"]
    cfg = dataclasses.replace(NO_RELEASE, lift_s=4.0, shake_cycles=0, slip_tolerance_m=0.0025)
    ref = find_reference_force(banana, cfg)
    scene = Scene("tabletop", [Placement(banana, (0.0, 0.0), 0.0)])
    scene.settle()
    pose = reference_pose(scene)
    hold(scene, pose, 1.05 * ref.force_n, cfg)  # ends holding the banana, after the hold
    expected = minimal_grip_force(
        pad_contacts(scene), scene.data.xipos[scene.target_body], banana.mass_kg,
        banana.friction, banana.friction * 2 / 3 * PATCH_RADIUS_M)
    assert expected > 1.2 * coulomb_force(banana.mass_kg, banana.friction)
    assert ref.force_n == pytest.approx(expected, rel=0.08)


@pytest.fixture(scope="module")
def apple_with_reference(generated):
    apple = generated["apple"]
    return dataclasses.replace(apple, ref_force_n=find_reference_force(apple).force_n)


@pytest.mark.parametrize("factor, expected", [(0.5, Outcome.SLIP), (1.5, Outcome.SUCCESS)])
def test_grasp_outcome_around_the_reference_force(apple_with_reference, factor, expected):
    apple = apple_with_reference
    scene = Scene("tabletop", [Placement(apple, (0.0, 0.0), 0.0)])
    scene.settle()
    pose = reference_pose(scene)
    force = factor * apple.ref_force_n
    trace = hold(scene, pose, force, NO_RELEASE)
    score = score_episode(trace, apple, force, NO_RELEASE.slip_tolerance_m)
    assert score.outcome is expected, score.reason


def test_grasp_above_the_crush_force_crushes(apple_with_reference):
    apple = apple_with_reference
    scene = Scene("tabletop", [Placement(apple, (0.0, 0.0), 0.0)])
    scene.settle()
    pose = reference_pose(scene)
    force = 1.2 * apple.crush_force_n
    trace = hold(scene, pose, force, NO_RELEASE)
    score = score_episode(trace, apple, force, NO_RELEASE.slip_tolerance_m)
    assert score.outcome is Outcome.CRUSH and score.crushed_by_force


@pytest.mark.parametrize("produce, force_n", [("strawberry", 0.2), ("strawberry", 2.0),
                                              ("apple", 2.5), ("apple", 10.0)])
def test_guarded_close_overshoots_less_than_ten_percent(generated, produce, force_n):
    scene = Scene("tabletop", [Placement(generated[produce], (0.0, 0.0), 0.0)])
    scene.settle()
    pose = reference_pose(scene)
    trace = hold(scene, pose, force_n, dataclasses.replace(NO_RELEASE, lift_m=0.0,
                                                               shake_cycles=0))
    assert trace.contact
    assert trace.peak_force_closing_n <= 1.10 * force_n


def test_same_spec_same_trace(generated):
    scene = Scene("tabletop", [Placement(generated["lemon"], (0.01, 0.0), 0.7)])
    scene.settle()
    start = scene.state()
    pose = reference_pose(scene)
    runs = []
    for _ in range(2):
        scene.restore(start)
        runs.append(hold(scene, pose, 3.0, NO_RELEASE))
    np.testing.assert_array_equal(runs[0].pad_force_n, runs[1].pad_force_n)
    np.testing.assert_array_equal(runs[0].object_pos_m, runs[1].object_pos_m)


def test_the_release_is_recorded_but_not_scored(generated, monkeypatch):
    """Peaks stop at the release: squeezing at 20 N while letting go must not read as a crush."""
    from dfgrasp.sim import episode

    monkeypatch.setattr(episode, "RELEASE_FORCE_N", 20.0)
    apple = generated["apple"]
    scene = Scene("tabletop", [Placement(apple, (0.0, 0.0), 0.0)])
    scene.settle()
    trace = hold(scene, reference_pose(scene), 3.0, ExecutionConfig(shake_cycles=0))
    release = dict(trace.phases)["release"]
    assert trace.pad_force_n[trace.time_s > release + 0.1].max() > 15.0
    assert trace.peak_force_n < 1.1 * 3.0


def test_a_control_step_in_python_is_its_rollout_bit_for_bit(generated):
    """`Stepper.run` (a closed-loop step's physics, a loop of `mj_step`) leaves the data where
    `Stepper.rollout` of the same controls does, and its peak is the rollout's largest pad
    force: the stepped and the repeated episode are one episode."""
    scene = Scene("tabletop", [Placement(generated["apple"], (0.0, 0.0), 0.0)])
    scene.settle()
    episode = GraspEpisode(scene, reference_pose(scene), NO_RELEASE)
    while episode.phase != "lift":
        episode.advance(3.0)
    st, m, d = episode.stepper, scene.model, scene.data
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    start, warm = st.now()[0].copy(), d.qacc_warmstart.copy()
    palm = d.ctrl[st.palm_xyz] + np.linspace(0.0, 0.002, 5)[:, None] * [0.0, 0.0, 1.0]
    ctrl = st.controls(5, np.linspace(3.0, 3.5, 5), palm).copy()  # both vary
    top = st.run(ctrl)
    after, sensors = st.now()[0].copy(), d.sensordata.copy()
    mujoco.mj_setState(m, d, start[0], spec)
    d.qacc_warmstart[:] = warm
    states, rolled = st.rollout(ctrl, restart=False)
    np.testing.assert_array_equal(states[-1], after[0])
    np.testing.assert_array_equal(rolled[-1], sensors)
    assert top == rolled[:, st.pad_sensors].max() > 0
