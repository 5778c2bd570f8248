"""The LLM agents: one prompt, the quantities it asks for, and the bounded re-ask loop.

``ask`` sends an agent's prompt through an :class:`LLMClient`, parses the reply strictly
and, when the reply is unusable, shows the model why and asks again, at most
``max_parse_retries`` times. The returned :class:`LLMCall` keeps the exact conversation of
the last ask and its raw reply; token counts and cost add up over every ask.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from dfgrasp.errors import ReplyParseError
from dfgrasp.reasoning.parsing import parse_reply, schema_text
from dfgrasp.reasoning.prompts import PromptInputs, load_prompt, load_text
from dfgrasp.reasoning.quantities import (
    CORRECTION_FACTOR,
    DENSITY,
    FRICTION,
    MASS,
    SPRING_CONSTANT,
    Quantity,
)
from dfgrasp.types import LLMCall, Message

if TYPE_CHECKING:
    from dfgrasp.reasoning.models.client import LLMClient

CORRECTION_PROMPT = "correction.v1"


@dataclass(frozen=True)
class Agent:
    name: str
    prompt_version: str
    quantities: tuple[Quantity, ...]


FRICTION_AGENT = Agent("friction", "friction.v1", (FRICTION,))
ADJUST_AGENT = Agent("adjust", "adjust.v1", (CORRECTION_FACTOR,))
DENSITY_AGENT = Agent("density", "density.v1", (DENSITY,))
MASS_AGENT = Agent("mass", "mass.v1", (MASS,))
DELIGRASP_AGENT = Agent("deligrasp", "deligrasp.v1", (MASS, FRICTION, SPRING_CONSTANT))
# the vision method's one question, with the crop and the box; stiffness where it is asked
VLM_AGENT = Agent("vlm", "vlm.v1", (MASS, FRICTION))
VLM_STIFFNESS_AGENT = Agent("vlm", "vlm-stiffness.v1", (MASS, FRICTION, SPRING_CONSTANT))


@dataclass(frozen=True)
class Answer:
    values: tuple[float, ...]  # SI values, in the order of the agent's quantities
    call: LLMCall


def ask(client: LLMClient, agent: Agent, inputs: PromptInputs, *, sample: int = 0,
        temperature: float = 0.0, seed: int = 0, max_parse_retries: int = 2) -> Answer:
    """Ask ``agent`` about ``inputs`` (with their image, if any); raises ReplyParseError
    after the bounded re-asks."""
    messages = load_prompt(agent.prompt_version).render(inputs)
    version = inputs.version(agent.prompt_version)
    input_tokens = output_tokens = 0
    cost_usd = latency_s = 0.0
    all_cached = True
    attempt = 0
    while True:
        attempt += 1
        reply = client.complete(messages, temperature=temperature, seed=seed, sample=sample,
                                prompt_version=version)
        input_tokens += reply.input_tokens
        output_tokens += reply.output_tokens
        cost_usd += reply.cost_usd
        latency_s += reply.latency_s
        all_cached &= reply.cached
        try:
            values = parse_reply(reply.text, agent.quantities)
        except ReplyParseError as exc:
            reason = str(exc)
            if reply.truncated:
                reason += " (the reply stopped at the token limit)"
            if attempt > max_parse_retries:
                raise ReplyParseError(
                    f"{client.name} gave no usable {agent.name} answer for {inputs.label!r} "
                    f"after {attempt} attempts: {reason}; last reply: {_clip(reply.text)!r}",
                    raw_reply=reply.text, messages=messages) from None
            messages = (*messages, Message("assistant", reply.text), _correction(reason, agent))
            continue
        call = LLMCall(
            agent=agent.name, model=client.name, prompt_version=version, messages=messages,
            raw_reply=reply.text, value=values[0],  # the agent's main quantity
            values=tuple((q.key, v) for q, v in zip(agent.quantities, values)),
            input_tokens=input_tokens, output_tokens=output_tokens, cost_usd=cost_usd,
            cached=all_cached, latency_s=latency_s, attempts=attempt, sample=sample)
        return Answer(values, call)


def _correction(reason: str, agent: Agent) -> Message:
    text = load_text(CORRECTION_PROMPT).substitute(
        reason=reason, schema=schema_text(agent.quantities)
    )
    return Message("user", text)


def _clip(text: str, limit: int = 300) -> str:
    return text if len(text) <= limit else text[:limit] + "..."
