"""The ranked planner's pinch candidates and what the ranker sees of each (no torch here).

From perception only (``GraspInput``: the fused target cloud, the table height, the gripper),
``sample_candidates`` lays a fixed grid of top-down pinches around the geometric planner's:
``CENTRE_SHIFTS`` line centres (the footprint's height-weighted centroid, ``centroid_xy``, and
shifts along the footprint's two principal axes), ``HEIGHTS`` pad heights (shares of the bulk's
height, the geometric planner's half among them) and ``YAWS`` pinch axes (the geometric
planner's narrowest one through the centroid and turns of it over the half turn). Each is set
on the cloud as ``geometry.pinch_at`` sets the geometric planner's (``pinch_extents``: the
centre slides to the middle of the column the open fingers sweep, the opening is that span plus
the clearance), all yaws of a centre and height at once, on an even ``SUBSAMPLE`` of the cloud;
a pinch whose line misses the cloud, whose pads' band holds no point or that needs more than the
gripper opens is dropped. Candidate 0 is the geometric planner's pinch itself (``plan_grasp``'s
steps over the whole cloud, bit for bit: a test holds them equal).

``features`` describes each candidate as GQ-CNN does, by an image aligned with the pinch: an
even ``FEATURE_POINTS`` subsample of the cloud rotated into the pinch frame (columns along the
closing axis, rows across it) and rasterised to ``GRID_PX`` square cells over twice the opening
(the pads at a quarter and three quarters of the width), each cell the highest point over the
table in units of the bulk's height, and an occupancy channel; beside it ``SCALARS``, a few
numbers of the pinch and the cloud.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dfgrasp.geometry import pinch_extents, pinch_widths, wrap_half_turn
from dfgrasp.perception.grasp import (TABLE_CLEARANCE_M, GraspInput, bulk_top_z, centroid_xy,
                                      grasp_height_z, pinch_pose)
from dfgrasp.types import GraspPose

HEIGHTS = (0.5, 0.3, 0.7)  # pad centres at these shares of the bulk's height (0.5: geometric)
CENTRE_SHIFTS = ((0.0, 0.0), (0.2, 0.0), (-0.2, 0.0), (0.0, 0.2), (0.0, -0.2))  # of the extents
YAWS = tuple(np.radians(a) for a in (0, 30, 60, 90, 120, 150))  # turns of the narrowest axis
GRID_PX = 32  # the aligned height image's cells a side
MIN_HALF_WINDOW_M = 0.02  # the image spans at least 40 mm
SUBSAMPLE = 1000  # cloud points the candidates other than the geometric one are set on
FEATURE_POINTS = 1000  # cloud points the features are drawn from
SCALARS = ("opening", "width", "span", "bulk_height", "pad_share", "pad_shift", "along",
           "across", "cos2yaw", "sin2yaw", "geometric", "band_share", "length", "breadth")


@dataclass(frozen=True)
class Pinch:
    """One candidate: its pose and where it sits against the geometric planner's pinch."""

    pose: GraspPose
    span_m: float
    share: float  # the pad height's share of the bulk's height
    yaw_turn: float  # radians from the geometric planner's (narrowest) axis
    geometric: bool


@dataclass(frozen=True)
class Frame:
    """What every candidate of one cloud shares: the bulk, its centroid and footprint axes."""

    table_z: float
    bulk_h: float
    centre: np.ndarray  # (2,) centroid_xy
    axes: np.ndarray  # (2, 2) rows: the footprint's major and minor axes
    extents: np.ndarray  # (2,) the footprint's extent along them
    z0: float  # the geometric planner's pad height


def cloud_frame(g: GraspInput) -> Frame:
    pts = g.points_m
    top = bulk_top_z(pts, g.table_z_m)
    centre = centroid_xy(pts, g.table_z_m)
    xy = pts[:, :2] - centre
    _, _, vt = np.linalg.svd(xy - xy.mean(axis=0), full_matrices=False)
    extents = np.ptp(xy @ vt.T, axis=0)
    return Frame(g.table_z_m, max(top - g.table_z_m, 1e-3), centre, vt, extents,
                 grasp_height_z(pts, g.table_z_m, g.gripper, top))


def subsample(points: np.ndarray, count: int = SUBSAMPLE) -> np.ndarray:
    """At most ``count`` of the (N, 3) points, evenly spaced in their order (deterministic)."""
    if len(points) <= count:
        return points
    return points[np.linspace(0, len(points) - 1, count).astype(int)]


def _pinches(g: GraspInput, pts: np.ndarray, centre: np.ndarray, yaws: np.ndarray,
             z: float) -> list[tuple[GraspPose, float] | None]:
    """``geometry.pinch_at`` of ``pts`` along each of ``yaws`` at once; None where the line
    misses the cloud, the pads' band is empty or the gripper opens too little."""
    pad_w, pad_h = g.gripper.pad_size_m
    column = pts[pts[:, 2] >= z - pad_h / 2]
    band = pts[np.abs(pts[:, 2] - z) <= pad_h / 2]
    lo, hi = pinch_extents(column[:, :2], centre, pad_w / 2, yaws)
    span = np.where(np.isfinite(hi), hi - lo, np.inf)
    width = pinch_widths(band[:, :2], centre, pad_w / 2, yaws)
    out: list[tuple[GraspPose, float] | None] = []
    for k, yaw in enumerate(yaws):
        opening = span[k] + 2 * g.clearance_m
        if not (np.isfinite(span[k]) and np.isfinite(width[k])) or opening > g.gripper.max_opening_m:
            out.append(None)
            continue
        at = centre + 0.5 * (lo[k] + hi[k]) * np.array([np.cos(yaw), np.sin(yaw)])
        out.append((GraspPose((float(at[0]), float(at[1]), float(z)), float(yaw), float(opening),
                              float(min(width[k], span[k]))), float(span[k])))
    return out


