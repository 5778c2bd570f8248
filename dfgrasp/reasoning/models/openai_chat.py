"""OpenAI chat-completions wire format: OpenAI, DashScope, DeepSeek, vLLM, Ollama, llama.cpp."""

from __future__ import annotations

from dfgrasp.reasoning.models.provider import (
    PostJson,
    ProviderReply,
    ProviderRequest,
    endpoint_url,
    reply_field,
)


class OpenAIChat:
    cacheable = True

    def __init__(self, base_url: str, api_key: str | None) -> None:
        self._url = endpoint_url(base_url, "chat/completions")
        # Local servers run without a key; sending none keeps them from rejecting a fake one.
        self._headers = {"Authorization": f"Bearer {api_key}"} if api_key else {}

    def complete(self, request: ProviderRequest, post: PostJson) -> ProviderReply:
        body = {
            "model": request.model_id,
            "messages": [{"role": m.role, "content": m.content} for m in request.messages],
            "temperature": request.temperature,
            "seed": request.seed,
            "max_tokens": request.max_tokens,
        }
        payload = post(self._url, self._headers, body)
        choice = reply_field(payload, "choices", 0)
        usage = payload.get("usage") or {}
        return ProviderReply(
            # deepseek-reasoner keeps its chain of thought in reasoning_content, not here.
            text=reply_field(choice, "message", "content") or "",
            input_tokens=int(usage.get("prompt_tokens") or 0),
            output_tokens=int(usage.get("completion_tokens") or 0),
            truncated=choice.get("finish_reason") == "length",
        )
