"""The ``ranked`` grasp planner: the geometric planner's pinch and its neighbours, ranked by a
small network that predicts which holds (a Dex-Net 2.0 / GQ-CNN-style candidate ranker).

From the fused target cloud alone (``GraspInput``; never the true geometry, mass, friction or
F_min) it lays the candidate grid of ``ranked_candidates`` (the geometric pinch among them),
describes each by its pinch-aligned height image and a few numbers, scores them with the
network of ``ranked_net`` and executes the most probable, unless the geometric pinch is within
the checkpoint's margin of it. A cloud with no feasible candidate is a ``no_grasp`` with the
geometric planner's reason.
"""

from __future__ import annotations

import functools

from dfgrasp.learned.ranked_candidates import describe
from dfgrasp.learned.volume_model import deterministic
from dfgrasp.perception.grasp import GRASP_PLANNERS, GraspInput, GraspResult, grasp_rect, plan_grasp


@functools.lru_cache(maxsize=2)
def _loaded(path: str):
    """(network, payload), loaded once per process; inference on one torch thread."""
    from dfgrasp.learned.ranked_net import load  # deferred: imports torch

    deterministic(1)
    return load(path)


def _model(path: str | None):
    from dfgrasp.learned.ranked_net import checkpoint_path

    return _loaded(str(checkpoint_path()) if path is None else str(path))


def plan_ranked(g: GraspInput, checkpoint: str | None = None) -> GraspResult:
    """The ranked pinch of ``g``'s cloud, or the reason there is none."""
    import numpy as np

    from dfgrasp.learned.ranked_net import choose, probabilities

    pinches, images, scalars = describe(g)
    if not pinches:
        why = plan_grasp(g.points_m, g.table_z_m, g.gripper, g.frame, g.clearance_m).reason
        return GraspResult(None, None, why or "no feasible pinch candidate on the target's cloud")
    model, payload = _model(checkpoint)
    p = probabilities(model, images, scalars)
    pick = choose(p, np.array([c.geometric for c in pinches]), payload["margin"])
    pose = pinches[pick].pose
    return GraspResult(grasp_rect(pose, g.gripper, g.frame), pose)


@GRASP_PLANNERS.register("ranked")
def _ranked(g: GraspInput) -> GraspResult:
    return plan_ranked(g)
