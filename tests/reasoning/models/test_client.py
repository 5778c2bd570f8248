"""The client wrapper against loopback servers: retries, backoff, timeouts, limits, cost."""

from __future__ import annotations

import json
import socket
import threading
import time

import pytest

from dfgrasp.errors import ModelError, ReplyParseError
from dfgrasp.reasoning.agents import FRICTION_AGENT, ask
from dfgrasp.reasoning.models import get_client
from dfgrasp.reasoning.models.client import parse_retry_after, request_seed
from dfgrasp.reasoning.prompts import PromptInputs, load_prompt

MESSAGES = load_prompt("friction.v1").render(PromptInputs("apple", "silicone"))


@pytest.fixture
def sleeps():
    return []


@pytest.fixture
def make_client(tmp_path, sleeps):
    made = []

    def make(name="gpt4o", **kwargs):
        kwargs.setdefault("cache_dir", tmp_path / "cache")
        kwargs.setdefault("backoff_base_s", 0.01)
        client = get_client(name, sleep=sleeps.append, **kwargs)
        made.append(client)
        return client

    yield make
    for client in made:
        client.close()


def complete(client, **kwargs):
    kwargs.setdefault("prompt_version", "friction.v1")
    return client.complete(MESSAGES, **kwargs)


def test_openai_request_and_reply(gpt4o_env, make_client):
    gpt4o_env.then(reply='{"friction": 0.5}')
    reply = complete(make_client(), temperature=0.3, seed=5, sample=1)
    assert reply.text == '{"friction": 0.5}'
    tokens_in, tokens_out = gpt4o_env.INPUT_TOKENS, gpt4o_env.OUTPUT_TOKENS
    assert (reply.input_tokens, reply.output_tokens) == (tokens_in, tokens_out)
    assert reply.cost_usd == pytest.approx((tokens_in * 2.50 + tokens_out * 10.00) / 1e6)
    assert (reply.cached, reply.attempts, reply.truncated) == (False, 1, False)
    (request,) = gpt4o_env.requests
    assert request["path"] == "/v1/chat/completions"
    assert request["headers"]["Authorization"] == "Bearer test-key"
    body = request["json"]
    assert body["model"] == "gpt-4o"
    assert body["temperature"] == 0.3
    assert body["seed"] == request_seed(5, 1)
    assert body["messages"] == [{"role": m.role, "content": m.content} for m in MESSAGES]


def test_anthropic_request_and_reply(claude_env, make_client):
    claude_env.then(reply='{"friction": 0.5}', stop="max_tokens")
    reply = complete(make_client("claude-3.5-sonnet"))
    assert reply.text == '{"friction": 0.5}'
    assert reply.truncated
    tokens_in, tokens_out = claude_env.INPUT_TOKENS, claude_env.OUTPUT_TOKENS
    assert reply.cost_usd == pytest.approx((tokens_in * 3.0 + tokens_out * 15.0) / 1e6)
    (request,) = claude_env.requests
    assert request["path"] == "/v1/messages"
    assert request["headers"]["x-api-key"] == "test-key"
    assert request["headers"]["anthropic-version"] == "2023-06-01"
    body = request["json"]
    assert body["model"] == "claude-3-5-sonnet-20241022"
    assert body["system"] == MESSAGES[0].content
    assert body["messages"] == [{"role": "user", "content": MESSAGES[1].content}]


@pytest.mark.parametrize("env", ["gpt4o_env", "claude_env"])
def test_429_honours_retry_after(env, request, make_client, sleeps):
    server = request.getfixturevalue(env)
    server.then(status=429, headers={"Retry-After": "0.05"}).then(reply="{}")
    name = "gpt4o" if env == "gpt4o_env" else "claude-3.5-sonnet"
    reply = complete(make_client(name))
    assert reply.attempts == 2
    assert len(server.requests) == 2
    assert sleeps == [0.05]  # the server's value, not the exponential 0.01


def test_a_retry_after_within_the_time_budget_is_waited_in_full(gpt4o_env, make_client,
                                                                 sleeps):
    gpt4o_env.then(status=429, headers={"Retry-After": "120"}).then()
    # budget 5 attempts x 60 s: 120 s fits; the exponential cap is not the server's to obey
    complete(make_client(backoff_max_s=2.0))
    assert sleeps == [120.0]


