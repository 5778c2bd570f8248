"""The text panels of an episode recording, as Markdown: the outcome and the LLM exchange."""

from __future__ import annotations

from collections.abc import Sequence

from dfgrasp.records import EpisodeResult, ExecutionTrace
from dfgrasp.types import LLMCall, PromptImage

# (row field, label, scale, unit) of the outcome table
OUTCOME_FIELDS = (
    ("predicted_force_n", "planned force", 1.0, "N"),
    ("executed_force_n", "executed force", 1.0, "N"),
    ("ref_force_n", "F_min (reference)", 1.0, "N"),
    ("crush_force_n", "F_crush", 1.0, "N"),
    ("peak_force_n", "peak pad force", 1.0, "N"),
    ("true_mass_kg", "true mass", 1000.0, "g"),
    ("est_mass_kg", "estimated mass", 1000.0, "g"),
    ("true_friction", "true friction", 1.0, ""),
    ("est_friction", "estimated friction", 1.0, ""),
    ("slip_m", "slip", 1000.0, "mm"),
    ("lift_height_m", "lift height", 1000.0, "mm"),
    ("peak_indentation_m", "peak indentation", 1000.0, "mm"),
)


def _fence(text: str) -> str:
    """A code block that no backticks inside ``text`` can close."""
    longest = max((len(line) for line in map(str.strip, text.splitlines())
                   if line and set(line) == {"`"}), default=0)
    ticks = "`" * max(3, longest + 1)
    return f"{ticks}text\n{text}\n{ticks}"


def outcome_markdown(row: EpisodeResult, trace: ExecutionTrace | None) -> str:
    lines = [f"# {row.outcome}", "", row.reason, "",
             f"`{row.key}`", "", "| quantity | value |", "|---|---|",
             f"| method | {row.method} ({row.model}), force law {row.force_law or 'own'} |",
             f"| in safe window | {row.in_safe_window} |"]
    for name, label, scale, unit in OUTCOME_FIELDS:
        value = getattr(row, name)
        if value is not None:
            lines.append(f"| {label} | {value * scale:.4g} {unit} |")
    if trace is not None:
        lines.append(f"| contact, dropped | {trace.contact}, {trace.dropped} |")
        lines.append("| phases | " + ", ".join(f"{n} {t:.2f} s" for n, t in trace.phases)
                     + " |")
    if row.error:
        lines += ["", "## error", _fence(row.error)]
    return "\n".join(lines)


def llm_markdown(calls: Sequence[LLMCall], method: str) -> str:
    if not calls:
        return f"No LLM calls: method `{method}` asked none, or the episode ended before."
    parts = []
    for call in calls:
        parsed = ", ".join(f"{k} = {v:.4g}" for k, v in call.values) or repr(call.value)
        head = (f"## {call.agent}: {parsed}\n\n{call.model}, prompt {call.prompt_version}"
                f", {call.input_tokens} + {call.output_tokens} tokens"
                + (", cached" if call.cached else "") + f", {call.latency_s:.2f} s")
        body = [f"**{m.role}**{_image_note(m.images)}\n\n{_fence(m.content)}"
                for m in call.messages]
        parts.append("\n\n".join([head, *body, f"**reply**\n\n{_fence(call.raw_reply)}"]))
    return "\n\n".join(parts)


def _image_note(images: Sequence[PromptImage]) -> str:
    """What a message's images were (the image panel shows them), never their bytes."""
    return "".join(f" + image `{i.sha256[:12]}` ({i.width} x {i.height} px, beside)"
                   for i in images)
