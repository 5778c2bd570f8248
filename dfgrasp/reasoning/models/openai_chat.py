"""OpenAI chat-completions wire format: OpenAI, DashScope, DeepSeek, vLLM, Ollama, llama.cpp.

A message with images is sent in the content-parts form: its text, then each image as an
``image_url`` part holding a ``data:image/png;base64,...`` URL, which OpenAI, DashScope's
compatible mode, vLLM, Ollama, llama.cpp's server and LM Studio all read.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, Field, field_validator
from pydantic_core import PydanticCustomError

from dfgrasp.reasoning.models.provider import (PostJson, ProviderReply, ProviderRequest, TokenCount,
                                               endpoint_url, image_base64, read_reply)
from dfgrasp.types import Message


class _Message(BaseModel):
    # deepseek-reasoner keeps its chain of thought in reasoning_content, not here.
    content: str = ""

    @field_validator("content", mode="before")
    @classmethod
    def _text(cls, value: Any) -> Any:
        """A string, null (no text), or the content-parts form: its text parts joined."""
        if value is None:
            return ""
        if not isinstance(value, list):
            return value  # a string, or the str check's own error
        texts = []
        for part in value:
            kind = part.get("type") if isinstance(part, dict) else None
            if kind != "text" or not isinstance(part.get("text"), str):
                raise PydanticCustomError(
                    "content_part", "only text parts can be read, got a part of type {kind}",
                    {"kind": repr(kind) if kind is not None else type(part).__name__})
            texts.append(part["text"])
        return "".join(texts)


class _Choice(BaseModel):
    message: _Message
    finish_reason: str | None = None


class _Usage(BaseModel):
    prompt_tokens: TokenCount | None = None
    completion_tokens: TokenCount | None = None


class _Reply(BaseModel):
    choices: list[_Choice] = Field(min_length=1)
    usage: _Usage | None = None


class OpenAIChat:
    cacheable = True

    def __init__(self, base_url: str, api_key: str | None) -> None:
        self._url = endpoint_url(base_url, "chat/completions")
        # Local servers run without a key; sending none keeps them from rejecting a fake one.
        self._headers = {"Authorization": f"Bearer {api_key}"} if api_key else {}

    def complete(self, request: ProviderRequest, post: PostJson) -> ProviderReply:
        body = {
            "model": request.model_id,
            "messages": [{"role": m.role, "content": _content(m)} for m in request.messages],
            "temperature": request.temperature,
            "seed": request.seed,
            "max_tokens": request.max_tokens,
        }
        reply = read_reply(_Reply, post(self._url, self._headers, body), self._url)
        choice, usage = reply.choices[0], reply.usage or _Usage()
        return ProviderReply(
            text=choice.message.content,
            input_tokens=usage.prompt_tokens or 0,
            output_tokens=usage.completion_tokens or 0,
            truncated=choice.finish_reason == "length",
        )


def _content(message: Message) -> str | list[dict[str, Any]]:
    if not message.images:
        return message.content
    return [{"type": "text", "text": message.content}] + [
        {"type": "image_url", "image_url": {"url": f"data:image/png;base64,{image_base64(i)}"}}
        for i in message.images]
