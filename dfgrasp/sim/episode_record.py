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
        # np.linalg.norm's own sums, without its overhead (this runs every control step)
        diff = rel - self.ref
        dist = np.sqrt(np.add.reduce(diff * diff, axis=1))
        k, top = len(rel), float(dist.max())
        if top > DROP_DISTANCE_M:
            k = int(np.flatnonzero(dist > DROP_DISTANCE_M)[0]) + 1
            top = float(dist[:k].max())
            self.dropped = True
        if top > self.slip_m:
            self.slip_m = top
        prev = rel[k - 2] if k > 1 else self.prev
        if prev is None:
            self.speed_m_s = 0.0
        else:
            step = rel[k - 1] - prev
            self.speed_m_s = math.sqrt(step.dot(step)) / self.control_step_s
        self.prev = rel[k - 1]
        return k


class Series:
    """The series at control-step ends (plots, recordings), times from the episode's start."""

    def __init__(self, t_start_s: float) -> None:
        self.t_start_s = t_start_s
        self.rows: dict[str, list[np.ndarray]] = {k: [] for k in SERIES_WIDTH}

    def add(self, t: np.ndarray, pads: np.ndarray, command: np.ndarray, pos: np.ndarray,
            quat: np.ndarray, palm: np.ndarray, fingers: np.ndarray) -> None:
        """One row per control step ((k,) or (k, ...) arrays)."""
        for key, rows in (("time", t - self.t_start_s), ("force", pads), ("command", command),
                          ("obj_pos", pos), ("obj_quat", quat), ("palm_pos", palm),
                          ("fingers", fingers)):
            self.rows[key].append(np.array(rows, dtype=np.float64))

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: np.concatenate(v) if v else np.empty((0, *SERIES_WIDTH[k]))
                for k, v in self.rows.items()}
