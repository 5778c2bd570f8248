"""The one client every model goes through, online or offline, and all of its policy.

``LLMClient.complete`` looks the request up in the response cache, then calls the provider
inside a concurrency limit, retrying timeouts, dropped connections, 408, 409, 429 and 5xx
with exponential backoff (a server's ``Retry-After`` wins), and accounts tokens and cost.
It is safe to call from many threads.

A request's time budget is its attempts x the per-attempt timeout; a ``Retry-After`` that
reaches past what is left of it ends the request at once (a quota reset hours away fails the
episode instead of parking a runner thread). Consecutive failures of a model open its circuit
breaker (``breaker.py``), after which its requests fail at once: every attempt that got no
answer or a 5xx counts, and so does every request that gave up on a 429 (its Retry-After too
far, or its attempts used up); a 429 the client waits out does not count, so a short burst of
rate limiting does not end a run.

Nothing secret leaves the client: its error messages, replies and cache entries go through
``dfgrasp.redact.redact``.

Cached replies keep the tokens, cost and latency of the request that produced them (flagged
``cached``), so a rerun from the cache reports the same rows as the run that paid for them.

A message may carry images (``Message.images``). Only a model that ``models.toml`` marks
``vision`` is sent one; any other refuses the request before it is made. The cache key names
each image by its SHA-256. Token counts are the reply's ``usage``, which counts an image's
tokens as the provider does, so cost includes them. A request with an image that a server
refuses (400, 413, 415, 422) says so in its error; the image's bytes are never in a message.
"""

from __future__ import annotations

import email.utils
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated, Any

import httpx
import numpy as np
from pydantic import Field

from dfgrasp.config import settings
from dfgrasp.errors import ConfigError, ModelError, ModelUnreachableError, ReplyParseError
from dfgrasp.reasoning.models import breaker
from dfgrasp.reasoning.models.cache import CacheEntry, ResponseCache, cache_key
from dfgrasp.reasoning.models.provider import (Provider, ProviderRequest, RejectedError,
                                               RetryableError)
from dfgrasp.reasoning.models.registry import Endpoint, env_prefix, resolve, vision_models
from dfgrasp.redact import redact
from dfgrasp.types import Message

# 408 request timeout, 409 conflict (OpenAI asks to retry), 429 rate limit; any 5xx
# (Anthropic's 529 "overloaded" included) is retried too.
_RETRY_STATUSES = frozenset({408, 409, 429})
# what a server answers a request whose image it cannot take (not one, too large, a type or
# a part it does not read)
_IMAGE_REJECTED = frozenset({400, 413, 415, 422})
RATE_LIMITED = 429
REACHABILITY_TIMEOUT_S = 5.0


@settings
class ClientSettings:
    """How long and how often to try a model: the suite's ``[llm]`` table, ``bench run --llm-*``."""

    timeout_s: Annotated[float, Field(gt=0)] = 60.0  # per HTTP attempt; a request's budget is attempts x this
    attempts: Annotated[int, Field(ge=1)] = 5  # HTTP attempts per request, the first included
    # consecutive failures (no answer, a 5xx, a request given up on 429) that stop a model
    breaker_threshold: Annotated[int, Field(ge=1)] = 5
    check_reachable: bool = True  # connect to every remote model's base URL before a run


@dataclass(frozen=True)
class Completion:
    text: str
    input_tokens: int
    output_tokens: int
    cost_usd: float  # list price of producing the reply, also when it now came from the cache
    cached: bool
    latency_s: float  # of the request that produced the reply
    attempts: int  # HTTP attempts this time; 0 when served from the cache
    truncated: bool


