"""Fixtures of the reasoning tests: a hermetic environment and loopback fake LLM servers.

``SeeingServer`` is the test's vision model: it decodes the images it is sent and answers
from them.

The fake servers speak OpenAI chat-completions or Anthropic messages on 127.0.0.1. Each
replays a script of responses (a reply text, an HTTP error with headers, a delay) and, once
the script is used up, answers the way the offline ``table`` model would, so that a whole
estimate can run against it. Every request is recorded, and so is the peak number in flight.
"""

from __future__ import annotations

import base64
import json
import os
import threading
import time
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import cv2
import numpy as np
import pytest

from dfgrasp.reasoning.models import breaker
from dfgrasp.reasoning.models.breaker import Breakers
from dfgrasp.reasoning.models.offline import TableModel
from dfgrasp.reasoning.models.provider import ProviderRequest
from dfgrasp.reasoning.models.registry import models
from dfgrasp.types import Message


@pytest.fixture(autouse=True)
def hermetic_env(monkeypatch, tmp_path):
    """No real key, base URL or cache directory of the developer's leaks into a test."""
    for var in list(os.environ):
        if var.startswith("DFGRASP_"):
            monkeypatch.delenv(var)
    for _, spec in models().items():
        if spec.key_env:
            monkeypatch.delenv(spec.key_env, raising=False)
    monkeypatch.setenv("DFGRASP_CACHE_DIR", str(tmp_path / "default-cache"))


@pytest.fixture(autouse=True)
def fresh_breakers():
    """Each test counts its own failures: one test's 5xx answers open no breaker of another."""
    previous = breaker.activate(Breakers())
    yield breaker.active()
    breaker.activate(previous)


@dataclass
class Scripted:
    reply: str | None = None  # a 200 response carrying this assistant text
    status: int = 200
    headers: dict[str, str] = field(default_factory=dict)
    delay_s: float = 0.0
    stop: str | None = None  # finish reason to report (default: a normal stop)


class FakeServer:
    INPUT_TOKENS = 100  # every reply reports this usage, so cost is easy to check
    OUTPUT_TOKENS = 20

    def __init__(self, wire: str) -> None:
        self.wire = wire  # "openai" or "anthropic"
        self.script: list[Scripted] = []
        self.requests: list[dict] = []
        self.hold_s = 0.0  # delay every default answer (concurrency tests)
        self.max_in_flight = 0
        self._in_flight = 0
        self._lock = threading.Lock()
        # .headers, .path: those of the request this thread serves
        self._local = threading.local()
        self._httpd = ThreadingHTTPServer(("127.0.0.1", 0), self._handler())
        self._httpd.daemon_threads = True
        self._httpd.block_on_close = False  # a hung handler must not block teardown
        # A short poll interval keeps shutdown() at teardown from waiting 0.5 s.
        self._thread = threading.Thread(
            target=self._httpd.serve_forever, kwargs={"poll_interval": 0.01}, daemon=True
        )
        self._thread.start()

    def then(self, times: int = 1, **step: object) -> FakeServer:
        """Queue ``times`` responses (see :class:`Scripted`); chainable."""
        self.script.extend(Scripted(**step) for _ in range(times))  # type: ignore[arg-type]
        return self

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self._httpd.server_address[1]}/v1"

    def close(self) -> None:
        self._httpd.shutdown()
        self._httpd.server_close()

    def respond(self, body: dict) -> tuple[int, dict[str, str], bytes, float]:
        with self._lock:
            step = self.script.pop(0) if self.script else Scripted(delay_s=self.hold_s)
        if step.status != 200:
            return step.status, step.headers, b'{"error": "scripted"}', step.delay_s
        text = step.reply if step.reply is not None else self._table_answer(body)
        return (
            200,
            step.headers,
            json.dumps(self._wire_reply(text, step.stop)).encode(),
            step.delay_s,
        )

    def _table_answer(self, body: dict) -> str:
        messages = tuple(Message(m["role"], text_of(m["content"])) for m in body["messages"])
        if self.wire == "anthropic" and body.get("system"):
            messages = (Message("system", body["system"]), *messages)
        request = ProviderRequest(
            body["model"], messages, body.get("temperature", 0.0), body.get("seed", 0), 100
        )
        return TableModel().complete(request, post=None).text

    def _wire_reply(self, text: str, stop: str | None) -> dict:
        if self.wire == "openai":
            return {
                "choices": [
                    {
                        "message": {"role": "assistant", "content": text},
                        "finish_reason": stop or "stop",
                    }
                ],
                "usage": {
                    "prompt_tokens": self.INPUT_TOKENS,
                    "completion_tokens": self.OUTPUT_TOKENS,
                },
            }
        return {
            "content": [{"type": "text", "text": text}],
            "stop_reason": stop or "end_turn",
            "usage": {"input_tokens": self.INPUT_TOKENS, "output_tokens": self.OUTPUT_TOKENS},
        }

    def _handler(self) -> type[BaseHTTPRequestHandler]:
        server = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self) -> None:
                body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
                with server._lock:
                    server.requests.append(
                        {"path": self.path, "headers": dict(self.headers), "json": body}
                    )
                    server._in_flight += 1
                    server.max_in_flight = max(server.max_in_flight, server._in_flight)
                server._local.headers = dict(self.headers)
                server._local.path = self.path
                held = True
                try:
                    status, headers, payload, delay = server.respond(body)
                    time.sleep(delay)
                    # The request stops counting as in flight before its answer leaves: the
                    # client may send the next one as soon as it has read this one.
                    with server._lock:
                        server._in_flight -= 1
                    held = False
                    self.send_response(status)
                    for name, value in headers.items():
                        self.send_header(name, value)
                    self.send_header("Content-Type", "application/json")
                    self.send_header("Content-Length", str(len(payload)))
                    self.end_headers()
                    self.wfile.write(payload)
                except (BrokenPipeError, ConnectionResetError):
                    pass  # the client timed out and hung up, as the hang tests intend
                finally:
                    if held:
                        with server._lock:
                            server._in_flight -= 1

            def log_message(self, *args: object) -> None:
                pass

        return Handler


