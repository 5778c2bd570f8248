"""The labels of `bench dataset grasp` (`dfgrasp.learned.grasp_data`): a pinch set on the
target's true geometry, its cheap quasi-static label and the benchmark's episode that decides it.

``label_pinch`` places a pinch on the target's hull samples (``scene_truth``) and gives its cheap
label (the statics force, at most ``LABEL_MARGIN`` times the canonical pinch's); ``episode_label``
runs the whole episode at ``episode_force`` in ``label_environment`` and scores it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dfgrasp.env import EpisodeSetup, GraspEnvironment, HoldForce, run_policy
from dfgrasp.env.reference import coulomb_force, grasp_height, reference_pose, surface_samples
from dfgrasp.errors import SimulationError
from dfgrasp.geometry import pinch_at
from dfgrasp.methods.base import MethodSettings
from dfgrasp.produce.catalog import label
from dfgrasp.sim.contacts import PadContacts
from dfgrasp.sim.gripper import GRIPPER, PAD_HALF_HEIGHT_M, PAD_HALF_WIDTH_M
from dfgrasp.sim.scene import PATCH_RADIUS_M
from dfgrasp.sim.statics import minimal_grip_force
from dfgrasp.types import ExecutionConfig, GraspPose

LABEL_MARGIN = 1.25  # the cheap label's force over the canonical pinch's statics force
FINGER_M = 0.012  # finger thickness outside each pad face (placement.GAP_M leaves room for it)
CONTACT_BAND_M = 0.001  # surface samples this close to a pad's first touch are its contacts
CONTACTS_PER_PAD = 6
LABEL_SURFACE_SAMPLES = 6000


@dataclass(frozen=True)
class Truth:
    """What the label reads of the scene: the target's and neighbours' hull samples."""

    points: np.ndarray  # (N, 3) target hull samples, world
    normals: np.ndarray  # (N, 3) outward
    others: np.ndarray  # (M, 3) every neighbour's hull samples
    com: np.ndarray  # (3,)
    mass_kg: float
    friction: float


def scene_truth(scene) -> Truth:
    points, normals = surface_samples(scene, 1, LABEL_SURFACE_SAMPLES)
    others = [surface_samples(scene, i, LABEL_SURFACE_SAMPLES // 2)[0]
              for i in range(2, len(scene.placements) + 1)]
    inst = scene.target
    return Truth(points, normals, np.vstack(others) if others else np.zeros((0, 3)),
                 scene.data.xipos[scene.target_body].copy(), inst.mass_kg, inst.friction)


def statics_force(truth: Truth, centre_xy: np.ndarray, yaw: float, z: float,
                  rng: np.random.Generator) -> float:
    """Minimum finger force that holds the target with pads closing along ``yaw`` on the
    line through ``centre_xy`` at height ``z``; inf when a pad touches nothing or nothing holds."""

    axis = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    rel = truth.points - np.array([centre_xy[0], centre_xy[1], z])
    along, across = rel @ axis, rel @ np.array([-axis[1], axis[0], 0.0])
    band = (np.abs(rel[:, 2]) <= PAD_HALF_HEIGHT_M) & (np.abs(across) <= PAD_HALF_WIDTH_M)
    if not band.any():
        return np.inf
    idx = np.flatnonzero(band)
    picks = []
    for sign in (1.0, -1.0):  # pad 0 closes along +axis from the far side, pad 1 along -axis
        s = -sign * along[idx]
        touch = idx[s >= s.max() - CONTACT_BAND_M]
        picks.append(rng.choice(touch, size=min(CONTACTS_PER_PAD, len(touch)), replace=False))
    pad = np.concatenate([np.zeros(len(picks[0]), int), np.ones(len(picks[1]), int)])
    chosen = np.concatenate(picks)
    contacts = PadContacts(pad, truth.points[chosen], -truth.normals[chosen], np.zeros(len(pad)),
                           np.stack([axis, -axis]))
    try:
        return minimal_grip_force(contacts, truth.com, truth.mass_kg, truth.friction,
                                  truth.friction * 2 / 3 * PATCH_RADIUS_M)
    except ValueError:
        return np.inf


def strikes_neighbour(others: np.ndarray, centre_xy: np.ndarray, yaw: float, z: float,
                      opening_m: float) -> bool:
    """A neighbour's hull inside the volume the open fingers sweep down to ``z``."""
    if not len(others):
        return False
    rel = others[:, :2] - centre_xy
    along = np.abs(rel @ np.array([np.cos(yaw), np.sin(yaw)]))
    across = np.abs(rel @ np.array([-np.sin(yaw), np.cos(yaw)]))
    hit = ((others[:, 2] >= z - PAD_HALF_HEIGHT_M) & (across <= PAD_HALF_WIDTH_M)
           & (along <= opening_m / 2 + FINGER_M))
    return bool(hit.any())


