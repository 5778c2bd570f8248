"""Anthropic Messages wire format (Claude)."""

from __future__ import annotations

from dfgrasp.reasoning.models.provider import (
    PostJson,
    ProviderReply,
    ProviderRequest,
    endpoint_url,
    reply_field,
)

API_VERSION = "2023-06-01"


class AnthropicMessages:
    cacheable = True

    def __init__(self, base_url: str, api_key: str | None) -> None:
        self._url = endpoint_url(base_url, "messages")
        self._headers = {"anthropic-version": API_VERSION}
        if api_key:
            self._headers["x-api-key"] = api_key

    def complete(self, request: ProviderRequest, post: PostJson) -> ProviderReply:
        # The Messages API takes the system prompt apart from the turns and has no seed.
        system = "\n\n".join(m.content for m in request.messages if m.role == "system")
        turns = [
            {"role": m.role, "content": m.content} for m in request.messages if m.role != "system"
        ]
        body = {
            "model": request.model_id,
            "max_tokens": request.max_tokens,
            "temperature": request.temperature,
            "messages": turns,
        }
        if system:
            body["system"] = system
        payload = post(self._url, self._headers, body)
        blocks = reply_field(payload, "content")
        usage = payload.get("usage") or {}
        return ProviderReply(
            text="".join(b.get("text", "") for b in blocks if b.get("type") == "text"),
            input_tokens=int(usage.get("input_tokens") or 0),
            output_tokens=int(usage.get("output_tokens") or 0),
            truncated=payload.get("stop_reason") == "max_tokens",
        )
