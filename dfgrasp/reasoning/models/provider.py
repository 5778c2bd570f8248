"""The interface every provider implements: one request in, one reply out.

A provider turns a :class:`ProviderRequest` into its wire format and the response back into
a :class:`ProviderReply`, through the ``post`` function the client hands it. Timeouts,
retries, backoff, the concurrency limit, the cache and cost accounting are the client's
(``client.py``); a provider only knows its wire format. Each provider declares the shape of
its replies as a pydantic schema and reads every reply through :func:`read_reply`, so a
reply that does not fit says which field is wrong instead of failing somewhere inside.
"""

from __future__ import annotations

import base64
import json
from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated, Any, Protocol, TypeVar
from urllib.parse import urlsplit, urlunsplit

from pydantic import BaseModel, Field, ValidationError

from dfgrasp.errors import ModelError, ReplyParseError
from dfgrasp.types import Message, PromptImage

# post(url, headers, json_body) -> decoded JSON response; raises RetryableError or ModelError.
PostJson = Callable[[str, dict[str, str], dict[str, Any]], Any]


@dataclass(frozen=True)
class ProviderRequest:
    model_id: str
    messages: tuple[Message, ...]
    temperature: float
    seed: int  # already derived per sample by the client
    max_tokens: int


@dataclass(frozen=True)
class ProviderReply:
    text: str
    input_tokens: int
    output_tokens: int
    truncated: bool  # the model stopped at max_tokens


class RetryableError(ModelError):
    """A failure worth retrying (408, 409, 429, 5xx, a timeout, a dropped connection).

    ``status``: the HTTP status, None when no answer came. No answer and a 5xx are the
    server failing (:attr:`unreachable`): each such attempt counts towards the model's
    circuit breaker.
    """

    def __init__(
        self, message: str, *, status: int | None, retry_after_s: float | None = None
    ) -> None:
        super().__init__(message)
        self.status = status
        self.retry_after_s = retry_after_s

    @property
    def unreachable(self) -> bool:
        return self.status is None or self.status >= 500


class RejectedError(ModelError):
    """A server's 4xx answer that asking again would not change (``status``: its HTTP status)."""

    def __init__(self, message: str, status: int) -> None:
        super().__init__(message)
        self.status = status


class Provider(Protocol):
    # False for offline models: their answers cost nothing and come from files in the
    # repository, so a cache could only serve stale answers after those files change.
    cacheable: bool

    def complete(self, request: ProviderRequest, post: PostJson) -> ProviderReply: ...


def image_base64(image: PromptImage) -> str:
    """The image's PNG bytes as base64 text, what both wire formats carry."""
    return base64.b64encode(image.png).decode("ascii")


def endpoint_url(base_url: str, path: str) -> str:
    """``path`` appended to the path of ``base_url``, its query and fragment kept after it
    (``http://h/v1?key=K``, ``chat/completions``: ``http://h/v1/chat/completions?key=K``)."""
    parts = urlsplit(base_url)
    return urlunsplit(parts._replace(path=f"{parts.path.rstrip('/')}/{path.lstrip('/')}"))


# A token count as a reply reports it: a JSON whole number, not a string or a float.
TokenCount = Annotated[int, Field(ge=0, strict=True)]
Schema = TypeVar("Schema", bound=BaseModel)


def read_reply(schema: type[Schema], payload: Any, url: str) -> Schema:
    """``payload`` (a decoded response of ``url``) as ``schema``, the one check of a
    provider's reply shape; a ReplyParseError naming each field that is wrong, and how."""
    try:
        return schema.model_validate(payload)
    except ValidationError as exc:
        problems = [_problem(e) for e in exc.errors(include_url=False)]
        shown = "; ".join(problems[:3]) + (f" (and {len(problems) - 3} more)"
                                          if len(problems) > 3 else "")
        raw = json.dumps(payload, ensure_ascii=False, default=str)
        raise ReplyParseError(f"malformed reply from {url}: {shown}",
                              raw_reply=raw[:2000]) from None


def _problem(error: Any) -> str:
    where = "".join(f"[{step}]" if isinstance(step, int) else f".{step}"
                    for step in error["loc"]).lstrip(".") or "the reply"
    message = error["msg"][:1].lower() + error["msg"][1:]
    if error["type"] == "model_type":  # not "... or instance of _Reply", a class of ours
        message = "input should be a JSON object"
    if error["type"] != "missing" and "got" not in message:
        message += f", got {_clip(error['input'])}"
    return f"{where}: {message}"


def _clip(value: Any) -> str:
    text = json.dumps(value, ensure_ascii=False, default=str)
    return text if len(text) <= 60 else text[:57] + "..."
