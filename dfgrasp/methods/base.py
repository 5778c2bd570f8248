"""What every grasp method shares: its settings, its context and the plan it returns.

A method is a function ``(Observation, MethodContext) -> GraspPlan``. Its context carries the
LLM client, the perception call and the force law; only a method registered with
``needs_truth=True`` (the oracle) is handed the instance's ground truth. Every plan executes
as a policy over the grasp environment (`dfgrasp.env.policies.plan_policy` unless the method
names its own). A method name ``policy:MODULE:FUNCTION`` (``bench run --policy``) registers a
user's policy factory on first use: the episode's grasp is the perceived one, its force is
whatever the policy commands.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated, Any

from pydantic import Field

from dfgrasp.config import settings
from dfgrasp.env.policies import Policy, load_policy_factory, plan_policy
from dfgrasp.errors import NoGraspError
from dfgrasp.reasoning.force_laws import force_for
from dfgrasp.reasoning.images import LONG_SIDE_PX, MAX_LONG_SIDE_PX, MIN_LONG_SIDE_PX
from dfgrasp.registry import Registry
from dfgrasp.types import (GraspPlan, GraspPose, GripperSpec, Observation, Perception, Positive,
                           ProduceInstance)

POLICY_PREFIX = "policy:"


@settings
class MethodSettings:
    """Per-suite knobs of the methods (``[method_settings]`` in a suite file), each checked on
    construction against its range, from a suite file or from Python alike."""

    estimator: str = "obb"  # volume estimator the paper method feeds its agents
    learned_estimator: str = "learned"  # the learned method's: "learned" or "learned-fused"
    samples: Annotated[int, Field(ge=1, le=64)] = 1  # reasoning samples per question, averaged
    temperature: Annotated[float, Field(ge=0, le=2)] = 0.0  # the providers' range
    fixed_force_n: Positive = 5.0  # the naive baseline's one force for everything
    coulomb_safety: Positive = 1.5  # safety factor of the coulomb force law
    deligrasp_step_fraction: Positive = 0.2  # force added on each detected slip, x initial force
    # adaptive force never exceeds this x initial force (1: never raised)
    deligrasp_max_factor: Annotated[float, Field(ge=1)] = 3.0
    deligrasp_slip_speed_m_s: Positive = 0.01  # pad-relative speed that counts as slip
    # long side in pixels of the crop the vision methods send, the same for every provider
    image_px: Annotated[int, Field(ge=MIN_LONG_SIDE_PX, le=MAX_LONG_SIDE_PX)] = LONG_SIDE_PX


@dataclass(frozen=True)
class MethodContext:
    """What a method's ``run`` is handed beside the observation, for one episode: the model
    name and its client (None for a method that asks no model), ``perceive`` (the episode's
    perception, computed once however often it is called), the episode's force law (None for
    a method with its own force), the suite's ``[method_settings]``, the episode's seed, and
    the instance's ground truth only for a method registered with ``needs_truth=True``."""

    model: str
    client: Any  # dfgrasp.reasoning LLM client; None for methods that ask no model
    perceive: Callable[[Observation], Perception]
    force_law: str | None
    settings: MethodSettings
    seed: int
    truth: ProduceInstance | None = None  # oracle only


@dataclass(frozen=True)
class Method:
    """A registered grasp method (``METHODS.add(name, Method(...))``): ``run(obs, ctx)``
    returns its `GraspPlan` (a pose and a planned force), ``policy(plan, gripper)`` the policy
    that executes it (default `plan_policy`: the force held, or stepped up on slip), and
    ``ready()`` raises, before a run starts, what keeps the method from running (a missing
    checkpoint). ``uses_model``: it asks an LLM (one series per model); ``default_force_law``:
    the law it runs under when a suite names none (None: it sets its own force);
    ``own_law``: the law is part of it (suites cannot swap it); ``needs_truth``: it is handed
    the ground truth (the oracle only); ``sees``: it sends the model the camera's crop of the
    target (it needs a vision model), ``text_counterpart`` naming the method without the image
    that the report puts beside it."""

    name: str
    run: Callable[[Observation, MethodContext], GraspPlan]
    uses_model: bool  # asks an LLM (runs once per model)
    default_force_law: str | None  # None: the method computes its own force
    needs_truth: bool = False
    own_law: bool = False  # the law is part of the method (DeliGrasp): suites cannot swap it
    description: str = ""
    sees: bool = False  # sends the model the camera's crop of the target: needs a vision model
    text_counterpart: str = ""  # a seeing method's method without the image (the report pairs them)
    policy: Callable[[GraspPlan, GripperSpec], Policy] = plan_policy
    # called before a run starts: raises what keeps the method from running (a checkpoint)
    ready: Callable[[], object] = lambda: None


class MethodRegistry(Registry[Method]):
    """The registry of methods, which also resolves ``policy:MODULE:FUNCTION`` names.

    A user policy is loaded on first use and kept apart from the built-in methods, so the
    listings and every loop over the registry see the built-in methods only (a policy run
    earlier in the same process does not join them)."""

    def __init__(self, kind: str) -> None:
        super().__init__(kind, plugins="dfgrasp.methods")
        self._policies: dict[str, Method] = {}

    def canonical(self, name: str) -> str:
        if name.startswith(POLICY_PREFIX):
            if name not in self._policies:
                self._policies[name] = user_method(name)
            return name
        return super().canonical(name)

    def get(self, name: str) -> Method:
        if name.startswith(POLICY_PREFIX):
            return self._policies[self.canonical(name)]
        return super().get(name)


def user_method(name: str) -> Method:
    """A user's policy factory ``make_policy(label, perception) -> policy`` as a method."""
    factory = load_policy_factory(name[len(POLICY_PREFIX):])

    def run(obs: Observation, ctx: MethodContext) -> GraspPlan:
        perception = ctx.perceive(obs)
        # The policy decides the force as it goes: the plan has none (NaN) of its own.
        return GraspPlan(name, float("nan"), grasp_pose(perception), None, perception=perception)

    def policy(plan: GraspPlan, gripper: GripperSpec) -> Policy:
        return factory(plan.perception.label, plan.perception)

    return Method(name, run, False, None, description=f"user policy {name[len(POLICY_PREFIX):]}",
                  policy=policy)


METHODS: MethodRegistry = MethodRegistry("method")


def law_force(ctx: MethodContext, mass_kg: float, friction: float) -> float:
    """The context's force law; the coulomb law carries the suite's safety factor."""
    safety = ctx.settings.coulomb_safety if ctx.force_law == "coulomb" else 1.0
    return force_for(ctx.force_law, mass_kg, friction, safety_factor=safety)


def grasp_pose(perception: Perception) -> GraspPose:
    """The perceived pinch, or a `no_grasp` episode when perception found none."""
    if perception.grasp is None:
        raise NoGraspError(perception.no_grasp_reason or "perception found no feasible grasp")
    return perception.grasp
