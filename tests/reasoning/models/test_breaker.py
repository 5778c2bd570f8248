"""Circuit breakers of the client: what counts as a failure, sharing, reachability."""

from __future__ import annotations

import socket

import pytest

from dfgrasp.errors import ModelError, ModelUnreachableError
from dfgrasp.reasoning.models import breaker, check_reachable, get_client
from dfgrasp.reasoning.models.breaker import Breakers
from dfgrasp.reasoning.prompts import PromptInputs, load_prompt

MESSAGES = load_prompt("friction.v1").render(PromptInputs("apple", "silicone"))


@pytest.fixture
def client(gpt4o_env, tmp_path):
    clients = []

    def make(**kwargs):
        kwargs.setdefault("breaker_threshold", 2)
        made = get_client("gpt4o", cache_dir=tmp_path / "cache", sleep=lambda s: None,
                          backoff_base_s=0.01, **kwargs)
        clients.append(made)
        return made

    yield make
    for made in clients:
        made.close()


def complete(client, sample=0):
    return client.complete(MESSAGES, prompt_version="friction.v1", sample=sample)


def free_port() -> int:
    with socket.socket() as probe:  # a loopback port that was free a moment ago: refused
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.mark.parametrize("status", [500, 502, 503, 504, 529])
def test_5xx_answers_open_the_breaker_and_later_requests_send_nothing(
        gpt4o_env, client, status, fresh_breakers):
    gpt4o_env.then(times=10, status=status)
    c = client(max_retries=4)
    with pytest.raises(ModelUnreachableError,
                       match=f"2 consecutive failures, the last: .* HTTP {status}"):
        complete(c)
    assert len(gpt4o_env.requests) == 2  # not the 5 attempts its retries allow
    with pytest.raises(ModelUnreachableError, match="no request was sent"):
        complete(c, sample=1)
    assert len(gpt4o_env.requests) == 2
    assert list(fresh_breakers.opened()) == ["gpt4o"]


def test_timeouts_count_as_failures(gpt4o_env, client):
    gpt4o_env.then(times=3, delay_s=1.0)
    with pytest.raises(ModelUnreachableError, match=r"no response from .* within 0\.2 s"):
        complete(client(timeout_s=0.2, max_retries=4))
    assert len(gpt4o_env.requests) == 2


def test_refused_connections_count_and_give_up_as_unreachable(monkeypatch, tmp_path):
    monkeypatch.setenv("DFGRASP_QWEN14B_BASE_URL", f"http://127.0.0.1:{free_port()}/v1")
    with get_client("qwen14b", cache_dir=tmp_path, max_retries=1, breaker_threshold=5,
                    sleep=lambda s: None) as c:
        with pytest.raises(ModelUnreachableError, match="unreachable: gave up after 2 attempts"):
            complete(c)
    assert breaker.active().opened() == {}  # 2 failures of 5: still closed


@pytest.mark.parametrize("status", [408, 409])
def test_retried_client_statuses_do_not_count(gpt4o_env, client, status, fresh_breakers):
    gpt4o_env.then(times=5, status=status)
    with pytest.raises(ModelError, match=f"gave up after 5 attempts.*HTTP {status}") as err:
        complete(client(max_retries=4))
    assert not isinstance(err.value, ModelUnreachableError)
    assert len(gpt4o_env.requests) == 5 and fresh_breakers.opened() == {}


def test_429s_the_client_waits_out_do_not_count(gpt4o_env, client, fresh_breakers):
    gpt4o_env.then(times=3, status=429, headers={"Retry-After": "1"}).then()
    assert complete(client(max_retries=4)).attempts == 4
    assert fresh_breakers.opened() == {}


def test_requests_that_give_up_on_429_open_the_breaker_as_rate_limited(gpt4o_env, client,
                                                                       fresh_breakers):
    gpt4o_env.then(times=10, status=429, headers={"Retry-After": "86400"})
    c = client(max_retries=4)
    with pytest.raises(ModelUnreachableError, match="rate limited: .* answered HTTP 429"):
        complete(c)
    with pytest.raises(ModelUnreachableError,
                       match="gpt4o unreachable: 2 consecutive failures, the last: rate limited"):
        complete(c, sample=1)
    with pytest.raises(ModelUnreachableError, match="Retry-After of 86400 s.*no request was sent"):
        complete(c, sample=2)
    assert len(gpt4o_env.requests) == 2  # one attempt each: the Retry-After was too far


def test_an_answer_resets_the_count(gpt4o_env, client, fresh_breakers):
    gpt4o_env.then(status=502).then().then(status=502).then().then(status=502).then()
    c = client(max_retries=1)
    for sample in range(3):
        assert complete(c, sample=sample).attempts == 2
    assert fresh_breakers.opened() == {}


def test_an_open_breaker_still_serves_the_cache(gpt4o_env, client):
    c = client()
    first = complete(c)
    gpt4o_env.then(times=2, status=502)
    with pytest.raises(ModelUnreachableError):
        complete(c, sample=1)
    again = complete(c)  # answered before the server went down: no request needed
    assert again.cached and again.text == first.text
    assert len(gpt4o_env.requests) == 3


def test_breakers_over_one_folder_share_an_open_breaker(tmp_path):
    # as the parent and the worker processes of one run do
    one, other = Breakers(tmp_path), Breakers(tmp_path)
    assert one.failure("gpt4o", "no response", threshold=2) is None
    other.check("gpt4o")  # counts are per process: one failure elsewhere opens nothing
    assert one.failure("gpt4o", "no response", threshold=2).startswith("gpt4o unreachable")
    with pytest.raises(ModelUnreachableError, match="gpt4o unreachable: 2 consecutive"):
        other.check("gpt4o")
    other.check("qwen14b")
    assert Breakers(tmp_path).opened() == one.opened() == other.opened()


def test_reachability_refuses_a_closed_port_naming_the_url_without_credentials(monkeypatch):
    port = free_port()
    monkeypatch.setenv("DFGRASP_QWEN14B_BASE_URL", f"http://me:pw-secret-1234@127.0.0.1:{port}/v1")
    with pytest.raises(ModelUnreachableError) as err:
        check_reachable(["table", "qwen14b"])
    message = str(err.value)
    assert f"qwen14b: cannot connect to http://[redacted]@127.0.0.1:{port}/v1" in message
    assert "DFGRASP_QWEN14B_BASE_URL" in message and "pw-secret" not in message


def test_reachability_accepts_any_http_answer(gpt4o_env):
    check_reachable(["gpt4o", "naive"])  # the fake server answers GET with 501: reachable
    assert gpt4o_env.requests == []  # the check sent no completion request