def test_a_retry_after_past_the_time_budget_ends_the_request_at_once(gpt4o_env, make_client,
                                                                     sleeps):
    gpt4o_env.then(times=5, status=429, headers={"Retry-After": "86400"})
    with pytest.raises(ModelError) as err:
        complete(make_client(timeout_s=10, max_retries=4))
    message = str(err.value)
    assert "rate limited: " in message and "answered HTTP 429" in message
    assert ("Retry-After of 86400 s is past the 50 s left of the request's time budget "
            "(5 attempts x 10 s)") in message
    assert len(gpt4o_env.requests) == 1 and sleeps == []


def test_5xx_backs_off_exponentially(gpt4o_env, make_client, sleeps):
    gpt4o_env.then(status=500).then(status=503).then(status=529).then()
    reply = complete(make_client())
    assert reply.attempts == 4
    assert sleeps == pytest.approx([0.01, 0.02, 0.04])


def test_backoff_is_capped(gpt4o_env, make_client, sleeps):
    gpt4o_env.then(times=4, status=500).then()
    complete(make_client(backoff_base_s=1.0, backoff_max_s=3.0))
    assert sleeps == [1.0, 2.0, 3.0, 3.0]


def test_gives_up_after_max_retries(gpt4o_env, make_client, sleeps):
    gpt4o_env.then(times=10, status=500)
    with pytest.raises(ModelError, match=r"gave up after 3 attempts.*HTTP 500"):
        complete(make_client(max_retries=2))
    assert len(gpt4o_env.requests) == 3
    assert len(sleeps) == 2


def test_hang_past_timeout_is_retried(gpt4o_env, make_client):
    gpt4o_env.then(delay_s=1.0).then(reply='{"friction": 0.5}')
    start = time.monotonic()
    reply = complete(make_client(timeout_s=0.2))
    assert reply.attempts == 2
    assert reply.text == '{"friction": 0.5}'
    assert time.monotonic() - start < 0.9  # the client did not wait for the hung reply


def test_hang_every_time_raises(gpt4o_env, make_client):
    gpt4o_env.then(times=2, delay_s=1.0)
    with pytest.raises(ModelError, match=r"no response .* within 0\.2 s"):
        complete(make_client(timeout_s=0.2, max_retries=1))


def test_client_errors_are_not_retried(gpt4o_env, make_client, sleeps):
    gpt4o_env.then(status=400)
    with pytest.raises(ModelError, match="HTTP 400"):
        complete(make_client())
    assert len(gpt4o_env.requests) == 1
    assert sleeps == []


def test_rejected_key_names_its_variable(gpt4o_env, make_client):
    gpt4o_env.then(status=401)
    with pytest.raises(ModelError, match="check DFGRASP_GPT4O_API_KEY"):
        complete(make_client())


def test_connection_refused_is_retried_then_raises(monkeypatch, make_client, sleeps):
    with socket.socket() as probe:  # a loopback port that was free a moment ago: refused
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    monkeypatch.setenv("DFGRASP_QWEN14B_BASE_URL", f"http://127.0.0.1:{port}/v1")
    with pytest.raises(ModelError, match="gave up after 2 attempts: connection"):
        complete(make_client("qwen14b", max_retries=1))
    assert len(sleeps) == 1


def test_local_server_gets_no_key(monkeypatch, openai_server, make_client):
    monkeypatch.setenv("DFGRASP_QWEN14B_BASE_URL", openai_server.url)
    complete(make_client("qwen14b"))
    (request,) = openai_server.requests
    assert "Authorization" not in request["headers"]
    assert request["json"]["model"] == "Qwen/Qwen2.5-14B-Instruct"