def text_of(content: str | list[dict]) -> str:
    """A message's text, also when it came as content parts with images beside it."""
    if isinstance(content, str):
        return content
    return "".join(part["text"] for part in content if part["type"] == "text")


@pytest.fixture
def openai_server():
    server = FakeServer("openai")
    yield server
    server.close()


@pytest.fixture
def anthropic_server():
    server = FakeServer("anthropic")
    yield server
    server.close()


@pytest.fixture
def gpt4o_env(monkeypatch, openai_server):
    """Point the registry's gpt4o at the loopback OpenAI-style server."""
    monkeypatch.setenv("DFGRASP_GPT4O_BASE_URL", openai_server.url)
    monkeypatch.setenv("DFGRASP_GPT4O_API_KEY", "test-key")
    return openai_server


@pytest.fixture
def claude_env(monkeypatch, anthropic_server):
    monkeypatch.setenv("DFGRASP_CLAUDE_3_5_SONNET_BASE_URL", anthropic_server.url)
    monkeypatch.setenv("DFGRASP_CLAUDE_3_5_SONNET_API_KEY", "test-key")
    return anthropic_server


class SeeingServer(FakeServer):
    """A vision model on 127.0.0.1 that looks: it decodes the PNG or JPEG each request carries
    (an OpenAI ``image_url`` data URL, or an Anthropic base64 ``image`` block), keeps it in
    ``images`` and states a mass that grows with the item's pixel count (``mass_of``); the rest
    of its answer is the table model's. An image it cannot decode gets a 400, and so does
    every image when ``rejects`` (a server whose model takes text only)."""

    KG_PER_ITEM_PIXEL = 1e-6
    IMAGE_TOKENS = 255  # what the usage of a request with one image adds

    def __init__(self, wire: str = "openai", rejects: bool = False) -> None:
        super().__init__(wire)
        self.rejects = rejects
        self.images: list[np.ndarray] = []  # (H, W, 3) uint8 RGB, as decoded, in arrival order
        self.encoded: list[bytes] = []

    @staticmethod
    def mass_of(rgb: np.ndarray) -> float:
        """Pixels unlike the crop's border (the table around the item), times a constant."""
        border = np.concatenate([rgb[0], rgb[-1], rgb[:, 0], rgb[:, -1]]).astype(float)
        distance = np.linalg.norm(rgb.astype(float) - np.median(border, axis=0), axis=-1)
        return float(np.count_nonzero(distance > 60) * SeeingServer.KG_PER_ITEM_PIXEL)

    def respond(self, body: dict):
        encoded = [_image_bytes(part) for m in body["messages"] if isinstance(m["content"], list)
                   for part in m["content"] if part["type"] in ("image_url", "image")]
        if encoded and self.rejects:
            return 400, {}, b'{"error": {"message": "image input not supported"}}', 0.0
        decoded = [cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
                   for data in encoded]
        if any(image is None for image in decoded):
            return 400, {}, b'{"error": {"message": "could not decode image"}}', 0.0
        rgb = [cv2.cvtColor(image, cv2.COLOR_BGR2RGB) for image in decoded]
        with self._lock:
            self.images += rgb
            self.encoded += encoded
        text = self._table_answer(body)
        if rgb:
            values = json.loads(text[text.index("{"):text.rindex("}") + 1])
            if "mass_kg" in values:
                values["mass_kg"] = self.mass_of(rgb[0])
            text = "I looked.\n```json\n" + json.dumps(values) + "\n```"
        reply = self._wire_reply(text, None)
        usage = reply["usage"]
        key = "prompt_tokens" if self.wire == "openai" else "input_tokens"
        usage[key] += self.IMAGE_TOKENS * len(rgb)
        return 200, {}, json.dumps(reply).encode(), 0.0


def _image_bytes(part: dict) -> bytes:
    if part["type"] == "image_url":
        url = part["image_url"]["url"]
        head, _, data = url.partition(",")
        assert head in ("data:image/png;base64", "data:image/jpeg;base64"), head
    else:
        assert part["source"]["type"] == "base64", part["source"]
        data = part["source"]["data"]
    return base64.b64decode(data)


@pytest.fixture
def seeing_server():
    server = SeeingServer()
    yield server
    server.close()