class LLMClient:
    def __init__(
        self,
        endpoint: Endpoint,
        provider: Provider,
        *,
        cache: ResponseCache | None,
        timeout_s: float = 60.0,
        max_retries: int = 4,
        breaker_threshold: int = 5,
        concurrency: int = 4,
        backoff_base_s: float = 1.0,
        backoff_max_s: float = 60.0,
        sleep: Callable[[float], None] = time.sleep,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if concurrency < 1 or max_retries < 0 or timeout_s <= 0 or breaker_threshold < 1:
            raise ConfigError("need concurrency >= 1, max_retries >= 0, timeout_s > 0 and "
                              "breaker_threshold >= 1")
        self.endpoint = endpoint
        self.name = endpoint.name
        self._provider = provider
        self._cache = cache if provider.cacheable else None
        self._timeout_s = timeout_s
        self._max_retries = max_retries
        self._breaker_threshold = breaker_threshold
        self._backoff = (backoff_base_s, backoff_max_s)
        self._slots = threading.BoundedSemaphore(concurrency)
        self._sleep = sleep
        self._clock = clock
        self._http: httpx.Client | None = None
        self._http_lock = threading.Lock()

    # ------------------------------------------------------------------ public

    def complete(
        self,
        messages: tuple[Message, ...],
        *,
        temperature: float = 0.0,
        seed: int = 0,
        sample: int = 0,
        prompt_version: str,
    ) -> Completion:
        try:
            return self._complete(messages, temperature, seed, sample, prompt_version)
        except ModelError as exc:
            # The boundary where text leaves the client: no key, no credentials of a URL.
            exc.args = (redact(str(exc)),)
            if isinstance(exc, ReplyParseError):  # a reply the provider could not read
                exc.raw_reply = redact(exc.raw_reply)
                exc.messages = exc.messages or messages
            raise

    def _complete(
        self,
        messages: tuple[Message, ...],
        temperature: float,
        seed: int,
        sample: int,
        prompt_version: str,
    ) -> Completion:
        spec = self.endpoint.spec
        images = [image for m in messages for image in m.images]
        if images and not spec.vision:
            raise ConfigError(
                f"{self.name} takes no images (models.toml: vision = false), and this request "
                f"carries {len(images)}; models that do: {', '.join(vision_models())}")
        key = cache_key(
            provider=spec.provider,
            model_id=spec.model_id,
            base_url=self.endpoint.public_url,  # a key rotated inside the URL keeps the cache
            messages=messages,
            temperature=temperature,
            seed=seed,
            sample=sample,
            prompt_version=prompt_version,
            max_tokens=spec.max_tokens,
        )
        entry = self._cache.get(key) if self._cache else None
        if entry is not None:
            return self._completion(entry, cached=True, attempts=0)
        request = ProviderRequest(
            model_id=spec.model_id,
            messages=messages,
            temperature=temperature,
            seed=request_seed(seed, sample),
            max_tokens=spec.max_tokens,
        )
        try:
            entry, attempts = self._call_with_retries(request)
        except RejectedError as exc:
            if images and exc.status in _IMAGE_REJECTED:
                raise ModelError(
                    f"{exc} (the request carried a {images[0].width}x{images[0].height} px PNG "
                    f"image: does {spec.model_id!r} at this server take images?)") from None
            raise
        if self._cache:
            self._cache.put(key, entry)
        return self._completion(entry, cached=False, attempts=attempts)

    def close(self) -> None:
        with self._http_lock:
            if self._http is not None:
                self._http.close()
                self._http = None

    def __enter__(self) -> LLMClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ policy

    def _call_with_retries(self, request: ProviderRequest) -> tuple[CacheEntry, int]:
        breakers = breaker.active()
        deadline = self._clock() + (self._max_retries + 1) * self._timeout_s
        attempt = 0
        while True:
            attempt += 1
            breakers.check(self.name)
            try:
                with self._slots:
                    start = self._clock()
                    reply = self._provider.complete(request, self._post)
                    latency = self._clock() - start
            except RetryableError as exc:
                self._failed(exc, attempt, deadline, breakers)
                # Sleep outside the semaphore so a backing-off thread does not hold a slot.
                self._sleep(self._delay(attempt, exc.retry_after_s))
                continue
            entry = CacheEntry(
                redact(reply.text), reply.input_tokens, reply.output_tokens, reply.truncated,
                latency,
            )
            return entry, attempt

    def _failed(self, exc: RetryableError, attempt: int, deadline: float,
                breakers: breaker.Breakers) -> None:
        """Count a failed attempt towards the breaker, and raise if the request ends here."""
        left = deadline - self._clock()
        gave_up = None
        if exc.retry_after_s is not None and exc.retry_after_s > left:
            gave_up = (f"{exc}; its Retry-After of {exc.retry_after_s:g} s is past the "
                       f"{max(0.0, left):.0f} s left of the request's time budget "
                       f"({self._max_retries + 1} attempts x {self._timeout_s:g} s)")
        elif attempt > self._max_retries:
            gave_up = f"gave up after {attempt} attempts: {exc}"
        rate_limited = gave_up is not None and exc.status == RATE_LIMITED
        if exc.unreachable or rate_limited:
            opened = breakers.failure(self.name, gave_up or str(exc), self._breaker_threshold)
            if opened is not None:
                raise ModelUnreachableError(opened) from None
        if gave_up is None:
            return
        if exc.unreachable or rate_limited:
            raise ModelUnreachableError(f"{self.name} unreachable: {gave_up}") from None
        raise ModelError(f"{self.name}: {gave_up}") from None

    def _delay(self, attempt: int, retry_after_s: float | None) -> float:
        # No jitter: the concurrency limit already keeps bursts small, and fixed delays keep
        # runs and tests reproducible. A server's Retry-After (within the request's time
        # budget, see _failed) wins over the exponential delay, which is capped.
        if retry_after_s is not None:
            return retry_after_s
        base, cap = self._backoff
        return min(cap, base * 2 ** (attempt - 1))

    def _completion(self, entry: CacheEntry, *, cached: bool, attempts: int) -> Completion:
        spec = self.endpoint.spec
        cost = (
            entry.input_tokens * spec.price_input_usd_per_mtok
            + entry.output_tokens * spec.price_output_usd_per_mtok
        ) / 1e6
        return Completion(
            text=redact(entry.text),  # also entries cached before redaction existed
            input_tokens=entry.input_tokens,
            output_tokens=entry.output_tokens,
            cost_usd=cost,
            cached=cached,
            latency_s=entry.latency_s,
            attempts=attempts,
            truncated=entry.truncated,
        )

    # ------------------------------------------------------------------ transport

    def _client(self) -> httpx.Client:
        with self._http_lock:
            if self._http is None:
                self._http = httpx.Client(timeout=httpx.Timeout(self._timeout_s))
            return self._http

    def _post(self, url: str, headers: dict[str, str], body: dict[str, Any]) -> Any:
        shown = redact(url)
        try:
            response = self._client().post(url, headers=headers, json=body)
        except httpx.TimeoutException:
            raise RetryableError(
                f"no response from {shown} within {self._timeout_s:g} s", status=None
            ) from None
        except httpx.TransportError as exc:
            raise RetryableError(
                f"connection to {shown} failed: {redact(str(exc))}", status=None
            ) from None
        status = response.status_code
        # Bodies are redacted before they are cut, so a cut never splits a key out of reach.
        text = redact(response.text)
        if status in _RETRY_STATUSES or status >= 500:
            what = "rate limited: " if status == RATE_LIMITED else ""
            raise RetryableError(
                f"{what}{shown} answered HTTP {status}: {text[:200]}",
                status=status,
                retry_after_s=parse_retry_after(response.headers.get("retry-after")),
            )
        breaker.active().success(self.name)  # an answer the request can end with
        if status >= 400:
            hint = ""
            if status in (401, 403):
                hint = f" (check {self.endpoint.key_source or 'the API key'})"
            raise RejectedError(f"{shown} answered HTTP {status}{hint}: {text[:300]}", status)
        try:
            return response.json()
        except ValueError:
            raise ModelError(f"{shown} answered with non-JSON: {text[:200]!r}") from None


def check_reachable(names: list[str], timeout_s: float = REACHABILITY_TIMEOUT_S) -> None:
    """Connect to the base URL of every remote model of ``names``; one ModelUnreachableError
    naming each that cannot be reached (refused, DNS failure, no connection within
    ``timeout_s``). Any HTTP answer, an error status included, counts as reachable."""
    problems = []
    for name in names:
        endpoint = resolve(name)
        if endpoint.spec.offline:
            continue
        try:
            with httpx.Client(timeout=httpx.Timeout(timeout_s)) as http:
                http.get(endpoint.base_url)
        except (httpx.ConnectError, httpx.ConnectTimeout, httpx.UnsupportedProtocol) as exc:
            why = redact(str(exc)) or type(exc).__name__
            problems.append(
                f"{endpoint.name}: cannot connect to {endpoint.public_url} ({why}); start the "
                f"server or set {env_prefix(endpoint.spec.name)}_BASE_URL"
            )
        except httpx.HTTPError:
            pass  # connected; whether it answers requests is the circuit breaker's concern
    if problems:
        raise ModelUnreachableError(
            "; ".join(problems)
            + " (--no-reachability-check skips this check, e.g. to rerun from the cache)"
        )


def request_seed(seed: int, sample: int) -> int:
    """The seed sent with sample ``sample``: distinct per sample, so providers that honour
    a seed do not return the same answer for every sample of a label."""
    return int(np.random.SeedSequence([seed, sample]).generate_state(1)[0] >> 1)


def parse_retry_after(value: str | None) -> float | None:
    """``Retry-After`` as seconds (a number or an HTTP date); None if absent or unreadable."""
    if not value:
        return None
    try:
        return max(0.0, float(value))
    except ValueError:
        pass
    try:
        when = email.utils.parsedate_to_datetime(value)
    except (TypeError, ValueError):
        return None
    return max(0.0, when.timestamp() - time.time())