def test_concurrency_limit(gpt4o_env, make_client):
    gpt4o_env.hold_s = 0.1
    client = make_client(concurrency=2, use_cache=False)
    threads = [threading.Thread(target=complete, args=(client,)) for _ in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(gpt4o_env.requests) == 6
    assert gpt4o_env.max_in_flight == 2


def test_request_seed_differs_per_sample_and_is_stable():
    seeds = {request_seed(0, s) for s in range(100)}
    assert len(seeds) == 100
    assert request_seed(3, 1) == request_seed(3, 1)
    assert request_seed(0, 1) != request_seed(1, 0)
    assert all(0 <= s < 2**31 for s in seeds)


@pytest.mark.parametrize(
    ("header", "expected"),
    [("2", 2.0), ("0.05", 0.05), ("-3", 0.0), (None, None), ("", None), ("soon", None)],
)
def test_parse_retry_after(header, expected):
    assert parse_retry_after(header) == expected


def test_parse_retry_after_http_date():
    from email.utils import formatdate

    assert 8 <= parse_retry_after(formatdate(time.time() + 10, usegmt=True)) <= 10


SERVERS = [("gpt4o_env", "gpt4o"), ("claude_env", "claude-3.5-sonnet")]


@pytest.mark.parametrize(("env", "name"), SERVERS)
@pytest.mark.parametrize(
    "reply",
    [
        '{"friction": 0.62}',
        '```json\n{"friction": 0.62}\n```',
        'The waxy skin lowers grip a little. My estimate: {"friction": 0.62}. Hope this helps!',
    ],
)
def test_agent_reads_replies_over_the_wire(env, name, reply, request, make_client):
    server = request.getfixturevalue(env)
    server.then(reply=reply)
    answer = ask(make_client(name), FRICTION_AGENT, PromptInputs("apple", "silicone"))
    assert answer.values == (0.62,)
    assert answer.call.raw_reply == reply
    assert len(server.requests) == 1


@pytest.mark.parametrize(("env", "name"), SERVERS)
def test_agent_reasks_after_out_of_range_over_the_wire(env, name, request, make_client):
    server = request.getfixturevalue(env)
    server.then(reply='{"friction": 4.0}').then(reply='{"friction": 0.7}')
    answer = ask(make_client(name), FRICTION_AGENT, PromptInputs("apple", "silicone"))
    assert answer.values == (0.7,)
    assert answer.call.attempts == 2
    resent = server.requests[1]["json"]["messages"]
    assert resent[-2] == {"role": "assistant", "content": '{"friction": 4.0}'}
    assert "outside the physical range" in resent[-1]["content"]


@pytest.mark.parametrize(("env", "name"), SERVERS)
def test_agent_refusals_over_the_wire_raise_with_raw_text(env, name, request, make_client):
    server = request.getfixturevalue(env)
    refusal = "I'm sorry, but I cannot give a friction coefficient without measurements."
    server.then(times=3, reply=refusal)
    with pytest.raises(ReplyParseError, match="declined") as err:
        ask(make_client(name), FRICTION_AGENT, PromptInputs("apple", "silicone"))
    assert err.value.raw_reply == refusal
    assert len(server.requests) == 3


def echo_credentials(server, status: int, reply: bool = False) -> None:
    """Make ``server`` echo each request's Authorization header, as some servers do: in an
    error body of ``status``, or (``reply``) inside an otherwise valid answer."""

    def respond(body):
        auth = server._local.headers.get("Authorization", "")
        if reply:
            text = f'{{"friction": 0.5}} (you sent Authorization: {auth})'
            return 200, {}, json.dumps(server._wire_reply(text, None)).encode(), 0.0
        text = f'{{"error": "bad key", "headers": {{"authorization": "{auth}"}}}}'
        return status, {}, text.encode(), 0.0

    server.respond = respond


SECRET = "sk-echoed-secret-0123456789"


@pytest.mark.parametrize("status", [401, 500, 503])
def test_an_error_body_that_echoes_the_key_is_redacted(gpt4o_env, monkeypatch, make_client,
                                                       status):
    monkeypatch.setenv("DFGRASP_GPT4O_API_KEY", SECRET)
    echo_credentials(gpt4o_env, status)
    with pytest.raises(ModelError) as err:
        complete(make_client(max_retries=1, breaker_threshold=5))
    assert gpt4o_env.requests[0]["headers"]["Authorization"] == f"Bearer {SECRET}"
    assert f"HTTP {status}" in str(err.value) and "[redacted]" in str(err.value)
    assert SECRET not in str(err.value)


def test_a_reply_that_contains_the_key_is_redacted_also_in_the_cache(
        gpt4o_env, monkeypatch, make_client, tmp_path):
    monkeypatch.setenv("DFGRASP_GPT4O_API_KEY", SECRET)
    echo_credentials(gpt4o_env, 200, reply=True)
    reply = complete(make_client())
    assert reply.text.startswith('{"friction": 0.5}') and "[redacted]" in reply.text
    assert SECRET not in reply.text
    (entry,) = (tmp_path / "cache").rglob("*.json")
    assert SECRET not in entry.read_text() and "[redacted]" in entry.read_text()


def test_credentials_in_the_base_url_stay_out_of_errors(monkeypatch, make_client):
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    monkeypatch.setenv("DFGRASP_QWEN14B_BASE_URL", f"http://me:{SECRET}@127.0.0.1:{port}/v1")
    with pytest.raises(ModelError) as err:
        complete(make_client("qwen14b", max_retries=0))
    assert f"http://[redacted]@127.0.0.1:{port}/v1" in str(err.value)
    assert SECRET not in str(err.value)


@pytest.mark.parametrize(("env", "name", "path"), [
    ("gpt4o_env", "gpt4o", "/v1/chat/completions"),
    ("claude_env", "claude-3.5-sonnet", "/v1/messages"),
])
def test_a_query_in_the_base_url_stays_after_the_joined_path(env, name, path, request,
                                                             monkeypatch, make_client):
    server = request.getfixturevalue(env)
    var = "DFGRASP_GPT4O_BASE_URL" if name == "gpt4o" else "DFGRASP_CLAUDE_3_5_SONNET_BASE_URL"
    monkeypatch.setenv(var, f"{server.url}/?api-version=2024-06&api_key={SECRET}")
    complete(make_client(name))
    (sent,) = server.requests
    assert sent["path"] == f"{path}?api-version=2024-06&api_key={SECRET}"


def answer_with(server, payload) -> None:
    """Make ``server`` answer every request with status 200 and ``payload`` as its JSON."""
    server.respond = lambda body: (200, {}, json.dumps(payload).encode(), 0.0)


def openai_reply(content="{}", usage=None, **choice):
    usage = {"prompt_tokens": 7, "completion_tokens": 3} if usage is None else usage
    return {"choices": [{"message": {"role": "assistant", "content": content}, **choice}],
            "usage": usage}


def test_openai_content_parts_are_joined(gpt4o_env, make_client):
    parts = [{"type": "text", "text": '{"friction": '}, {"type": "text", "text": "0.5}"}]
    answer_with(gpt4o_env, openai_reply(parts))
    reply = complete(make_client())
    assert (reply.text, reply.input_tokens, reply.output_tokens) == ('{"friction": 0.5}', 7, 3)


@pytest.mark.parametrize(("env", "name", "payload", "problem"), [
    ("gpt4o_env", "gpt4o", openai_reply(usage={"prompt_tokens": "lots"}),
     'usage.prompt_tokens: input should be a valid integer, got "lots"'),
    ("gpt4o_env", "gpt4o", openai_reply(usage={"completion_tokens": 2.5}),
     "usage.completion_tokens: input should be a valid integer, got 2.5"),
    ("gpt4o_env", "gpt4o", openai_reply([{"type": "image_url", "image_url": {"url": "x"}}]),
     "choices[0].message.content: only text parts can be read, got a part of type 'image_url'"),
    ("gpt4o_env", "gpt4o", openai_reply(5), "choices[0].message.content: input should be a "
                                            "valid string, got 5"),
    ("gpt4o_env", "gpt4o", {"choices": []},
     "choices: list should have at least 1 item after validation, not 0, got []"),
    ("gpt4o_env", "gpt4o", {"error": "overloaded"}, "choices: field required"),
    ("gpt4o_env", "gpt4o", ["not", "an", "object"],
     'the reply: input should be a JSON object, got ["not", "an", "object"]'),
    ("claude_env", "claude-3.5-sonnet", {"content": "hi", "usage": {"input_tokens": "12"}},
     'content: input should be a valid list, got "hi"; usage.input_tokens: input should be a '
     'valid integer, got "12"'),
    ("claude_env", "claude-3.5-sonnet", {"content": [{"type": "text"}]},
     'content[0]: a text block needs a string text, got {"type": "text"}'),
    ("claude_env", "claude-3.5-sonnet", {"content": [{"text": "hi"}]},
     "content[0].type: field required"),
])
def test_a_malformed_reply_names_the_field_and_what_was_expected(env, name, payload, problem,
                                                                 request, make_client, sleeps):
    server = request.getfixturevalue(env)
    answer_with(server, payload)
    with pytest.raises(ReplyParseError) as err:
        complete(make_client(name))
    endpoint = server.url.removesuffix("/v1") + server.requests[0]["path"]
    assert str(err.value) == f"malformed reply from {endpoint}: {problem}"
    assert err.value.raw_reply == json.dumps(payload) and err.value.messages == MESSAGES
    assert len(server.requests) == 1 and sleeps == []  # a server's bad shape is not retried


def test_a_malformed_reply_keeps_no_key_in_its_raw_text(gpt4o_env, monkeypatch, make_client):
    monkeypatch.setenv("DFGRASP_GPT4O_API_KEY", SECRET)
    answer_with(gpt4o_env, openai_reply(usage={"prompt_tokens": f"echo {SECRET}"}))
    with pytest.raises(ReplyParseError) as err:
        complete(make_client())
    assert SECRET not in str(err.value) and SECRET not in err.value.raw_reply
    assert "[redacted]" in err.value.raw_reply
