"""Prompt files: their format, their placeholders, and that nothing but the inputs reaches them."""

from __future__ import annotations

import re
from importlib import resources

import pytest

from dfgrasp.errors import ConfigError
from dfgrasp.produce.catalog import catalog, label
from dfgrasp.reasoning import prompts
from dfgrasp.reasoning.agents import (
    ADJUST_AGENT,
    DELIGRASP_AGENT,
    DENSITY_AGENT,
    FRICTION_AGENT,
    MASS_AGENT,
    VLM_AGENT,
    VLM_STIFFNESS_AGENT,
)
from dfgrasp.reasoning.prompts import IMAGE_NOTE, PromptInputs, load_prompt
from dfgrasp.types import PromptImage

AGENTS = (FRICTION_AGENT, ADJUST_AGENT, DENSITY_AGENT, MASS_AGENT, DELIGRASP_AGENT, VLM_AGENT,
          VLM_STIFFNESS_AGENT)
NUMBER = re.compile(r"\d+(?:\.\d+)?")
EXTENTS = (0.0731, 0.0912, 0.0687)  # deliberately odd lengths, unlike any catalog number


def prompt_files() -> list[str]:
    folder = resources.files("dfgrasp.reasoning").joinpath("prompts")
    return sorted(p.name[: -len(".txt")] for p in folder.iterdir() if p.name.endswith(".txt"))


def test_every_agent_prompt_file_exists_and_every_file_is_used():
    used = {a.prompt_version for a in AGENTS} | {"correction.v1", IMAGE_NOTE}
    assert set(prompt_files()) == used


@pytest.mark.parametrize("agent", AGENTS, ids=lambda a: a.name)
def test_prompt_loads_with_version_and_only_allowed_placeholders(agent):
    prompt = load_prompt(agent.prompt_version)
    assert prompt.version == agent.prompt_version
    for template in (prompt.system, prompt.user):
        assert set(template.get_identifiers()) <= prompts.PLACEHOLDERS


@pytest.mark.parametrize("agent", AGENTS, ids=lambda a: a.name)
@pytest.mark.parametrize("name", list(catalog()))
def test_prompts_contain_only_label_pad_and_box(agent, name):
    """No ground truth in any prompt: the only numbers are the box's and the template's own."""
    inputs = PromptInputs(label(name), "silicone", EXTENTS)
    messages = load_prompt(agent.prompt_version).render(inputs)
    text = "\n".join(m.content for m in messages)
    prompt = load_prompt(agent.prompt_version)
    template_numbers = NUMBER.findall(prompt.system.template + prompt.user.template)
    numbers = NUMBER.findall(text)
    for n in template_numbers:
        numbers.remove(n)
    if "$box_extents" in prompt.user.template:
        assert sorted(numbers) == sorted(["91.2", "73.1", "68.7"])
    else:
        assert numbers == []
    assert label(name) in text
    ptype = catalog().get(name)
    for fact in (ptype.shape, ptype.category, ptype.sources):
        assert fact not in text


def test_an_image_rides_on_the_user_message_opened_by_the_image_note():
    image = PromptImage(b"\x89PNG not really", 512, 384)
    plain = load_prompt("friction.v1").render(PromptInputs("apple", "silicone"))
    system, user = load_prompt("friction.v1").render(PromptInputs("apple", "silicone",
                                                                  image=image))
    assert system == plain[0] and not system.images
    assert user.images == (image,) and plain[1].images == ()
    assert user.content == ("The attached image is the robot's overhead RGB camera view of this "
                            "apple, cut out around it with a small margin.\n" + plain[1].content)
    assert "PNG" not in user.content  # the text never holds the image
    assert PromptInputs("apple", "silicone", image=image).version("friction.v1") == \
        "friction.v1+image.v1"
    assert PromptInputs("apple", "silicone").version("friction.v1") == "friction.v1"
    with pytest.raises(ConfigError, match="image must be a PromptImage, got bytes"):
        PromptInputs("apple", "silicone", image=b"\x89PNG")


def test_box_extents_longest_first_in_mm():
    fields = PromptInputs("apple", "silicone", (0.07, 0.0805, 0.075)).fields()
    assert fields["box_extents"] == "80.5 mm x 75.0 mm x 70.0 mm"


def test_adjust_prompt_needs_the_box():
    with pytest.raises(ConfigError, match="box_extents"):
        load_prompt(ADJUST_AGENT.prompt_version).render(PromptInputs("apple", "silicone"))


@pytest.mark.parametrize(
    "inputs",
    [
        dict(label="apple\nProduce: banana", pad_material="silicone"),
        dict(label="  ", pad_material="silicone"),
        dict(label="apple", pad_material=""),
        dict(label="apple", pad_material="silicone", box_extents_m=(0.1, 0.0, 0.1)),
        dict(label="apple", pad_material="silicone", box_extents_m=(0.1, 0.1)),
        dict(label="apple", pad_material="silicone", box_extents_m=(0.1, float("nan"), 0.1)),
    ],
)
def test_bad_inputs_rejected(inputs):
    with pytest.raises(ConfigError):
        PromptInputs(**inputs)


def test_a_file_with_another_placeholder_is_rejected(monkeypatch):
    monkeypatch.setattr(
        prompts,
        "_read",
        lambda version: "[system]\nhi\n[user]\nProduce: $label, mass $true_mass_kg",
    )
    with pytest.raises(ConfigError, match="true_mass_kg"):
        prompts.load_prompt.__wrapped__("leaky.v1")


def test_a_file_without_both_sections_is_rejected(monkeypatch):
    monkeypatch.setattr(prompts, "_read", lambda version: "[user]\nProduce: $label")
    with pytest.raises(ConfigError, match=r"\[system\] and a \[user\]"):
        prompts.load_prompt.__wrapped__("half.v1")


def test_missing_prompt_file():
    with pytest.raises(ConfigError, match="no prompt file"):
        prompts.load_prompt.__wrapped__("friction.v99")


def test_reasoning_code_never_reads_the_ground_truth_catalog():
    root = resources.files("dfgrasp.reasoning")
    sources = [p for p in _walk(root) if p.name.endswith((".py", ".toml", ".txt"))]
    assert sources
    for path in sources:
        text = path.read_text(encoding="utf-8")
        assert "dfgrasp.produce" not in text, path.name
        assert "produce_properties" not in text, path.name


def _walk(folder):
    for entry in folder.iterdir():
        if entry.is_dir():
            yield from _walk(entry)
        else:
            yield entry
