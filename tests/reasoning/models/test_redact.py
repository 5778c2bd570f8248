"""The redaction helper: registered secrets, URL credentials and echoed auth headers."""

from __future__ import annotations

import base64

import pytest

from dfgrasp.redact import REDACTED, redact, redact_data, register, register_url

KEY = "sk-redact-test-0123456789abcdef"


@pytest.mark.parametrize("text", [
    f"you sent {KEY}",
    f'{{"headers": {{"Authorization": "Bearer {KEY}"}}}}',
    f"Authorization: Bearer {KEY}\r\nHost: x",
    f"x-api-key: {KEY}",
    f"{KEY}{KEY}",
])
def test_a_registered_key_never_survives(text):
    register(KEY)
    out = redact(text)
    assert KEY not in out and REDACTED in out
    assert redact(out) == out  # redacting twice changes nothing more


@pytest.mark.parametrize(("text", "expected"), [
    ("http://alice:pw-unregistered@host:8000/v1/chat", f"http://{REDACTED}@host:8000/v1/chat"),
    ("https://TOKENONLY@h.example/v1", f"https://{REDACTED}@h.example/v1"),
    ("Authorization: Bearer short", f"Authorization: Bearer {REDACTED}"),
    ('{"authorization": "Basic YTpi"}', f'{{"authorization": "Basic {REDACTED}"}}'),
    ("'x-api-key': 'abc'", f"'x-api-key': '{REDACTED}'"),
    ("bearer tok", f"Bearer {REDACTED}"),
    ("http://h:8/v1?api_key=abc", f"http://h:8/v1?api_key={REDACTED}"),
    ("GET http://h/v1/chat?model=m&Key=abc&x=1 failed",
     f"GET http://h/v1/chat?model=m&Key={REDACTED}&x=1 failed"),
    ('"https://h/v1?TOKEN=t1#access_token=t2"',
     f'"https://h/v1?TOKEN={REDACTED}#access_token={REDACTED}"'),
    ("https://b.s3/x?X-Amz-Signature=ab12&sig=cd&client_secret=e&password=f",
     f"https://b.s3/x?X-Amz-Signature={REDACTED}&sig={REDACTED}&client_secret={REDACTED}"
     f"&password={REDACTED}"),
])
def test_credentials_are_caught_by_their_form_even_when_unregistered(text, expected):
    assert redact(text) == expected


@pytest.mark.parametrize("text", [
    "http://127.0.0.1:8000/v1/chat/completions",
    "http://127.0.0.1:8000/v1?model=qwen&stream=false#top",
    "mail me at someone@example.org, see http://host/path@version",
    "[user] How heavy is an apple?",
    "",
])
def test_ordinary_text_is_left_alone(text):
    assert redact(text) == text


def test_url_credentials_are_registered_raw_decoded_and_as_basic_auth():
    register_url("http://bob:p%40ss-word-42@host/v1")
    basic = base64.b64encode(b"bob:p@ss-word-42").decode()
    for leaked in ("p%40ss-word-42", "p@ss-word-42", basic):
        assert leaked not in redact(f"the server echoed {leaked} back")


def test_url_query_keys_are_registered_wherever_they_are_echoed():
    register_url("http://host/v1?model=m&api_key=q-key%2B0123456789")
    for leaked in ("q-key%2B0123456789", "q-key+0123456789"):
        assert redact(f'{{"echo": "{leaked}"}}') == f'{{"echo": "{REDACTED}"}}'


def test_short_strings_are_not_registered_so_prose_survives():
    register("user")  # a key this short would otherwise erase every chat role
    assert redact("[user] hello") == "[user] hello"


def test_redact_data_walks_rows():
    register(KEY)
    row = {"reason": f"HTTP 401: {KEY}", "calls": [{"raw_reply": KEY, "tokens": 3}],
           "pair": (KEY, 1.5), KEY: None}
    out = redact_data(row)
    assert KEY not in repr(out)
    assert out["calls"][0]["tokens"] == 3 and out["pair"] == (REDACTED, 1.5)
