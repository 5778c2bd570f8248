"""The LLM methods: the paper's perception fusion, reasoning-only, DeliGrasp, and the two
that show a vision-language model the item.

- ``paper`` (section 3): perception's coarse box volume V, then FrictionAgent (mu),
  AdjustAgent (volume correction k from the box's edge lengths) and DensityAgent (rho);
  m = rho k V (eq. 2); the force from the force law (eq. 3 by default).
- ``reasoning-only`` (section 4.3): the model states the mass from the label alone.
- ``deligrasp`` (Xie et al. 2024): the model states mass, friction and spring constant;
  initial force m g / mu; on slip the gripper adds a force step (executed in the simulator).
- ``vlm``: one request with the primary view's RGB crop of the target (its detection box,
  ``reasoning.images``), the perceived box's edge lengths and the label; the model states
  mass and friction; the force from the force law. Under the ``deligrasp`` law it is also
  asked the spring constant, and the plan reacts to slip as DeliGrasp's does.
- ``paper-vlm``: ``paper`` with each of its three agents also shown the crop.
"""

from __future__ import annotations

from dfgrasp.methods.base import METHODS, Method, MethodContext, grasp_pose, law_force
from dfgrasp.reasoning import estimate
from dfgrasp.reasoning.images import target_image
from dfgrasp.types import (AdaptiveForce, GraspPlan, Observation, Perception, PhysicalEstimate,
                           PromptImage)


def paper(obs: Observation, ctx: MethodContext) -> GraspPlan:
    return _fusion("paper", obs, ctx, sees=False)


def paper_vlm(obs: Observation, ctx: MethodContext) -> GraspPlan:
    return _fusion("paper-vlm", obs, ctx, sees=True)


def _fusion(name: str, obs: Observation, ctx: MethodContext, sees: bool) -> GraspPlan:
    perception = ctx.perceive(obs)
    pose = grasp_pose(perception)
    volume = perception.volume(ctx.settings.estimator)
    box = volume.box or perception.box
    est = estimate.perception_fusion(
        ctx.client, obs.target_label, obs.gripper.pad_material, tuple(box.extents_m),
        volume.volume_m3, samples=ctx.settings.samples, temperature=ctx.settings.temperature,
        seed=ctx.seed, image=_image(obs, perception, ctx) if sees else None,
    )
    force = law_force(ctx, est.mass_kg, est.friction)
    return GraspPlan(name, force, pose, ctx.force_law, est, perception=perception)


def _image(obs: Observation, perception: Perception, ctx: MethodContext) -> PromptImage:
    """The primary view's RGB cut to the target's detection box, at the suite's size."""
    return target_image(obs.frames[0].rgb, perception.box_px, ctx.settings.image_px)


def reasoning_only(obs: Observation, ctx: MethodContext) -> GraspPlan:
    perception = ctx.perceive(obs)  # for the grasp pose only; the mass comes from the label
    pose = grasp_pose(perception)
    est = estimate.reasoning_only(
        ctx.client, obs.target_label, obs.gripper.pad_material,
        samples=ctx.settings.samples, temperature=ctx.settings.temperature, seed=ctx.seed,
    )
    force = law_force(ctx, est.mass_kg, est.friction)
    return GraspPlan("reasoning-only", force, pose, ctx.force_law, est, perception=perception)


def deligrasp(obs: Observation, ctx: MethodContext) -> GraspPlan:
    perception = ctx.perceive(obs)
    pose = grasp_pose(perception)
    est = estimate.deligrasp(
        ctx.client, obs.target_label, obs.gripper.pad_material,
        samples=ctx.settings.samples, temperature=ctx.settings.temperature, seed=ctx.seed,
    )
    force = law_force(ctx, est.mass_kg, est.friction)
    return GraspPlan("deligrasp", force, pose, ctx.force_law, est,
                     _slip_steps(obs, ctx, force, est), perception)


def vlm(obs: Observation, ctx: MethodContext) -> GraspPlan:
    perception = ctx.perceive(obs)
    pose = grasp_pose(perception)
    stiffness = ctx.force_law == "deligrasp"
    box = perception.volume(ctx.settings.estimator).box or perception.box  # as paper's
    est = estimate.vlm(
        ctx.client, obs.target_label, obs.gripper.pad_material, tuple(box.extents_m),
        _image(obs, perception, ctx), stiffness=stiffness, samples=ctx.settings.samples,
        temperature=ctx.settings.temperature, seed=ctx.seed,
    )
    force = law_force(ctx, est.mass_kg, est.friction)
    adaptive = _slip_steps(obs, ctx, force, est) if stiffness else None
    return GraspPlan("vlm", force, pose, ctx.force_law, est, adaptive, perception)


def _slip_steps(obs: Observation, ctx: MethodContext, force: float,
                est: PhysicalEstimate) -> AdaptiveForce:
    """DeliGrasp's reaction to slip: force steps of a share of the initial force, capped."""
    s = ctx.settings
    return AdaptiveForce(
        step_n=s.deligrasp_step_fraction * force,
        max_force_n=min(s.deligrasp_max_factor * force, obs.gripper.max_force_n),
        slip_speed_m_s=s.deligrasp_slip_speed_m_s,
        stiffness_n_m=est.spring_constant_n_m,
    )


METHODS.add("paper", Method("paper", paper, True, "paper",
                            description="perception fusion: box volume + three agents (paper)"))
METHODS.add("reasoning-only", Method("reasoning-only", reasoning_only, True, "paper",
                                     description="the LLM states the mass from the label"))
METHODS.add("deligrasp", Method("deligrasp", deligrasp, True, "deligrasp", own_law=True,
                                description="DeliGrasp: LLM mass, friction, stiffness; "
                                            "m g / mu with slip-triggered force steps"))
METHODS.add("paper-vlm", Method("paper-vlm", paper_vlm, True, "paper", sees=True,
                                text_counterpart="paper",
                                description="paper, each agent also shown the camera's crop "
                                            "of the item (needs a vision model)"))
METHODS.add("vlm", Method("vlm", vlm, True, "deligrasp", sees=True,
                          text_counterpart="deligrasp",
                          description="one request with the camera's crop, box and label: "
                                      "mass, friction (stiffness and slip steps under the "
                                      "deligrasp law; needs a vision model)"))
