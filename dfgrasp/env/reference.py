"""Reference force F_min: the smallest grip force that holds through lift, hold and shake.

Measured by bisection in the simulator from a canonical pinch chosen with the true geometry
(across the narrowest horizontal extent, through the centre of mass). It is the ground truth
the paper's hit rate is scored against; with the crush force it bounds the safe window.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import trimesh

from dfgrasp.env.environment import EpisodeSetup, GraspEnvironment, run_policy
from dfgrasp.env.policies import HoldForce
from dfgrasp.errors import SimulationError
from dfgrasp.geometry import plan_pinch
from dfgrasp.produce.catalog import label
from dfgrasp.records import ExecutionTrace
from dfgrasp.sim.gripper import GRIPPER, MAX_FORCE_N, PAD_HALF_HEIGHT_M, PAD_HALF_WIDTH_M
from dfgrasp.sim.scene import Placement, Scene
from dfgrasp.types import ExecutionConfig, GraspPose, ProduceInstance

G = 9.81
TABLE_CLEARANCE_M = 0.002  # the pad's lower edge stays this far above the table
REL_TOL = 0.01
# Bump when the protocol or the search changes: stored reference forces of another version are
# measured again.
REFERENCE_VERSION = "ref-2"
# The same for the flex variant's F_min (``find_reference_force(..., deformable=True)``), which
# also changes when the flex model does.
FLEX_REFERENCE_VERSION = "flex-ref-2"  # 2: the light grid nodes weightless


@dataclass(frozen=True)
class ReferenceForce:
    force_n: float | None  # None when nothing up to MAX_FORCE_N holds
    coulomb_n: float  # m g / (2 mu), the two-pad Coulomb statics
    pose: GraspPose
    evaluations: int
    rel_tol: float
    confirmed: bool  # 1.25 x F_min also holds (bisection assumes monotone holding)
    wall_s: float
    reason: str = ""

    @property
    def ratio(self) -> float | None:
        return None if self.force_n is None else self.force_n / self.coulomb_n


SURFACE_SAMPLES = 20000


def surface_points(scene: Scene, index: int = 1, count: int = SURFACE_SAMPLES) -> np.ndarray:
    """(count, 3) points on what item ``index`` collides with, in the world frame (seeded).

    MuJoCo collides with the convex hull of each collision part, so the samples come from
    those hulls: a pad clears the florets of a broccoli only if it clears their hull, which
    bulges past the florets between them. Dense samples, not hull vertices: a pinch band that
    catches one or two vertices of a coarse part would measure a width of nearly nothing.
    """
    return surface_samples(scene, index, count)[0]


def surface_samples(scene: Scene, index: int = 1,
                    count: int = SURFACE_SAMPLES) -> tuple[np.ndarray, np.ndarray]:
    """``surface_points`` and their (count, 3) outward unit normals, world frame."""
    inst = scene.placements[index - 1].instance
    hulls = [trimesh.load(p, force="mesh", process=False).convex_hull
             for p in inst.collision_meshes]
    mesh = trimesh.util.concatenate(hulls)
    points, faces = trimesh.sample.sample_surface(mesh, count, seed=0)
    body = scene.item_bodies[index - 1]
    rot = scene.data.xmat[body].reshape(3, 3)
    return scene.data.xpos[body] + points @ rot.T, mesh.face_normals[faces] @ rot.T


def grasp_height(points: np.ndarray) -> float:
    """Pad centre at the item's mid-height (its widest section for round produce), kept high
    enough that the pad's lower edge clears the table."""
    mid = 0.5 * float(points[:, 2].min() + points[:, 2].max())
    return max(mid, PAD_HALF_HEIGHT_M + TABLE_CLEARANCE_M)


def reference_pose(scene: Scene, clearance_m: float = ExecutionConfig.approach_clearance_m,
                   max_opening_m: float = GRIPPER.max_opening_m) -> GraspPose:
    """The canonical pinch of the target from its true geometry: on a line through the centre
    of mass, across the narrowest extent the open fingers must clear, at mid-height."""
    points = surface_points(scene)
    com = scene.target_com()
    z = grasp_height(points)
    centre, yaw, span, width = plan_pinch(points, com[:2], z, PAD_HALF_WIDTH_M,
                                          PAD_HALF_HEIGHT_M)
    opening = span + 2 * clearance_m
    if opening > max_opening_m:
        raise SimulationError(
            f"{scene.target.name}: narrowest pinch needs {opening * 1000:.0f} mm, "
            f"the gripper opens {max_opening_m * 1000:.0f} mm"
        )
    return GraspPose((float(centre[0]), float(centre[1]), z), yaw, opening, width)


def coulomb_force(mass_kg: float, friction: float) -> float:
    """Two-pad Coulomb statics of a centred item: m g / (2 mu). Off-centre items need more;
    ``dfgrasp.sim.statics`` computes that from the actual contacts."""
    return mass_kg * G / (2 * friction)


def holds(trace: ExecutionTrace, cfg: ExecutionConfig) -> bool:
    return (
        trace.error is None
        and trace.contact
        and not trace.dropped
        and trace.slip_m <= cfg.slip_tolerance_m
    )


def find_reference_force(instance: ProduceInstance, cfg: ExecutionConfig | None = None,
                         rel_tol: float = REL_TOL, max_opening_m: float = GRIPPER.max_opening_m,
                         deformable: bool = False) -> ReferenceForce:
    """Bisect F_min; with ``deformable`` the instance is its flex variant."""
    cfg = cfg or ExecutionConfig(release=False)
    t0 = time.perf_counter()
    scene = Scene("tabletop", [Placement(instance, (0.0, 0.0), 0.0)], deformable=deformable)
    scene.settle()
    start = scene.state()
    pose = reference_pose(scene, cfg.approach_clearance_m, max_opening_m)
    coulomb = coulomb_force(instance.mass_kg, instance.friction)
    count = 0
    env = GraspEnvironment(EpisodeSetup(scene, start, pose, label(instance.produce), instance),
                           cfg, record=False)

    def trial(force: float) -> bool:
        nonlocal count
        count += 1
        return holds(run_policy(env, HoldForce(force)), cfg)

    lo, hi = 0.0, None
    probe = min(coulomb, MAX_FORCE_N)
    while hi is None:
        if trial(probe):
            hi = probe
        else:
            lo = probe
            if probe >= MAX_FORCE_N:
                return ReferenceForce(None, coulomb, pose, count, rel_tol, False,
                                      time.perf_counter() - t0,
                                      f"nothing up to {MAX_FORCE_N:.0f} N holds")
            probe = min(probe * 1.25 if probe < 2 * coulomb else probe * 2, MAX_FORCE_N)
    if lo == 0.0:  # the Coulomb force held: look below it too
        probe = hi * 0.8
        while lo == 0.0 and probe > 1e-3:
            if trial(probe):
                hi, probe = probe, probe * 0.8
            else:
                lo = probe
    while hi - lo > rel_tol * hi:
        mid = 0.5 * (lo + hi)
        if trial(mid):
            hi = mid
        else:
            lo = mid
    confirmed = trial(min(1.25 * hi, MAX_FORCE_N))
    return ReferenceForce(hi, coulomb, pose, count, rel_tol, confirmed, time.perf_counter() - t0)

