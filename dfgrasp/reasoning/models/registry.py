"""The model registry: names and aliases, endpoints and keys from the environment, readiness.

Models are defined in ``models.toml``. A name resolves to an :class:`Endpoint` (the spec
plus the base URL and key in effect): the base URL from ``DFGRASP_<NAME>_BASE_URL`` or the
spec's default, the key from ``DFGRASP_<NAME>_API_KEY`` or the provider's usual variable.
A model that needs a key it cannot find fails here, before any run starts. ``vision``
marks the models that take images (the vision methods need one; :func:`vision_models`).
"""

from __future__ import annotations

import dataclasses
import os
import re
import tomllib
from dataclasses import dataclass
from functools import cache
from importlib import resources

from dfgrasp.config import build
from dfgrasp.errors import ConfigError, CredentialsError, UnknownNameError
from dfgrasp.redact import redact, register, register_url
from dfgrasp.registry import Registry

GENERIC = "openai-compatible"  # used as openai-compatible:<model-id>
OFFLINE_PROVIDERS = frozenset({"table", "naive"})
PROVIDERS = frozenset({"openai-chat", "anthropic-messages"}) | OFFLINE_PROVIDERS


@dataclass(frozen=True)
class ModelSpec:
    name: str
    provider: str  # openai-chat, anthropic-messages, table, naive
    model_id: str
    base_url: str = ""
    key_env: str = ""
    key_required: bool = True
    aliases: tuple[str, ...] = ()
    max_tokens: int = 1024  # replies are one JSON object; this leaves room for prose around it
    price_input_usd_per_mtok: float = 0.0
    price_output_usd_per_mtok: float = 0.0
    vision: bool = False  # takes images with its prompts
    notes: str = ""

    @property
    def offline(self) -> bool:
        return self.provider in OFFLINE_PROVIDERS


@dataclass(frozen=True)
class Endpoint:
    spec: ModelSpec
    name: str  # as recorded in results: the canonical name, or openai-compatible:<id>
    base_url: str
    api_key: str | None = dataclasses.field(default=None, repr=False)  # never printed
    key_source: str = ""  # the variable the key came from

    @property
    def public_url(self) -> str:
        """The base URL with any credentials in it redacted: what may be shown or recorded."""
        return redact(self.base_url)

    def record(self) -> dict[str, str]:
        """What a run records of this endpoint (never the key)."""
        return {"provider": self.spec.provider, "base_url": self.public_url,
                "model_id": self.spec.model_id}


@dataclass(frozen=True)
class ModelStatus:
    """One line of ``bench list models``."""

    name: str
    aliases: tuple[str, ...]
    provider: str
    model_id: str
    ready: bool
    reason: str  # why not ready, or where the endpoint and key come from
    vision: bool = False


@cache
def models() -> Registry[ModelSpec]:
    text = resources.files("dfgrasp.reasoning").joinpath("models/models.toml").read_text()
    reg: Registry[ModelSpec] = Registry("model")
    for name, table in tomllib.loads(text).items():
        spec = build(ModelSpec, {**table, "name": name}, where=f"models.toml [{name}]")
        if spec.provider not in PROVIDERS:
            raise ConfigError(
                f"models.toml [{name}]: unknown provider {spec.provider!r}; "
                f"known: {', '.join(sorted(PROVIDERS))}"
            )
        if spec.vision and spec.offline:
            raise ConfigError(f"models.toml [{name}]: the offline {spec.provider} model reads "
                              "text only; vision = true needs a model behind an API")
        reg.add(name, spec, aliases=spec.aliases)
    return reg


def env_prefix(name: str) -> str:
    """``claude-3.5-sonnet`` -> ``DFGRASP_CLAUDE_3_5_SONNET``."""
    return "DFGRASP_" + re.sub(r"[-.]", "_", name).upper()


def spec_for(name: str) -> tuple[ModelSpec, str]:
    """The spec of ``name`` and the name results record for it."""
    if name.startswith(GENERIC + ":"):
        model_id = name.split(":", 1)[1].strip()
        if not model_id:
            raise ConfigError(f"{name!r} needs a model id: {GENERIC}:<model-id>")
        generic = dataclasses.replace(models().get(GENERIC), model_id=model_id)
        return generic, f"{GENERIC}:{model_id}"
    try:
        canonical = models().canonical(name)
    except UnknownNameError:
        raise UnknownNameError(
            f"unknown model {name!r}; known: {', '.join(known_names())}"
        ) from None
    if canonical == GENERIC:
        raise ConfigError(f"{GENERIC} needs a model id: {GENERIC}:<model-id>")
    return models().get(canonical), canonical


def known_names() -> list[str]:
    return [_shown(n) for n in models().names()]


def vision_models() -> list[str]:
    """The models that take images, as ``--models`` names them."""
    return [_shown(n) for n, spec in models().items() if spec.vision]


def _shown(name: str) -> str:
    return f"{GENERIC}:<model-id>" if name == GENERIC else name


def resolve(name: str) -> Endpoint:
    """The endpoint of ``name``; CredentialsError naming the variable if one is missing."""
    return _endpoint(*spec_for(name))


def _endpoint(spec: ModelSpec, recorded: str) -> Endpoint:
    if spec.offline:
        return Endpoint(spec, recorded, base_url="")
    prefix = env_prefix(spec.name)
    base_url = _env(f"{prefix}_BASE_URL") or spec.base_url
    if not base_url:
        raise CredentialsError(f"{recorded} needs a base URL: set {prefix}_BASE_URL")
    register_url(base_url)  # from here on its credentials are redacted wherever they appear
    if not base_url.startswith(("http://", "https://")):
        raise ConfigError(
            f"{prefix}_BASE_URL must start with http:// or https://, got {redact(base_url)!r}"
        )
    key_vars = [v for v in (f"{prefix}_API_KEY", spec.key_env) if v]
    for var in key_vars:
        if _env(var):
            register(_env(var))
            return Endpoint(spec, recorded, base_url, api_key=_env(var), key_source=var)
    if spec.key_required:
        raise CredentialsError(f"{recorded} needs an API key: set {' or '.join(key_vars)}")
    return Endpoint(spec, recorded, base_url)


def check_ready(names: list[str]) -> None:
    """Raise one CredentialsError naming every missing variable of ``names``."""
    problems = []
    for name in names:
        try:
            resolve(name)
        except CredentialsError as exc:
            problems.append(str(exc))
    if problems:
        raise CredentialsError("; ".join(problems))


def list_models() -> list[ModelStatus]:
    """Every registered model with whether it is ready to run and why not."""
    rows = []
    for name, spec in models().items():
        shown = _shown(name)
        try:
            endpoint = _endpoint(spec, shown)
        except ConfigError as exc:  # a missing key or base URL, or a malformed one
            rows.append(ModelStatus(shown, spec.aliases, spec.provider, spec.model_id, False,
                                    str(exc), spec.vision))
            continue
        if spec.offline:
            reason = "offline, no network"
        else:
            key = f"key from {endpoint.key_source}" if endpoint.key_source else "no key"
            reason = f"{endpoint.public_url}, {key} (configured; the server is not contacted)"
        rows.append(ModelStatus(shown, spec.aliases, spec.provider, spec.model_id, True, reason,
                                spec.vision))
    return rows


def _env(var: str) -> str | None:
    value = os.environ.get(var, "").strip()
    return value or None
