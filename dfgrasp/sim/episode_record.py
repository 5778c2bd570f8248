"""What a grasp episode measures as it runs: the slip while it holds, and the recorded series.

Both are sampled where a control step ends (10 ms by default: slip is millimetres over
tenths of a second); the pad-force peaks, read at every physics step, stay with the episode.
"""

from __future__ import annotations

import math

import numpy as np

DROP_DISTANCE_M = 0.03  # object this far from where the pads held it: dropped, episode ends

# A row of the series as it is recorded (`dfgrasp.sim.stepping.Stepper.series_rows`): each
# series' columns where a control step ends, in this order: the state's time and finger joints,
# the two fingers' controls, the sensors' pad forces and grasp centre, the item's pose (a
# rigid item's from its sensors, a flex one's fitted to its nodes). `Series.arrays` makes the
# times count from the episode's start and the command the mean of the fingers' controls.
RECORDED = (("time", 1), ("fingers", 2), ("command", 2), ("force", 2), ("palm_pos", 3),
            ("obj_pos", 3), ("obj_quat", 4))


class SlipTracker:
    """The item's slip in the grasp frame since the close settled, and a drop."""

    def __init__(self, control_step_s: float) -> None:
        self.control_step_s = control_step_s
        self.ref: list[float] | None = None  # the item's centre in the grasp frame at the hold
        self.prev: list[float] | None = None
        self.slip_m = 0.0
        self.speed_m_s = 0.0  # pad-relative item speed over the last control step
        self.dropped = False

    def track(self, rel: list[list[float]]) -> int:
        """At consecutive control-step ends in lift, hold or shake, with the item's centre in
        the grasp frame there (k rows of x, y, z): the slip so far, the pad-relative speed over
        the last step (what a tactile slip sensor reads) and a drop, at its step. Returns how
        many of the k steps the episode lived to see. Plain floats, as `Stepper.grasp_frame_com`
        gives them: one row is what a closed-loop step asks for."""
        rx, ry, rz = self.ref
        slip, k = self.slip_m, len(rel)
        for i, (x, y, z) in enumerate(rel):
            dx, dy, dz = x - rx, y - ry, z - rz
            dist = math.sqrt(dx * dx + dy * dy + dz * dz)
            if dist > slip:
                slip = dist
            if dist > DROP_DISTANCE_M:
                self.dropped, k = True, i + 1
                break
        self.slip_m = slip
        prev = rel[k - 2] if k > 1 else self.prev
        last = rel[k - 1]
        if prev is None:
            self.speed_m_s = 0.0
        else:
            dx, dy, dz = last[0] - prev[0], last[1] - prev[1], last[2] - prev[2]
            self.speed_m_s = math.sqrt(dx * dx + dy * dy + dz * dz) / self.control_step_s
        self.prev = last
        return k


class Series:
    """The series at control-step ends (plots, recordings): one row per control step, as
    `RECORDED` lays it out, in one growing array."""

    def __init__(self, t_start_s: float) -> None:
        self.t_start_s = t_start_s
        self._rows, self._n = np.empty((256, _WIDTH)), 0

    def add(self, rows: np.ndarray) -> None:
        """(k, width) rows, one per control step."""
        n, k = self._n, len(rows)
        if n + k > len(self._rows):
            grown = np.empty((2 * (n + k), _WIDTH))
            grown[:n] = self._rows[:n]
            self._rows = grown
        self._rows[n:n + k] = rows
        self._n = n + k

    def arrays(self) -> dict[str, np.ndarray]:
        """Each series: time from the episode's start (s), pad forces, finger command (the
        mean of the two fingers'), item position and quaternion, palm position, finger joints."""
        rows = self._rows[:self._n]
        out = {key: rows[:, part].copy() for key, part in _COLUMNS.items()}
        out["time"] = rows[:, _COLUMNS["time"]][:, 0] - self.t_start_s
        left, right = out["command"].T
        out["command"] = (left + right) / 2
        return out


def _columns() -> tuple[dict[str, slice], int]:
    """Each series' columns in `Series`'s rows, and the rows' width."""
    out, at = {}, 0
    for key, width in RECORDED:
        out[key] = slice(at, at + width)
        at += width
    return out, at


_COLUMNS, _WIDTH = _columns()