@dataclass(frozen=True)
class Candidate:
    pose: object  # GraspPose
    label: bool  # the cheap label
    force_n: float  # statics force of the pinch (inf: no hold)
    reason: str  # why a negative is negative ("" for a positive)


GEOMETRIC_REFUSALS = ("the pads' band misses the target", "too wide for the gripper")


def label_pinch(truth: Truth, centre_xy: np.ndarray, yaw: float, label_force_n: float,
                rng: np.random.Generator, clearance_m: float | None = None) -> Candidate:
    """The cheap label of a pinch along ``yaw`` through ``centre_xy`` at the reference height."""
    clearance = ExecutionConfig.approach_clearance_m if clearance_m is None else clearance_m
    z = grasp_height(truth.points)
    centre, span, width = pinch_at(truth.points, centre_xy, yaw, z, PAD_HALF_WIDTH_M,
                                   PAD_HALF_HEIGHT_M)
    opening = min(span + 2 * clearance, GRIPPER.max_opening_m)
    pose = GraspPose((float(centre[0]), float(centre[1]), float(z)), float(yaw), float(opening),
                     float(width if np.isfinite(width) else 0.0))
    if not np.isfinite(span) or not np.isfinite(width):
        return Candidate(pose, False, np.inf, "the pads' band misses the target")
    if span + 2 * clearance > GRIPPER.max_opening_m:
        return Candidate(pose, False, np.inf, "too wide for the gripper")
    if strikes_neighbour(truth.others, centre, yaw, z, opening):
        return Candidate(pose, False, np.inf, "a finger strikes a neighbour")
    force = statics_force(truth, centre, yaw, z, rng)
    if not np.isfinite(force):
        return Candidate(pose, False, force, "no finger force holds it by the statics")
    if force > label_force_n:
        return Candidate(pose, False, force, "needs more than the label force")
    return Candidate(pose, True, force, "")


def label_force(truth: Truth, scene) -> float:
    """``LABEL_MARGIN`` x the statics force of the canonical pinch (inf when it has none)."""
    try:
        pose = reference_pose(scene)
    except SimulationError:
        return np.inf
    force = statics_force(truth, np.asarray(pose.position_m[:2]), pose.yaw_rad,
                          pose.position_m[2], np.random.default_rng(0))
    return LABEL_MARGIN * force


def episode_force(mass_kg: float, friction: float) -> float:
    """The force a label's episode grasps at: the ``oracle`` method's (the Coulomb law with the
    suite default's safety factor over the true mass and friction)."""

    return MethodSettings.coulomb_safety * coulomb_force(mass_kg, friction)


def label_environment(scene):
    """The benchmark's environment over ``scene``'s current (settled) state, aimed per pinch
    (no release after the shake: the outcome is decided before it)."""

    setup = EpisodeSetup(scene, scene.state(), None, label(scene.target.produce), scene.target)
    return GraspEnvironment(setup, ExecutionConfig(release=False), record=False)


def episode_label(env, cand: Candidate, force_n: float) -> tuple[bool, str]:
    """(success, "outcome: reason") of ``cand``'s pinch in a full episode at ``force_n``; the
    geometric refusals are negatives without one."""

    if cand.reason in GEOMETRIC_REFUSALS:
        return False, f"no_grasp: {cand.reason}"
    env.aim(cand.pose)
    run_policy(env, HoldForce(force_n))
    score = env.score
    return score.outcome.value == "success", f"{score.outcome.value}: {score.reason}"
