"""The interface every provider implements: one request in, one reply out.

A provider turns a :class:`ProviderRequest` into its wire format and the response back into
a :class:`ProviderReply`, through the ``post`` function the client hands it. Timeouts,
retries, backoff, the concurrency limit, the cache and cost accounting are the client's
(``client.py``); a provider only knows its wire format.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol
from urllib.parse import urlsplit, urlunsplit

from dfgrasp.errors import ModelError
from dfgrasp.types import Message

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


class Provider(Protocol):
    # False for offline models: their answers cost nothing and come from files in the
    # repository, so a cache could only serve stale answers after those files change.
    cacheable: bool

    def complete(self, request: ProviderRequest, post: PostJson) -> ProviderReply: ...


def endpoint_url(base_url: str, path: str) -> str:
    """``path`` appended to the path of ``base_url``, its query and fragment kept where they
    were (``http://h/v1?key=K`` + ``chat/completions`` -> ``http://h/v1/chat/completions?key=K``)."""
    parts = urlsplit(base_url)
    return urlunsplit(parts._replace(path=f"{parts.path.rstrip('/')}/{path.lstrip('/')}"))


def reply_field(payload: Any, *path: str | int) -> Any:
    """``payload[path[0]][path[1]]...``, or a ModelError naming the missing part."""
    node = payload
    for step in path:
        try:
            node = node[step]
        except (KeyError, IndexError, TypeError):
            shown = "".join(f"[{s!r}]" for s in path)
            raise ModelError(f"malformed response: no {shown} in {str(payload)[:300]}") from None
    return node
