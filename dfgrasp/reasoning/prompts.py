"""Versioned prompt files and the only inputs they may contain.

A prompt lives in ``prompts/<name>.v<N>.txt`` with a ``[system]`` and a ``[user]`` section;
``$label``, ``$pad_material`` and ``$box_extents`` are its only placeholders. Because
:class:`PromptInputs` has no other fields, nothing else a method knows (least of all the
ground truth) can reach a model; its one non-text input is the camera's crop of the target
(``images.target_image``), which a vision method attaches to the user message, whose text
then opens with the line of ``IMAGE_NOTE`` saying what the image is. The call records the
prompt's version as ``<prompt>+image.v1``. A released version is never edited: a change is a
new file, so that cached replies and recorded calls stay tied to the text that produced them.
"""

from __future__ import annotations

import math
import string
from dataclasses import dataclass
from functools import cache
from importlib import resources

from dfgrasp.errors import ConfigError
from dfgrasp.types import Message, PromptImage, Vec3

PLACEHOLDERS = frozenset({"label", "pad_material", "box_extents"})
IMAGE_NOTE = "image.v1"  # the line that opens a user message carrying the target's image


@dataclass(frozen=True)
class PromptInputs:
    """What an agent is told about the target."""

    label: str
    pad_material: str
    box_extents_m: Vec3 | None = None  # the bounding box's three edge lengths
    image: PromptImage | None = None  # the camera's crop of the target (vision methods)

    def __post_init__(self) -> None:
        for name in ("label", "pad_material"):
            text = getattr(self, name)
            # A newline would let one input fake another prompt line.
            if not text.strip() or "\n" in text or "\r" in text:
                raise ConfigError(f"prompt input {name} must be one non-empty line, got {text!r}")
        box = self.box_extents_m
        if box is not None and not (len(box) == 3 and all(math.isfinite(e) and e > 0 for e in box)):
            raise ConfigError(f"box_extents_m must be three positive lengths, got {box!r}")
        if self.image is not None and not isinstance(self.image, PromptImage):
            raise ConfigError(f"image must be a PromptImage, got {type(self.image).__name__}")

    def version(self, prompt_version: str) -> str:
        """What a call records as the version of the text it sent."""
        return f"{prompt_version}+{IMAGE_NOTE}" if self.image is not None else prompt_version

    def fields(self) -> dict[str, str]:
        values = {"label": self.label.strip(), "pad_material": self.pad_material.strip()}
        if self.box_extents_m is not None:
            # Longest first, so the same box measured along other axes reads the same.
            edges = sorted(self.box_extents_m, reverse=True)
            values["box_extents"] = " x ".join(f"{e * 1000:.1f} mm" for e in edges)
        return values


@dataclass(frozen=True)
class Prompt:
    version: str  # "friction.v1": file stem, recorded in every LLMCall and cache key
    system: string.Template
    user: string.Template

    def render(self, inputs: PromptInputs) -> tuple[Message, ...]:
        fields = inputs.fields()
        try:
            system, user = self.system.substitute(fields), self.user.substitute(fields)
        except KeyError as exc:
            raise ConfigError(f"prompt {self.version} needs input {exc.args[0]}") from None
        if inputs.image is None:
            return Message("system", system), Message("user", user)
        note = load_text(IMAGE_NOTE).substitute(fields)
        return Message("system", system), Message("user", f"{note}\n{user}", (inputs.image,))


@cache
def load_prompt(version: str) -> Prompt:
    """The prompt in ``prompts/<version>.txt``, e.g. ``load_prompt("friction.v1")``."""
    sections = _sections(version, _read(version))
    templates = {k: string.Template(v) for k, v in sections.items()}
    for section, template in templates.items():
        unknown = set(template.get_identifiers()) - PLACEHOLDERS
        if unknown or not template.is_valid():
            raise ConfigError(
                f"prompt {version} [{section}] uses {sorted(unknown) or 'an invalid $'}; "
                f"allowed placeholders: {', '.join(sorted(PLACEHOLDERS))}"
            )
    return Prompt(version, templates["system"], templates["user"])


def load_text(version: str) -> string.Template:
    """A single-section file (the correction sent after an unusable reply)."""
    return string.Template(_read(version).strip())


def _read(version: str) -> str:
    path = resources.files("dfgrasp.reasoning").joinpath(f"prompts/{version}.txt")
    if not path.is_file():
        raise ConfigError(f"no prompt file prompts/{version}.txt")
    return path.read_text(encoding="utf-8")


def _sections(version: str, text: str) -> dict[str, str]:
    sections: dict[str, list[str]] = {}
    current = None
    for line in text.splitlines():
        if line.strip() in ("[system]", "[user]"):
            current = line.strip()[1:-1]
            sections[current] = []
        elif current is not None:
            sections[current].append(line)
    if set(sections) != {"system", "user"}:
        raise ConfigError(f"prompt {version} needs exactly a [system] and a [user] section")
    return {name: "\n".join(lines).strip() for name, lines in sections.items()}
