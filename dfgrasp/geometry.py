"""Stage-neutral geometry shared by the simulator's reference grasp and perception's planner."""

from __future__ import annotations

import numpy as np


def wrap_half_turn(angle: float) -> float:
    """Map an angle to (-pi/2, pi/2]: a parallel pinch is the same grasp turned by pi."""
    a = (angle + np.pi / 2) % np.pi - np.pi / 2
    return float(np.pi / 2 if np.isclose(a, -np.pi / 2) else a)


def pinch_extents(points: np.ndarray, centre: np.ndarray, band_half_width_m: float,
                  angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi): the (K,) least and greatest offsets of ``points`` along each pinch direction
    through ``centre`` inside the band the pads sweep (inf, -inf where the band is empty);
    the arguments as ``pinch_widths``'."""
    rel = np.asarray(points, dtype=float) - np.asarray(centre, dtype=float)
    u = np.stack([np.cos(angles), np.sin(angles)], axis=1)  # (K, 2) along the pinch axis
    v = np.stack([-np.sin(angles), np.cos(angles)], axis=1)  # (K, 2) across it
    along = rel @ u.T  # (N, K)
    across = rel @ v.T
    inside = np.abs(across) <= band_half_width_m
    return np.where(inside, along, np.inf).min(axis=0), np.where(inside, along, -np.inf).max(axis=0)


def pinch_widths(points: np.ndarray, centre: np.ndarray, band_half_width_m: float,
                 angles: np.ndarray) -> np.ndarray:
    """Width of ``points`` along each pinch direction through ``centre``.

    points: (N, 2) horizontal coordinates; centre: (2,); angles: (K,) pinch-axis angles.
    Only points inside the band the pads sweep (|offset across the axis| <= band_half_width_m)
    count, since the pads touch nothing else. Returns (K,) widths (inf where the band is empty).
    """
    lo, hi = pinch_extents(points, centre, band_half_width_m, angles)
    return np.where(np.isfinite(hi), hi - lo, np.inf)


def narrowest_pinch(points: np.ndarray, centre: np.ndarray, band_half_width_m: float,
                    steps: int = 90) -> tuple[float, float]:
    """Pinch-axis angle in (-pi/2, pi/2] and width of the narrowest pinch through ``centre``."""
    angles = np.linspace(-np.pi / 2, np.pi / 2, steps, endpoint=False) + np.pi / steps
    widths = pinch_widths(points, centre, band_half_width_m, angles)
    k = int(np.argmin(widths))
    return wrap_half_turn(float(angles[k])), float(widths[k])


def pinch_at(points: np.ndarray, centre_xy: np.ndarray, yaw: float, z_m: float,
             pad_half_width_m: float, pad_half_height_m: float) -> tuple[np.ndarray, float, float]:
    """A top-down pinch of (N, 3) ``points`` along ``yaw`` on the line through ``centre_xy``
    with the pad centres at ``z_m``: (grasp centre (2,), span, width), as in ``plan_pinch``."""
    centre_xy = np.asarray(centre_xy, dtype=float)
    column = points[points[:, 2] >= z_m - pad_half_height_m]
    span = float(pinch_widths(column[:, :2], centre_xy, pad_half_width_m, np.array([yaw]))[0])
    band = points[np.abs(points[:, 2] - z_m) <= pad_half_height_m]
    width = float(pinch_widths(band[:, :2], centre_xy, pad_half_width_m, np.array([yaw]))[0])
    if not np.isfinite(span):
        return centre_xy, span, width
    axis = np.array([np.cos(yaw), np.sin(yaw)])
    rel = column[:, :2] - centre_xy
    inside = np.abs(rel @ np.array([-axis[1], axis[0]])) <= pad_half_width_m
    along = rel[inside] @ axis
    middle = 0.5 * (along.min() + along.max())
    return centre_xy + middle * axis, span, min(width, span)


def plan_pinch(points: np.ndarray, centre_xy: np.ndarray, z_m: float, pad_half_width_m: float,
               pad_half_height_m: float) -> tuple[np.ndarray, float, float, float]:
    """A top-down pinch of (N, 3) ``points`` on the line through ``centre_xy`` with the pad
    centres at ``z_m``: (grasp centre (2,), yaw, span, width).

    The fingers descend open, so they must clear everything in the column they sweep down to
    the grasp height, not only what the pads will touch: the pinch axis is the one with the
    narrowest such ``span``, and the grasp centre slides along it to the middle of the span
    (the open fingers are symmetric about it; the line of the pinch, and so the contacts,
    stay). ``width`` is the item's extent along the axis within the pads' reach, where they
    close on it. The opening is span plus clearance; an empty column gives an infinite span.
    """
    column = points[points[:, 2] >= z_m - pad_half_height_m]
    yaw, _ = narrowest_pinch(column[:, :2], np.asarray(centre_xy, dtype=float), pad_half_width_m)
    centre, span, width = pinch_at(points, centre_xy, yaw, z_m, pad_half_width_m,
                                   pad_half_height_m)
    return centre, yaw, span, width
