"""No ground truth reaches a policy: what the environment observes is what a robot senses,
what the learned grip controller (``rl-grip``) reads of it, and what the ``ranked`` grasp
planner's candidate sampler and ranker read.

Two checks as strict as tests/bench/test_leakage.py: (1) truths that are not physics (the
crush force, F_min, the catalog volume and density) changed in an instance's meta leave every
observation of an episode bit for bit the same; (2) no observed number equals any true value
(mass, weight, volume, density, friction, crush force, F_min, Coulomb force) to 1e-6, shown
to catch a true value planted in an observation. The truths are in `extras()` only.
"""

from __future__ import annotations

import dataclasses
import math
import shutil
from collections import OrderedDict

import numpy as np
import pytest

from dfgrasp.env import HoldForce, SlipStepForce, make, run_policy
from dfgrasp.env.environment import GraspTask
from dfgrasp.produce.store import load_instance, write_meta
from tests.bench.test_leakage import truth_values


def _observations(env, policy) -> list[OrderedDict]:
    step = env.reset()
    out = [step.observation]
    while not step.last():
        step = env.step(policy(step.observation))
        out.append(step.observation)
    return out


def leaks(observations, truth: dict[str, float]) -> list[tuple[str, str, float]]:
    found = []
    for obs in observations:
        for name, value in obs.items():
            for x in np.ravel(value).astype(float):
                found += [(name, q, x) for q, v in truth.items()
                          if v and math.isclose(x, v, rel_tol=1e-6)]
    return found


def _policy():
    return SlipStepForce(1.0, 0.3, 4.0, 0.01)  # slips at first, then steps up: a busy episode


@pytest.fixture(scope="module")
def apple_run(assets):
    env = make("apple", root=assets)
    return env, _observations(env, _policy())


def test_truths_that_are_not_physics_do_not_change_any_observation(apple_run, assets,
                                                                   tmp_path):
    env, observed = apple_run
    inst = env.setup.truth
    other = tmp_path / "apple" / inst.directory.name
    shutil.copytree(inst.directory, other)
    changed = dataclasses.replace(load_instance(other), crush_force_n=inst.crush_force_n * 3,
                                  ref_force_n=inst.ref_force_n * 0.5,
                                  volume_m3=inst.volume_m3 * 2)
    write_meta(changed, extra={"reference_force": {"force_n": changed.ref_force_n,
                                                   "version": "ref-2"}})
    twin = make("apple", root=tmp_path)
    assert twin.setup.truth.crush_force_n == pytest.approx(inst.crush_force_n * 3)
    again = _observations(twin, _policy())
    assert len(again) == len(observed)
    for a, b in zip(observed, again, strict=True):
        assert list(a) == list(b)
        for name in a:
            np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    assert twin.extras()["crush_force_n"] != env.extras()["crush_force_n"]


def test_no_observed_number_equals_a_true_value(apple_run):
    env, observed = apple_run
    truth = truth_values(env.setup.truth)
    assert not leaks(observed, truth)
    assert set(env.extras()) >= {"true_mass_kg", "true_friction", "ref_force_n", "crush_force_n",
                                 "slip_m", "outcome"}


def test_the_scan_catches_a_true_value_planted_in_an_observation(apple_run, monkeypatch):
    env, _ = apple_run
    real = GraspTask.get_observation

    def planted(self, physics):
        obs = real(self, physics)
        obs["grip_hint"] = np.array([self.setup.truth.mass_kg * 9.81])
        return obs

    monkeypatch.setattr(GraspTask, "get_observation", planted)
    found = leaks(_observations(env, HoldForce(3.0))[:2], truth_values(env.setup.truth))
    assert ("grip_hint", "weight N", pytest.approx(env.setup.truth.mass_kg * 9.81)) in found


def _grip_features(env) -> list[dict]:
    """What ``rl-grip``'s policy reads over one episode (its actor replaced by a recorder)."""
    from dfgrasp.learned.grip.controller import GripPolicy

    seen = []

    def act(x):
        seen.append({"features": x.copy()})
        return 0.3 + 0.05 * (len(seen) % 3)  # about 3 to 4 N: held through the shake

    run_policy(env, GripPolicy(act, env.setup.perception.box))
    return seen


