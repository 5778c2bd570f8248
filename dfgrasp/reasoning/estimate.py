"""The reasoning stage's entry points, one per grasp method that asks an LLM.

- ``perception_fusion`` (paper 3.3, eq. 2): FrictionAgent, AdjustAgent and DensityAgent;
  each sample's mass is m = rho * k * V with V the coarse perception volume.
- ``learned_volume_fusion``: the same with a learned volume of the item, so without the
  AdjustAgent: FrictionAgent and DensityAgent, m = rho * V.
- ``reasoning_only`` (paper 4.3): MassAgent and FrictionAgent, from the label alone.
- ``deligrasp`` (Xie et al. 2024): one query for mass, friction and spring constant.
- ``vlm``: one query with the camera's crop of the target and its box, for mass and friction
  and, where asked, the spring constant. ``perception_fusion`` takes the crop too (``image``):
  each of its three agents is then shown it.

Each asks ``samples`` times (sample index 0..samples-1, same seed and temperature) and
reports the mean of every quantity over the samples; ``mass_kg`` is the mean of the
per-sample masses in ``mass_samples_kg`` (what the paper's MAPE and STD use), which for
perception fusion differs slightly from the product of the mean density and factor.
Questions are independent, so they are asked concurrently; the client's own limit bounds
what reaches a server. An unusable reply raises ReplyParseError with the raw text.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from statistics import fmean

from dfgrasp.errors import ConfigError, PerceptionError
from dfgrasp.reasoning.agents import (
    ADJUST_AGENT,
    DELIGRASP_AGENT,
    DENSITY_AGENT,
    FRICTION_AGENT,
    MASS_AGENT,
    VLM_AGENT,
    VLM_STIFFNESS_AGENT,
    Agent,
    Answer,
    ask,
)
from dfgrasp.reasoning.models.client import LLMClient
from dfgrasp.reasoning.prompts import PromptInputs
from dfgrasp.types import LLMCall, PhysicalEstimate, PromptImage, Vec3

# Threads per estimate: enough to overlap the questions of a few samples; the client's
# semaphore, not this, limits concurrent requests to a server.
_MAX_WORKERS = 8


def perception_fusion(
    client: LLMClient,
    label: str,
    pad_material: str,
    box_extents_m: Vec3,
    coarse_volume_m3: float,
    **options,
) -> PhysicalEstimate:
    """The paper's pipeline: friction, volume correction factor and density from the LLM."""
    return _agents_on_volume(client, label, pad_material, coarse_volume_m3, box_extents_m,
                             "coarse volume", **options)


def learned_volume_fusion(
    client: LLMClient,
    label: str,
    pad_material: str,
    volume_m3: float,
    **options,
) -> PhysicalEstimate:
    """The paper's pipeline on a learned volume of the item itself: FrictionAgent and
    DensityAgent, m = rho V. No box, so no AdjustAgent; the factor is recorded as 1."""
    return _agents_on_volume(client, label, pad_material, volume_m3, None, "learned volume",
                             **options)


def _agents_on_volume(
    client: LLMClient,
    label: str,
    pad_material: str,
    volume_m3: float,
    box_extents_m: Vec3 | None,
    what: str,
    *,
    samples: int = 1,
    temperature: float = 0.0,
    seed: int = 0,
    max_parse_retries: int = 2,
    image: PromptImage | None = None,
) -> PhysicalEstimate:
    """FrictionAgent and DensityAgent, and with a box the AdjustAgent's factor k of it:
    m = rho k V (k = 1 without a box); each agent is shown ``image`` when there is one."""
    if not (math.isfinite(volume_m3) and volume_m3 > 0):
        raise PerceptionError(f"{what} must be positive, got {volume_m3!r} m^3")
    if box_extents_m is None:
        inputs = PromptInputs(label, pad_material, image=image)
        agents = (FRICTION_AGENT, DENSITY_AGENT)
    else:
        inputs = PromptInputs(label, pad_material, tuple(box_extents_m), image)
        agents = (FRICTION_AGENT, ADJUST_AGENT, DENSITY_AGENT)
    per_sample = _ask_all(client, agents, inputs, samples, temperature, seed, max_parse_retries)
    friction = [s[0].values[0] for s in per_sample]
    factor = [s[1].values[0] if box_extents_m is not None else 1.0 for s in per_sample]
    density = [s[-1].values[0] for s in per_sample]
    masses = tuple(rho * k * volume_m3 for rho, k in zip(density, factor))
    return PhysicalEstimate(
        label=label,
        mass_kg=fmean(masses),
        friction=fmean(friction),
        correction_factor=fmean(factor),
        density_kg_m3=fmean(density),
        volume_m3=volume_m3,
        mass_samples_kg=masses,
        calls=_calls(per_sample),
    )


