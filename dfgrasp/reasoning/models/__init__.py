"""LLM models: the registry of names, the one client wrapper, and the providers behind it.

``get_client("gpt4o")`` resolves the name (``models.toml``), checks its key and base URL,
and returns an :class:`LLMClient` over the right provider. Offline models (``table``,
``naive``) go through the same client as remote ones.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from dfgrasp.paths import cache_dir as default_cache_dir
from dfgrasp.reasoning.models.cache import ResponseCache
from dfgrasp.reasoning.models.client import ClientSettings, Completion, LLMClient, check_reachable
from dfgrasp.reasoning.models.provider import Provider
from dfgrasp.reasoning.models.registry import (
    Endpoint,
    ModelSpec,
    ModelStatus,
    check_ready,
    list_models,
    resolve,
)

__all__ = [
    "ClientSettings",
    "Completion",
    "LLMClient",
    "ModelSpec",
    "ModelStatus",
    "check_reachable",
    "check_ready",
    "get_client",
    "list_models",
    "serve_clients",
    "shared_client",
]


def get_client(name: str, *, cache_dir: Path | None = None, use_cache: bool = True,
               **options: Any) -> LLMClient:
    """A client for model ``name``; raises CredentialsError or UnknownNameError before any request.

    Replies are cached under ``cache_dir`` (default ``dfgrasp.paths.cache_dir() / "llm"``).
    ``options`` are the client's own (``timeout_s``, ``max_retries``, ``breaker_threshold``,
    ``concurrency``, the backoff, ``sleep``): :class:`LLMClient` holds their defaults.
    """
    endpoint = resolve(name)
    cache = None
    if use_cache:
        cache = ResponseCache(Path(cache_dir) if cache_dir else default_cache_dir() / "llm")
    return LLMClient(endpoint, _provider(endpoint), cache=cache, **options)


_shared: dict[str, tuple[tuple, LLMClient]] = {}
_served: dict[str, LLMClient] = {}


def serve_clients(clients: dict[str, LLMClient]) -> None:
    """Answer these models from the given clients instead of one made in this process (a Ray
    worker's stand-ins for the one client per model that the whole cluster shares)."""
    _served.clear()
    _served.update(clients)


def shared_client(name: str, settings: ClientSettings = ClientSettings()) -> LLMClient:
    """One client per model and process (each holds its cache and rate limits).

    A client is kept while what it was made from stays the same: a later run in the same
    process with another base URL, key, cache directory or settings gets a new one.
    """
    if name in _served:
        return _served[name]
    endpoint = resolve(name)
    made_from = (endpoint.base_url, endpoint.api_key, str(default_cache_dir()), settings)
    held = _shared.get(name)
    if held is None or held[0] != made_from:
        if held is not None:
            held[1].close()
        client = get_client(
            name,
            timeout_s=settings.timeout_s,
            max_retries=settings.attempts - 1,
            breaker_threshold=settings.breaker_threshold,
        )
        _shared[name] = (made_from, client)
    return _shared[name][1]


def _provider(endpoint: Endpoint) -> Provider:
    # Imported here so that a provider's module loads only when one of its models is used.
    kind = endpoint.spec.provider
    if kind == "openai-chat":
        from dfgrasp.reasoning.models.openai_chat import OpenAIChat

        return OpenAIChat(endpoint.base_url, endpoint.api_key)
    if kind == "anthropic-messages":
        from dfgrasp.reasoning.models.anthropic import AnthropicMessages

        return AnthropicMessages(endpoint.base_url, endpoint.api_key)
    from dfgrasp.reasoning.models.offline import OFFLINE_MODELS

    return OFFLINE_MODELS[kind]()  # the registry admits no other provider names
