"""What a grasp episode measures as it runs: the slip while it holds, and the recorded series.

Both are sampled where a control step ends (10 ms by default: slip is millimetres over
tenths of a second); the pad-force peaks, read at every physics step, stay with the episode.
"""

from __future__ import annotations

import math

import numpy as np

DROP_DISTANCE_M = 0.03  # object this far from where the pads held it: dropped, episode ends

# The recorded series and the shape of one row of each.
SERIES_WIDTH = {"time": (), "force": (2,), "command": (), "obj_pos": (3,), "obj_quat": (4,),
                "palm_pos": (3,), "fingers": (2,)}


class SlipTracker:
    """The item's slip in the grasp frame since the close settled, and a drop."""

    def __init__(self, control_step_s: float) -> None:
        self.control_step_s = control_step_s
        self.ref: np.ndarray | None = None  # the item's centre in the grasp frame at the hold
        self.prev: np.ndarray | None = None
        self.slip_m = 0.0
        self.speed_m_s = 0.0  # pad-relative item speed over the last control step
        self.dropped = False

    def track(self, rel: np.ndarray) -> int:
        """At consecutive control-step ends in lift, hold or shake, with the item's centre in
        the grasp frame there ((k, 3)): the slip so far, the pad-relative speed over the last
        step (what a tactile slip sensor reads) and a drop, at its step. Returns how many of
        the k steps the episode lived to see."""
        # np.linalg.norm's own sums, without its overhead (this runs every control step); the
        # root of the largest square is the largest distance (the root is monotonic, and
        # correctly rounded in math and numpy alike)
        diff = rel - self.ref
        square = np.add.reduce(diff * diff, axis=1)
        k = len(rel)
        top = math.sqrt(square[0] if k == 1 else np.maximum.reduce(square))
        if top > DROP_DISTANCE_M:
            dist = np.sqrt(square)
            k = int(np.flatnonzero(dist > DROP_DISTANCE_M)[0]) + 1
            top = float(dist[:k].max())
            self.dropped = True
        if top > self.slip_m:
            self.slip_m = top
        prev = rel[k - 2] if k > 1 else self.prev
        last = rel[k - 1]
        if prev is None:
            self.speed_m_s = 0.0
        else:
            step = last - prev
            self.speed_m_s = math.sqrt(step.dot(step)) / self.control_step_s
        self.prev = last
        return k


class Series:
    """The series at control-step ends (plots, recordings), times from the episode's start:
    one row of every series per control step, in one growing array."""

    def __init__(self, t_start_s: float) -> None:
        self.t_start_s = t_start_s
        self._rows, self._n = np.empty((256, _WIDTH)), 0

    def add(self, t: np.ndarray, pads: np.ndarray, command: np.ndarray, pos: np.ndarray,
            quat: np.ndarray, palm: np.ndarray, fingers: np.ndarray) -> None:
        """One row per control step ((k,) or (k, ...) arrays, in the order of `SERIES_WIDTH`)."""
        n, k = self._n, len(t)
        if n + k > len(self._rows):
            grown = np.empty((2 * (n + k), _WIDTH))
            grown[:n] = self._rows[:n]
            self._rows = grown
        np.concatenate(((t - self.t_start_s)[:, None], pads, command[:, None], pos, quat, palm,
                        fingers), axis=1, out=self._rows[n:n + k])
        self._n = n + k

    def arrays(self) -> dict[str, np.ndarray]:
        rows = self._rows[:self._n]
        return {key: rows[:, part].copy() for key, part in _COLUMNS.items()}


def _columns() -> tuple[dict[str, int | slice], int]:
    """Each series' column (a scalar's) or columns in `Series`'s rows, and the rows' width."""
    out, at = {}, 0
    for key, shape in SERIES_WIDTH.items():
        width = int(np.prod(shape))
        out[key] = at if shape == () else slice(at, at + width)
        at += width
    return out, at


_COLUMNS, _WIDTH = _columns()
