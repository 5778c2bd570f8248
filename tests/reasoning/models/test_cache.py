"""The response cache: what its key covers, atomic writes, and zero requests on a rerun."""

from __future__ import annotations

import dataclasses
import json
import threading

import pytest

from dfgrasp.reasoning.models import get_client
from dfgrasp.reasoning.models.cache import CacheEntry, ResponseCache, cache_key
from dfgrasp.reasoning.prompts import PromptInputs, load_prompt
from dfgrasp.types import Message, PromptImage

MESSAGES = load_prompt("friction.v1").render(PromptInputs("apple", "silicone"))
KEY_FIELDS = dict(
    provider="openai-chat",
    model_id="gpt-4o",
    base_url="https://api.openai.com/v1",
    messages=MESSAGES,
    temperature=0.0,
    seed=0,
    sample=0,
    prompt_version="friction.v1",
    max_tokens=1024,
)
ENTRY = CacheEntry("{}", 10, 2, False, 0.5)


@pytest.mark.parametrize(
    ("field", "other"),
    [
        ("provider", "anthropic-messages"),
        ("model_id", "gpt-4o-mini"),
        ("base_url", "http://127.0.0.1:8000/v1"),
        ("messages", (*MESSAGES, Message("user", "again"))),
        ("temperature", 0.7),
        ("seed", 1),
        ("sample", 1),
        ("prompt_version", "friction.v2"),
        ("max_tokens", 256),
    ],
)
def test_key_covers_every_deciding_field(field, other):
    assert cache_key(**KEY_FIELDS) != cache_key(**{**KEY_FIELDS, field: other})


def test_key_covers_each_image_by_its_hash_and_text_keys_stay_as_they_were():
    def with_image(png: bytes) -> tuple[Message, ...]:
        return (MESSAGES[0], dataclasses.replace(MESSAGES[1], images=(PromptImage(png, 2, 2),)))

    keys = {cache_key(**{**KEY_FIELDS, "messages": with_image(png)}) for png in (b"a", b"b")}
    assert len(keys) == 2 and cache_key(**KEY_FIELDS) not in keys
    assert cache_key(**{**KEY_FIELDS, "messages": with_image(b"a")}) == \
        cache_key(**{**KEY_FIELDS, "messages": with_image(b"a")})
    # the key of these text-only messages before images existed: cached replies stay valid
    assert cache_key(**KEY_FIELDS) == \
        "1141c840b44cf0d6c1bd5e386f661553994b9117e3c6c05d5498e4c065170530"


def test_key_is_stable_and_ignores_a_trailing_slash():
    assert cache_key(**KEY_FIELDS) == cache_key(
        **{**KEY_FIELDS, "base_url": "https://api.openai.com/v1/"}
    )


def test_round_trip_and_miss(tmp_path):
    cache = ResponseCache(tmp_path)
    key = cache_key(**KEY_FIELDS)
    assert cache.get(key) is None
    cache.put(key, ENTRY)
    assert cache.get(key) == ENTRY


def test_unreadable_entry_is_a_miss_and_is_replaced(tmp_path):
    cache = ResponseCache(tmp_path)
    key = cache_key(**KEY_FIELDS)
    cache.put(key, ENTRY)
    path = next(tmp_path.rglob("*.json"))
    path.write_text('{"text": "half')
    assert cache.get(key) is None
    cache.put(key, ENTRY)
    assert cache.get(key) == ENTRY


def test_parallel_writers_leave_one_whole_entry(tmp_path):
    cache = ResponseCache(tmp_path)
    key = cache_key(**KEY_FIELDS)
    entries = [dataclasses.replace(ENTRY, text="x" * 10000 + str(i)) for i in range(16)]
    threads = [threading.Thread(target=cache.put, args=(key, e)) for e in entries]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert cache.get(key) in entries
    assert [p.name for p in tmp_path.rglob("*") if p.is_file()] == [f"{key}.json"]


def test_rerun_costs_zero_requests(gpt4o_env, tmp_path):
    gpt4o_env.then(reply='{"friction": 0.5}')
    first = get_client("gpt4o", cache_dir=tmp_path).complete(MESSAGES, prompt_version="friction.v1")
    again = get_client("gpt4o", cache_dir=tmp_path).complete(MESSAGES, prompt_version="friction.v1")
    assert len(gpt4o_env.requests) == 1
    assert (again.cached, again.attempts) == (True, 0)
    assert (again.text, again.cost_usd, again.input_tokens) == (
        first.text,
        first.cost_usd,
        first.input_tokens,
    )


def test_a_different_sample_is_a_new_request(gpt4o_env, tmp_path):
    client = get_client("gpt4o", cache_dir=tmp_path)
    client.complete(MESSAGES, prompt_version="friction.v1", sample=0)
    client.complete(MESSAGES, prompt_version="friction.v1", sample=1)
    assert len(gpt4o_env.requests) == 2


def test_use_cache_false_always_asks(gpt4o_env, tmp_path):
    client = get_client("gpt4o", cache_dir=tmp_path, use_cache=False)
    client.complete(MESSAGES, prompt_version="friction.v1")
    client.complete(MESSAGES, prompt_version="friction.v1")
    assert len(gpt4o_env.requests) == 2
    assert not any(tmp_path.rglob("*.json"))


def test_no_key_in_cache_files(gpt4o_env, tmp_path):
    get_client("gpt4o", cache_dir=tmp_path).complete(MESSAGES, prompt_version="friction.v1")
    (path,) = tmp_path.rglob("*.json")
    assert "test-key" not in path.read_text()
    assert set(json.loads(path.read_text())) == {f.name for f in dataclasses.fields(CacheEntry)}


def test_default_cache_dir_comes_from_paths(gpt4o_env, tmp_path, monkeypatch):
    monkeypatch.setenv("DFGRASP_CACHE_DIR", str(tmp_path / "env-cache"))
    get_client("gpt4o").complete(MESSAGES, prompt_version="friction.v1")
    assert list((tmp_path / "env-cache" / "llm").rglob("*.json"))


def test_offline_models_are_not_cached(tmp_path):
    get_client("table", cache_dir=tmp_path).complete(MESSAGES, prompt_version="friction.v1")
    assert not any(tmp_path.rglob("*"))
