"""Every checkpoint file that can decide an episode, by name.

A run records the SHA-256 of each in its ``run.json`` and a resume with other files is refused
(``bench.identity``), so one run's rows never mix two models. The learned volume models decide
the ``volumes`` of every row and the ``learned`` method's estimate; the grasp network decides
the grasp of the ``learned`` planner, the ranker that of the ``ranked`` planner; the grip
controller decides the force of ``rl-grip``.
"""

from __future__ import annotations

from pathlib import Path

from dfgrasp.learned import checkpoint, grasp_net, ranked_net
from dfgrasp.learned.grip import checkpoint as grip_checkpoint


def deciding_files() -> dict[str, Path]:
    """name -> the file the learned stages load now (an environment variable may point
    elsewhere than the packaged one)."""
    return {"volume": checkpoint.checkpoint_path(), "grasp": grasp_net.checkpoint_path(),
            "grip": grip_checkpoint.checkpoint_path(), "ranked": ranked_net.checkpoint_path()}
