"""Images through the client against loopback vision servers: each wire format, the cache,
tokens and cost, and the refusals (a model that reads text only, a server that rejects the
image or cannot decode it), none of which shows the image's bytes."""

from __future__ import annotations

import base64
import dataclasses

import cv2
import numpy as np
import pytest

from dfgrasp.errors import ConfigError, ModelError
from dfgrasp.reasoning.images import target_image
from dfgrasp.reasoning.models import get_client
from dfgrasp.reasoning.prompts import PromptInputs, load_prompt
from dfgrasp.types import PromptImage
from tests.reasoning.conftest import FakeServer, SeeingServer

RGB = np.zeros((120, 160, 3), np.uint8)
RGB[...] = (150, 120, 90)  # a table
cv2.circle(RGB, (80, 60), 25, (200, 20, 20), -1)  # a red item on it
IMAGE = target_image(RGB, (55.0, 35.0, 105.0, 85.0))


def messages(image: PromptImage = IMAGE):
    return load_prompt("vlm.v1").render(PromptInputs("apple", "silicone", (0.07, 0.07, 0.06),
                                                     image))


def ask(client, image: PromptImage = IMAGE, **kwargs):
    return client.complete(messages(image), prompt_version="vlm.v1+image.v1", **kwargs)


@pytest.fixture
def server(request, monkeypatch):
    """A SeeingServer behind gpt4o (``openai``) or claude-3.5-sonnet (``anthropic``)."""
    wire = getattr(request, "param", "openai")
    seeing = SeeingServer(wire)
    prefix = "DFGRASP_GPT4O" if wire == "openai" else "DFGRASP_CLAUDE_3_5_SONNET"
    monkeypatch.setenv(f"{prefix}_BASE_URL", seeing.url)
    monkeypatch.setenv(f"{prefix}_API_KEY", "test-key")
    yield seeing
    seeing.close()


def client_for(name: str, tmp_path):
    return get_client(name, cache_dir=tmp_path / "cache", backoff_base_s=0.01)


def test_openai_wire_sends_the_png_as_an_image_url_data_url(server, tmp_path):
    with client_for("gpt4o", tmp_path) as client:
        reply = ask(client)
    (request,) = server.requests
    system, user = request["json"]["messages"]
    assert system == {"role": "system", "content": messages()[0].content}  # text stays a string
    text, image = user["content"]
    assert text == {"type": "text", "text": messages()[1].content}
    assert image["type"] == "image_url"
    url = image["image_url"]["url"]
    assert url == "data:image/png;base64," + base64.b64encode(IMAGE.png).decode()
    assert server.encoded == [IMAGE.png]
    assert server.images[0].shape == (IMAGE.height, IMAGE.width, 3) and IMAGE.width == 512
    # the mass the server read off the image: the red disc, about pi (25 * 512 / 60)^2 pixels
    mass = SeeingServer.mass_of(server.images[0])
    assert f'"mass_kg": {mass}' in reply.text and mass == pytest.approx(0.1430, rel=0.02)
    # usage counts the image's tokens, and cost prices them
    assert reply.input_tokens == FakeServer.INPUT_TOKENS + SeeingServer.IMAGE_TOKENS
    assert reply.cost_usd == pytest.approx((reply.input_tokens * 2.50
                                            + reply.output_tokens * 10.00) / 1e6)


@pytest.mark.parametrize("server", ["anthropic"], indirect=True)
def test_anthropic_wire_sends_a_base64_image_block_before_the_text(server, tmp_path):
    with client_for("claude-3.5-sonnet", tmp_path) as client:
        reply = ask(client)
    (request,) = server.requests
    body = request["json"]
    assert body["system"] == messages()[0].content
    (user,) = body["messages"]
    image, text = user["content"]
    assert image == {"type": "image", "source": {"type": "base64", "media_type": "image/png",
                                                 "data": base64.b64encode(IMAGE.png).decode()}}
    assert text == {"type": "text", "text": messages()[1].content}
    assert server.encoded == [IMAGE.png]
    assert reply.input_tokens == FakeServer.INPUT_TOKENS + SeeingServer.IMAGE_TOKENS
    assert reply.cost_usd == pytest.approx((reply.input_tokens * 3.00
                                            + reply.output_tokens * 15.00) / 1e6)


def test_the_cache_tells_images_apart_by_their_hash(server, tmp_path):
    other = target_image(RGB, (0.0, 0.0, 160.0, 120.0))
    with client_for("gpt4o", tmp_path) as client:
        first = ask(client)
        again = ask(client)
        changed = ask(client, other)
    assert len(server.requests) == 2  # the same text and image again came from the cache
    assert again.cached and not first.cached and not changed.cached
    assert again.text == first.text and changed.text != first.text
    assert again.input_tokens == first.input_tokens  # the cached reply keeps what it cost
    stored = "".join(p.read_text() for p in (tmp_path / "cache").rglob("*.json"))
    assert base64.b64encode(IMAGE.png).decode()[:40] not in stored  # no image in the cache


def test_a_model_that_reads_text_only_refuses_an_image_before_any_request(server, tmp_path,
                                                                           monkeypatch):
    monkeypatch.setenv("DFGRASP_QWEN14B_BASE_URL", server.url)
    for name in ("qwen14b", "table"):
        with client_for(name, tmp_path) as client:
            with pytest.raises(ConfigError, match=rf"{name} takes no images \(models.toml: "
                                                  r"vision = false\), and this request carries "
                                                  r"1; models that do: gpt4o, qwen-vl-max"):
                ask(client)
    assert server.requests == []


@pytest.mark.parametrize(("image", "rejects", "why"), [
    (IMAGE, True, "image input not supported"),
    (PromptImage(b"\x89PNG\r\n\x1a\n but then garbage", 512, 512), False,
     "could not decode image"),
], ids=["rejected", "malformed"])
def test_a_server_that_refuses_the_image_says_so_without_its_bytes(server, tmp_path, image,
                                                                     rejects, why):
    server.rejects = rejects
    with client_for("gpt4o", tmp_path) as client:
        with pytest.raises(ModelError) as caught:
            ask(client, image)
    message = str(caught.value)
    assert "answered HTTP 400" in message and why in message
    assert (f"(the request carried a {image.width}x{image.height} px PNG image: does 'gpt-4o' "
            "at this server take images?)") in message
    assert base64.b64encode(image.png).decode()[:16] not in message
    assert len(server.requests) == 1  # a 400 is not retried


def test_a_4xx_to_a_text_request_has_no_image_hint(openai_server, tmp_path, monkeypatch):
    monkeypatch.setenv("DFGRASP_GPT4O_BASE_URL", openai_server.url)
    monkeypatch.setenv("DFGRASP_GPT4O_API_KEY", "test-key")
    openai_server.then(status=400)
    text_only = tuple(dataclasses.replace(m, images=()) for m in messages())
    with client_for("gpt4o", tmp_path) as client:
        with pytest.raises(ModelError) as caught:
            client.complete(text_only, prompt_version="vlm.v1")
    assert "answered HTTP 400" in str(caught.value) and "image" not in str(caught.value)
