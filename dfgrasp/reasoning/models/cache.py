"""On-disk response cache: one JSON file per reply, named by a hash of what decides it.

The key covers everything that decides the answer (provider, model id, base URL, messages and
the SHA-256 of each image they carry, temperature, seed, sample index, prompt version, token
limit) and nothing secret: the API key is never part of a key or a file. A message without
images keys as it did before images existed, so text-only entries stay valid. Writes go to a temporary file in the same folder and
are renamed into place, so parallel processes never read a half-written entry.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from dfgrasp.types import Message
from dfgrasp.writers import write_atomic

# Bump when the entry layout or the meaning of a key field changes.
CACHE_FORMAT = 1


@dataclass(frozen=True)
class CacheEntry:
    text: str
    input_tokens: int
    output_tokens: int
    truncated: bool
    latency_s: float


def cache_key(
    *,
    provider: str,
    model_id: str,
    base_url: str,
    messages: tuple[Message, ...],
    temperature: float,
    seed: int,
    sample: int,
    prompt_version: str,
    max_tokens: int,
) -> str:
    fields: dict[str, Any] = {
        "format": CACHE_FORMAT,
        "provider": provider,
        "model_id": model_id,
        "base_url": base_url.rstrip("/"),
        "messages": [[m.role, m.content, *([[i.sha256 for i in m.images]] if m.images else [])]
                     for m in messages],
        "temperature": float(temperature),
        "seed": seed,
        "sample": sample,
        "prompt_version": prompt_version,
        "max_tokens": max_tokens,
    }
    canonical = json.dumps(fields, sort_keys=True, ensure_ascii=False, separators=(",", ":"))
    return hashlib.sha256(canonical.encode("utf-8")).hexdigest()


class ResponseCache:
    def __init__(self, root: Path) -> None:
        self.root = Path(root)

    def _path(self, key: str) -> Path:
        return self.root / key[:2] / f"{key}.json"

    def get(self, key: str) -> CacheEntry | None:
        try:
            data = json.loads(self._path(key).read_text(encoding="utf-8"))
            return CacheEntry(**data)
        except FileNotFoundError:
            return None
        except (ValueError, TypeError):
            # An entry from another format version: treat as a miss and let put() replace it.
            return None

    def put(self, key: str, entry: CacheEntry) -> None:
        path = self._path(key)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(path, json.dumps(asdict(entry), ensure_ascii=False))
