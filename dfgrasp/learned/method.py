"""``learned``: the paper's pipeline with a learned volume in place of box x AdjustAgent factor.

Perception's cloud goes through the PointNet estimator (``dfgrasp.learned``; ``learned`` on
the primary view by default, ``learned-fused`` by the suite's ``learned_estimator``); the LLM's
FrictionAgent and DensityAgent give mu and rho from the label, whatever the model; m = rho V
and the force from the force law, as for ``paper``.
"""

from __future__ import annotations

from dfgrasp.errors import ConfigError
from dfgrasp.methods.base import METHODS, Method, MethodContext, grasp_pose, law_force
from dfgrasp.reasoning import estimate
from dfgrasp.types import GraspPlan, Observation

LEARNED_ESTIMATORS = ("learned", "learned-fused")


def learned(obs: Observation, ctx: MethodContext) -> GraspPlan:
    name = ctx.settings.learned_estimator
    if name not in LEARNED_ESTIMATORS:
        raise ConfigError(f"learned_estimator {name!r} is not a learned estimator; valid: "
                          f"{', '.join(LEARNED_ESTIMATORS)}")
    perception = ctx.perceive(obs)
    pose = grasp_pose(perception)
    est = estimate.learned_volume_fusion(
        ctx.client, obs.target_label, obs.gripper.pad_material,
        perception.volume(name).volume_m3, samples=ctx.settings.samples,
        temperature=ctx.settings.temperature, seed=ctx.seed,
    )
    force = law_force(ctx, est.mass_kg, est.friction)
    return GraspPlan("learned", force, pose, ctx.force_law, est, perception=perception)


METHODS.add("learned", Method("learned", learned, True, "paper",
                              description="learned volume (PointNet on the cloud) + friction "
                                          "and density agents"))
