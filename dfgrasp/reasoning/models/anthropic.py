"""Anthropic Messages wire format (Claude).

A message with images is sent as content blocks: each image as a base64 ``image`` block
(``image/png``), then its text, the order Anthropic recommends.
"""

from __future__ import annotations

from pydantic import BaseModel, model_validator
from pydantic_core import PydanticCustomError

from dfgrasp.reasoning.models.provider import (PostJson, ProviderReply, ProviderRequest, TokenCount,
                                               endpoint_url, image_base64, read_reply)
from dfgrasp.types import Message

API_VERSION = "2023-06-01"


class _Block(BaseModel):
    type: str
    text: str | None = None

    @model_validator(mode="after")
    def _text_of_text_blocks(self) -> _Block:
        if self.type == "text" and self.text is None:
            raise PydanticCustomError("text_block", "a text block needs a string text")
        return self


class _Usage(BaseModel):
    input_tokens: TokenCount | None = None
    output_tokens: TokenCount | None = None


class _Reply(BaseModel):
    # Text blocks are the answer; others (thinking, tool use) are skipped.
    content: list[_Block]
    stop_reason: str | None = None
    usage: _Usage | None = None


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
            {"role": m.role, "content": _content(m)} for m in request.messages if m.role != "system"
        ]
        body = {
            "model": request.model_id,
            "max_tokens": request.max_tokens,
            "temperature": request.temperature,
            "messages": turns,
        }
        if system:
            body["system"] = system
        reply = read_reply(_Reply, post(self._url, self._headers, body), self._url)
        usage = reply.usage or _Usage()
        return ProviderReply(
            text="".join(b.text or "" for b in reply.content if b.type == "text"),
            input_tokens=usage.input_tokens or 0,
            output_tokens=usage.output_tokens or 0,
            truncated=reply.stop_reason == "max_tokens",
        )


def _content(message: Message) -> str | list[dict]:
    if not message.images:
        return message.content
    return [{"type": "image", "source": {"type": "base64", "media_type": "image/png",
                                         "data": image_base64(i)}}
            for i in message.images] + [{"type": "text", "text": message.content}]