def test_the_grip_controller_reads_no_true_value_and_no_truth_that_is_not_physics(apple_run,
                                                                                  assets,
                                                                                  tmp_path):
    env, _ = apple_run
    seen = _grip_features(env)
    assert len(seen) > 100 and not leaks(seen, truth_values(env.setup.truth))
    inst = env.setup.truth
    other = tmp_path / "apple" / inst.directory.name
    shutil.copytree(inst.directory, other)
    changed = dataclasses.replace(load_instance(other), crush_force_n=inst.crush_force_n * 3,
                                  ref_force_n=inst.ref_force_n * 0.5)
    write_meta(changed, extra={"reference_force": {"force_n": changed.ref_force_n,
                                                   "version": "ref-2"}})
    again = _grip_features(make("apple", root=tmp_path))
    assert len(again) == len(seen)
    for a, b in zip(seen, again, strict=True):
        np.testing.assert_array_equal(a["features"], b["features"])


def _ranked_view(inst, segmentation_noise: bool = False):
    """What the ``ranked`` planner is given of ``inst`` alone on the table (``GraspInput``),
    the primary frame's simulator segmentation replaced by noise when asked."""
    from dfgrasp.learned.ranked_data import perceived_input
    from dfgrasp.produce.catalog import catalog, label
    from dfgrasp.sim.camera import Cameras
    from dfgrasp.sim.observe import observe
    from dfgrasp.sim.scene import Placement, Scene

    scene = Scene("tabletop", [Placement(inst, (0.0, 0.0), 0.0)])
    scene.settle()
    with Cameras(scene, 640, 480) as cams:
        obs = observe(scene, cams, tuple(label(n) for n in catalog()))
    g = perceived_input(obs)
    if segmentation_noise:
        frame = g.frame
        noise = np.random.default_rng(0).integers(0, 4, frame.segmentation.shape)
        g = dataclasses.replace(g, frame=dataclasses.replace(
            frame, segmentation=noise.astype(frame.segmentation.dtype)))
    return g


def test_the_ranked_planner_reads_no_truth(generated, tmp_path):
    """The ``ranked`` planner's candidates and their features come from the perceived cloud
    alone: (1) no candidate's pose or number equals a true value (the height images, 90k
    numbers in [0, 2], would meet one by chance); (2) the frame's one channel of
    truth, the simulator's segmentation, replaced by noise plans the same pinch from the same
    features; (3) truths that are not physics (crush force, F_min, volume) changed in the
    instance leave every candidate and feature bit for bit the same."""
    from dfgrasp.learned.ranked_candidates import describe
    from dfgrasp.learned.ranked_planner import plan_ranked

    inst = generated["apple"]
    g = _ranked_view(inst)
    pinches, images, scalars = describe(g)
    poses = np.array([(*c.pose.position_m, c.pose.yaw_rad, c.pose.opening_m, c.pose.width_m)
                      for c in pinches])
    assert len(pinches) > 10
    assert not leaks([{"scalars": scalars, "poses": poses}], truth_values(inst))
    noisy = _ranked_view(inst, segmentation_noise=True)
    a, b = plan_ranked(g), plan_ranked(noisy)
    assert a.pose is not None, a.reason
    assert (a.pose, a.rect, a.reason) == (b.pose, b.rect, b.reason)
    other = tmp_path / "apple" / inst.directory.name
    shutil.copytree(inst.directory, other)
    changed = dataclasses.replace(load_instance(other), crush_force_n=inst.crush_force_n * 3,
                                  ref_force_n=(inst.ref_force_n or 1.0) * 0.5,
                                  volume_m3=inst.volume_m3 * 2)
    write_meta(changed, extra={"reference_force": {"force_n": changed.ref_force_n,
                                                   "version": "ref-2"}})
    again = describe(_ranked_view(load_instance(other)))
    assert [c.pose for c in again[0]] == [c.pose for c in pinches]
    np.testing.assert_array_equal(again[1], images)
    np.testing.assert_array_equal(again[2], scalars)