def reasoning_only(
    client: LLMClient,
    label: str,
    pad_material: str,
    *,
    samples: int = 1,
    temperature: float = 0.0,
    seed: int = 0,
    max_parse_retries: int = 2,
) -> PhysicalEstimate:
    """The reasoning-only baseline: the model states the mass and the friction."""
    inputs = PromptInputs(label, pad_material)
    agents = (MASS_AGENT, FRICTION_AGENT)
    per_sample = _ask_all(client, agents, inputs, samples, temperature, seed, max_parse_retries)
    masses = tuple(s[0].values[0] for s in per_sample)
    return PhysicalEstimate(
        label=label,
        mass_kg=fmean(masses),
        friction=fmean(s[1].values[0] for s in per_sample),
        mass_samples_kg=masses,
        calls=_calls(per_sample),
    )


def deligrasp(
    client: LLMClient,
    label: str,
    pad_material: str,
    **options,
) -> PhysicalEstimate:
    """DeliGrasp's query: mass, friction and spring constant in one reply."""
    return _one_query(client, DELIGRASP_AGENT, PromptInputs(label, pad_material), **options)


def vlm(
    client: LLMClient,
    label: str,
    pad_material: str,
    box_extents_m: Vec3,
    image: PromptImage,
    *,
    stiffness: bool,
    **options,
) -> PhysicalEstimate:
    """The vision query: the camera's crop of the target and its box's edge lengths; mass and
    friction, and with ``stiffness`` the spring constant, in one reply."""
    if not isinstance(image, PromptImage):
        raise ConfigError(f"the vlm query needs the target's image, got {type(image).__name__}")
    agent = VLM_STIFFNESS_AGENT if stiffness else VLM_AGENT
    inputs = PromptInputs(label, pad_material, tuple(box_extents_m), image)
    return _one_query(client, agent, inputs, **options)


def _one_query(
    client: LLMClient,
    agent: Agent,
    inputs: PromptInputs,
    *,
    samples: int = 1,
    temperature: float = 0.0,
    seed: int = 0,
    max_parse_retries: int = 2,
) -> PhysicalEstimate:
    """One agent asked for (mass, friction[, spring constant]), each averaged over samples."""
    per_sample = _ask_all(client, (agent,), inputs, samples, temperature, seed, max_parse_retries)
    values = [s[0].values for s in per_sample]  # (mass_kg, friction[, spring_constant_n_m])
    masses = tuple(v[0] for v in values)
    return PhysicalEstimate(
        label=inputs.label,
        mass_kg=fmean(masses),
        friction=fmean(v[1] for v in values),
        spring_constant_n_m=fmean(v[2] for v in values) if len(agent.quantities) > 2 else None,
        mass_samples_kg=masses,
        calls=_calls(per_sample),
    )


def _ask_all(
    client: LLMClient,
    agents: Sequence[Agent],
    inputs: PromptInputs,
    samples: int,
    temperature: float,
    seed: int,
    max_parse_retries: int,
) -> list[list[Answer]]:
    """Every agent's answer for every sample: ``result[sample][agent]``."""
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise ConfigError(f"samples must be a positive integer, got {samples!r}")
    if not (math.isfinite(temperature) and temperature >= 0):
        raise ConfigError(f"temperature must be >= 0, got {temperature!r}")
    jobs = [(s, agent) for s in range(samples) for agent in agents]

    def run(job: tuple[int, Agent]) -> Answer:
        sample, agent = job
        return ask(
            client,
            agent,
            inputs,
            sample=sample,
            temperature=temperature,
            seed=seed,
            max_parse_retries=max_parse_retries,
        )

    with ThreadPoolExecutor(max_workers=min(len(jobs), _MAX_WORKERS)) as pool:
        answers = list(pool.map(run, jobs))
    n = len(agents)
    return [answers[i : i + n] for i in range(0, len(answers), n)]


def _calls(per_sample: list[list[Answer]]) -> tuple[LLMCall, ...]:
    return tuple(answer.call for sample in per_sample for answer in sample)
