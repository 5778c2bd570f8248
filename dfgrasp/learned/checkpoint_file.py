"""Reading a checkpoint file, the same way for every learned model: a missing, unreadable or
foreign file, or one of another format or made for other inputs, is refused through the
model's own message (which names the command that rebuilds it), never half-loaded. Light to
import: torch loads only when a file is read."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from dfgrasp.errors import ConfigError
from dfgrasp.readers import shown


def env_or_packaged(env: str, packaged: Path) -> Path:
    """``$env`` when it is set, else the checkpoint shipped in the package."""
    value = os.environ.get(env)
    return Path(value) if value else packaged


def refuser(what: str, rebuild: str, env: str) -> Callable[[Path, str], ConfigError]:
    """The refusal of a ``what`` checkpoint: why, the command that rebuilds it, and ``$env``."""

    def refuse(path: Path, why: str) -> ConfigError:
        return ConfigError(f"{what} checkpoint {shown(path)} {why}; rebuild it with `{rebuild}` "
                           f"(or point ${env} at one that fits)")

    return refuse


def read_checked(path: Path, fmt: int, spec: dict[str, Any],
                 refuse_with: Callable[[Path, str], ConfigError]) -> dict[str, Any]:
    """The payload of a checkpoint of format ``fmt`` made for inputs ``spec``; anything else
    is refused through ``refuse_with(path, why)``."""
    import torch

    if not path.exists():
        raise refuse_with(path, "does not exist")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for a truncated or foreign file
        raise refuse_with(path, f"cannot be read ({type(exc).__name__}: {exc})") from None
    if not isinstance(payload, dict) or payload.get("format") != fmt:
        found = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
        raise refuse_with(path, f"is format {found!r}, this code reads format {fmt}")
    if payload.get("input") != spec:
        raise refuse_with(path, f"was made for inputs {payload.get('input')}, this code feeds "
                                f"{spec}")
    return payload