def _geometric(g: GraspInput, f: Frame) -> tuple[Pinch | None, float]:
    """The geometric planner's own pinch over the whole cloud (``plan_grasp``'s steps on the
    frame's centroid and pad height, computed once) and its yaw."""
    pad_h = g.gripper.pad_size_m[1]
    pts = g.points_m
    if not (pts[:, 2] >= f.z0 - pad_h / 2).any():
        return None, 0.0
    pose, yaw, _ = pinch_pose(pts, f.centre, f.z0, g.gripper, g.clearance_m)
    if pose is None or not (np.abs(pts[:, 2] - f.z0) <= pad_h / 2).any():
        return None, yaw
    return Pinch(pose, pose.opening_m - 2 * g.clearance_m, 0.5, 0.0, True), yaw


def sample_candidates(g: GraspInput, f: Frame | None = None) -> list[Pinch]:
    """Every feasible pinch of the grid, the geometric planner's first (when it has one); the
    others are set on an even subsample of the cloud (``SUBSAMPLE`` points)."""
    f = cloud_frame(g) if f is None else f
    z_min = g.table_z_m + g.gripper.pad_size_m[1] / 2 + TABLE_CLEARANCE_M
    first, yaw0 = _geometric(g, f)
    out = [] if first is None else [first]
    pts = subsample(g.points_m)
    turns = np.asarray(YAWS)
    yaws = np.array([wrap_half_turn(yaw0 + t) for t in turns])
    for share in HEIGHTS:
        z = f.z0 if share == 0.5 else max(g.table_z_m + share * f.bulk_h, z_min)
        for shift in CENTRE_SHIFTS:
            if share == 0.5 and shift == (0.0, 0.0):
                keep = turns != 0.0  # the geometric pinch is ``first``
            else:
                keep = np.ones(len(turns), bool)
            centre = f.centre + (np.asarray(shift) * f.extents) @ f.axes
            made = _pinches(g, pts, centre, yaws[keep], z)
            for turn, m in zip(turns[keep], made):
                if m is not None:
                    out.append(Pinch(m[0], m[1], share, float(turn), False))
    return out


def features(g: GraspInput, f: Frame, pinches: list[Pinch]) -> tuple[np.ndarray, np.ndarray]:
    """((K, 2, GRID_PX, GRID_PX) aligned height images, (K, len(SCALARS)) numbers) of the
    candidates, float32, from an even subsample of the cloud and the pinches alone."""
    pts = subsample(g.points_m, FEATURE_POINTS)
    pos = np.array([c.pose.position_m for c in pinches])  # (K, 3)
    yaw = np.array([c.pose.yaw_rad for c in pinches])
    opening = np.array([c.pose.opening_m for c in pinches])
    cos, sin = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    rx, ry = pts[None, :, 0] - pos[:, None, 0], pts[None, :, 1] - pos[:, None, 1]  # (K, M)
    along, across = rx * cos + ry * sin, -rx * sin + ry * cos
    half = np.maximum(opening, MIN_HALF_WINDOW_M)[:, None]
    i = np.floor((along + half) / (2 * half) * GRID_PX).astype(int)
    j = np.floor((across + half) / (2 * half) * GRID_PX).astype(int)
    keep = (i >= 0) & (i < GRID_PX) & (j >= 0) & (j < GRID_PX)
    k = np.broadcast_to(np.arange(len(pinches))[:, None], keep.shape)
    cell = ((k * GRID_PX + j) * GRID_PX + i)[keep]
    h = np.broadcast_to(np.clip((pts[:, 2] - f.table_z) / f.bulk_h, 0.0, 2.0), keep.shape)[keep]
    img = np.zeros((2, len(pinches) * GRID_PX * GRID_PX), np.float32)
    np.maximum.at(img[0], cell, h.astype(np.float32))
    img[1][cell] = 1.0
    img = img.reshape(2, len(pinches), GRID_PX, GRID_PX).transpose(1, 0, 2, 3)
    pad_w, pad_h = g.gripper.pad_size_m
    band = (np.abs(pts[None, :, 2] - pos[:, 2:3]) <= pad_h / 2) & (np.abs(across) <= pad_w / 2)
    dx, dy = pos[:, 0] - f.centre[0], pos[:, 1] - f.centre[1]
    turn = np.array([c.yaw_turn for c in pinches])
    scalars = np.stack([
        opening / 0.1, np.array([c.pose.width_m for c in pinches]) / 0.1,
        np.array([c.span_m for c in pinches]) / 0.1, np.full(len(pinches), f.bulk_h / 0.1),
        (pos[:, 2] - f.table_z) / f.bulk_h, (pos[:, 2] - f.z0) / f.bulk_h,
        (dx * cos[:, 0] + dy * sin[:, 0]) / 0.05, (-dx * sin[:, 0] + dy * cos[:, 0]) / 0.05,
        np.cos(2 * turn), np.sin(2 * turn), np.array([c.geometric for c in pinches], float),
        band.mean(axis=1), np.full(len(pinches), f.extents[0] / 0.1),
        np.full(len(pinches), f.extents[1] / 0.1)], axis=1).astype(np.float32)
    return np.ascontiguousarray(img), scalars


def describe(g: GraspInput) -> tuple[list[Pinch], np.ndarray, np.ndarray]:
    """The candidates of ``g`` and their features: (pinches, (K, 2, G, G), (K, S))."""
    f = cloud_frame(g)
    pinches = sample_candidates(g, f)
    if not pinches:
        return [], np.zeros((0, 2, GRID_PX, GRID_PX), np.float32), np.zeros((0, len(SCALARS)),
                                                                            np.float32)
    return (pinches, *features(g, f, pinches))
