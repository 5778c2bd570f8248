"""The one place that keeps secrets out of text: API keys and the credentials in URLs.

The model registry registers every key it reads and the credentials of every base URL it
resolves (:func:`register`, :func:`register_url`), in each process that resolves one.
:func:`redact` then replaces, in any text:

- every registered secret (also the ``user:password`` of a URL as HTTP Basic auth sends it,
  base64-encoded), whatever carries it: an error body, a reply, a cache entry;
- the userinfo of any ``scheme://user:password@host`` URL, registered or not;
- the value of any query or fragment parameter whose name says it carries a credential
  (``?api_key=``, ``&token=``, ``#access_token=``, ``X-Amz-Signature=``: a name containing
  key, token, secret, passw, pwd, sig, auth or credential, in any case), registered or not;
- the value of an ``Authorization``, ``x-api-key`` or ``api-key`` header a server echoes,
  and any ``Bearer <token>``, registered or not.

It is the one redaction of the package: every URL shown or recorded (``Endpoint.public_url``,
the client's error messages) is ``redact(url)``. The LLM client applies it where text leaves
it (error messages, replies, cache entries); the run writer and the command line apply it
again to everything they write or print.
"""

from __future__ import annotations

import base64
import re
import threading
from typing import Any
from urllib.parse import unquote, urlsplit

REDACTED = "[redacted]"
# Shorter strings are not replaced wherever they occur (a four-letter key would mangle prose);
# in headers and URLs the patterns below still catch them. Real API keys are 20+ characters.
MIN_SECRET_CHARS = 8

_USERINFO = re.compile(r"(?i)\b([a-z][a-z0-9+.-]*://)[^/?#\s\"'<>@]*(?:@[^/?#\s\"'<>@]*)*@")
_HEADER = re.compile(
    r"(?i)\b(authorization|x-api-key|api-key)(\"?'?\s*[:=]\s*\"?'?)"
    r"(?!(?:(?:bearer|basic)\s+)?\[redacted\])(?:(bearer|basic)\s+)?[^\s\"',;}\]]+"
)
_BEARER = re.compile(r"(?i)\bbearer\s+(?!\[redacted\])[a-z0-9._~+/=-]+")
# name=value after a URL's ? or # (or a & between parameters); the value ends where the
# parameter or the URL does.
_PARAM = re.compile(r"([?&#])([\w.~%-]+)=([^&#\s\"'<>]*)")
_SECRET_NAME = re.compile(r"(?i)key|token|secret|passw|pwd|sig|auth|credential")

_secrets: set[str] = set()
_lock = threading.Lock()


def register(secret: str | None) -> None:
    """Treat ``secret`` as secret from now on, in this process."""
    if secret and len(secret) >= MIN_SECRET_CHARS:
        with _lock:
            _secrets.add(secret)


def register_url(url: str) -> None:
    """Register the credentials of ``url`` (``scheme://user:password@host``), if it has any."""
    for value in _secret_params(url):
        register(value)
        register(unquote(value))
    try:
        parts = urlsplit(url)
    except ValueError:
        return
    if "@" not in parts.netloc:
        return
    userinfo = parts.netloc.rsplit("@", 1)[0]
    user, _, password = userinfo.partition(":")
    for raw in (userinfo, password or user):  # a lone user name is the key (http://KEY@host)
        register(raw)
        register(unquote(raw))
    for pair in {userinfo, f"{unquote(user)}:{unquote(password)}"}:
        register(base64.b64encode(pair.encode()).decode())  # as HTTP Basic auth sends it


def redact(text: str) -> str:
    """``text`` with every secret and credential replaced by ``[redacted]``."""
    if not text:
        return text
    with _lock:
        secrets = sorted(_secrets, key=len, reverse=True)  # longest first: no partial leftovers
    text = _HEADER.sub(lambda m: f"{m.group(1)}{m.group(2)}"
                       f"{m.group(3) + ' ' if m.group(3) else ''}{REDACTED}", text)
    text = _BEARER.sub(f"Bearer {REDACTED}", text)
    text = _USERINFO.sub(lambda m: f"{m.group(1)}{REDACTED}@", text)
    text = _PARAM.sub(_redact_param, text)
    for secret in secrets:
        text = text.replace(secret, REDACTED)
    return text


def _secret_params(text: str) -> list[str]:
    """The values of the credential-carrying parameters (see the module doc) in ``text``."""
    return [m.group(3) for m in _PARAM.finditer(text)
            if _SECRET_NAME.search(m.group(2)) and m.group(3)]


def _redact_param(m: re.Match[str]) -> str:
    if not _SECRET_NAME.search(m.group(2)) or not m.group(3):
        return m.group(0)
    return f"{m.group(1)}{m.group(2)}={REDACTED}"


def redact_data(value: Any) -> Any:
    """``value`` (JSON-like: dicts, lists, tuples, strings) with every string redacted."""
    if isinstance(value, str):
        return redact(value)
    if isinstance(value, dict):
        return {redact_data(k): redact_data(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(redact_data(v) for v in value)
    return value
