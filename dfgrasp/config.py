"""Settings from TOML, JSON and Python, all checked by one validation layer.

A settings class is a frozen pydantic dataclass (:func:`settings`) whose fields carry their
valid range (``Annotated[float, Field(gt=0)]``). Every way of making one goes through it: a
suite file or ``run.json`` (:func:`build`), a command-line override (:func:`override`), a
direct ``ExecutionConfig(timestep_s=0)`` in Python. A bad value raises :class:`ConfigError`
(:class:`UnknownNameError` when only names are unknown) with one line per problem, naming the
setting as the user wrote it and what is valid, e.g.
``suite.toml: [execution] slip_tolerance_m = -1: must be > 0``.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import tomllib
import types
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import annotated_types
import pydantic
import pydantic_core
from pydantic import AfterValidator, ConfigDict, TypeAdapter, ValidationError

from dfgrasp.errors import ConfigError, UnknownNameError

C = TypeVar("C")

# strict: no "3" for 3 or true for 1; TOML's tables and lists still make dataclasses and
# tuples because data is validated in JSON mode (build); nan and inf are never a setting
SETTINGS_CONFIG = ConfigDict(strict=True, extra="forbid", allow_inf_nan=False)
UNKNOWN_NAME = "unknown_name"  # the error type of a name missing from its registry


def load_toml(path: Path) -> dict[str, Any]:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(f"config file {path} does not exist") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path} is not valid TOML (UTF-8 text): {exc}") from None
    except OSError as exc:
        raise ConfigError(f"cannot read config file {path}: {exc.strerror or exc}") from None


def settings(cls: type[C]) -> type[C]:
    """``cls`` as a frozen pydantic dataclass whose construction raises :class:`ConfigError`
    naming the bad fields (``dataclasses.replace`` and pickling work as for any dataclass)."""
    cls = pydantic.dataclasses.dataclass(frozen=True, config=SETTINGS_CONFIG)(cls)
    validated_init = cls.__init__

    @functools.wraps(validated_init)
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        try:
            validated_init(self, *args, **kwargs)
        except ValidationError as exc:
            raise config_error(exc, cls, cls.__name__) from None

    cls.__init__ = __init__
    return cls


def check_known(canonical: Callable[[str], str], name: str) -> str:
    """``name`` if ``canonical`` (a registry's) knows it; else a validation error listing the
    known names (raised as :class:`UnknownNameError`)."""
    try:
        canonical(name)
    except UnknownNameError as exc:
        raise pydantic_core.PydanticCustomError(UNKNOWN_NAME, "{message}",
                                                {"message": str(exc)}) from None
    return name


def known(canonical: Callable[[str], str]) -> AfterValidator:
    """A field validator: :func:`check_known`; the value is kept as written."""
    return AfterValidator(functools.partial(check_known, canonical))


@functools.cache
def _adapter(cls: type) -> TypeAdapter:
    if not hasattr(cls, "__pydantic_fields__"):  # a plain dataclass: the same strict rules
        pydantic.with_config(SETTINGS_CONFIG)(cls)
    return TypeAdapter(cls)


def build(cls: type[C], data: Any, where: str = "config") -> C:
    """``cls`` from a TOML or JSON table; nested dataclasses come from sub-tables. Unknown keys,
    missing keys, wrong types and values out of range raise :class:`ConfigError`."""
    if not isinstance(data, dict):
        raise ConfigError(f"{where} must be a table, got {type(data).__name__}")
    try:
        text = pydantic_core.to_json(data, inf_nan_mode="constants", fallback=str)
        return _adapter(cls).validate_json(text)
    except ValidationError as exc:
        raise config_error(exc, cls, where) from None


def override(obj: C, where: str = "config", **changes: Any) -> C:
    """``dataclasses.replace`` through the same checks as :func:`build`, errors naming ``where``."""
    data = {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}  # type: ignore[arg-type]
    return build(type(obj), {**data, **changes}, where)


def config_error(exc: ValidationError, cls: type, where: str) -> ConfigError:
    """One line per problem of ``exc`` (validating ``cls``), each starting with ``where``."""
    errors = exc.errors(include_url=False)
    lines = [f"{where}: {_problem(err, cls)}" for err in errors]
    unknown = all(err["type"] in (UNKNOWN_NAME, "literal_error") for err in errors)
    return (UnknownNameError if unknown else ConfigError)("\n".join(lines))


_TYPES = {
    "int_type": "must be an integer", "int_from_float": "must be an integer",
    "float_type": "must be a number", "finite_number": "must be a finite number",
    "bool_type": "must be true or false", "string_type": "must be a string",
    "tuple_type": "must be a list", "list_type": "must be a list", "dict_type": "must be a table",
    "dataclass_type": "must be a table", "dataclass_exact_type": "must be a table",
    "path_type": "must be a path string",
}
_BOUNDS = ((annotated_types.Gt, "gt", ">"), (annotated_types.Ge, "ge", ">="),
           (annotated_types.Lt, "lt", "<"), (annotated_types.Le, "le", "<="))


def _problem(err: dict, root: type) -> str:
    loc = tuple(err["loc"])
    if loc and isinstance(loc[0], int):  # a positional argument: name its field
        loc = (list(_fields(root))[loc[0]], *loc[1:])
    tp, info, owner = _field_at(root, loc)
    kind = err["type"]
    if kind in ("unexpected_keyword_argument", "extra_forbidden"):
        valid_keys = ", ".join(_fields(owner))
        return f"{_setting(loc, err['input'])}: unknown key; valid keys: {valid_keys}"
    if kind in ("missing", "missing_argument"):
        required = [n for n, f in _fields(owner).items() if f.default is dataclasses.MISSING
                    and f.default_factory is dataclasses.MISSING]
        return f"{_setting(loc)}: missing; required: {', '.join(required)}"
    valid = _valid(info)
    if kind == "literal_error":
        problem = f"unknown name; known: {', '.join(map(str, typing.get_args(tp)))}"
    elif kind in _TYPES:
        problem = _TYPES[kind] + (f" {valid}" if valid else "")
    elif kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        problem = f"must be {valid}" if valid else err["msg"]
    elif kind == "too_short":
        problem = f"must list at least {err['ctx']['min_length']}"
    else:  # a validator's own message (value_error, unknown_name)
        error = (err.get("ctx") or {}).get("error")
        problem = str(error) if error is not None else err["msg"]
    if dataclasses.is_dataclass(tp) or typing.get_origin(tp) is dict or not loc:  # a table's
        table = ".".join(str(p) for p in loc)
        return f"[{table}] {problem}" if table else problem
    return f"{_setting(loc, err['input'])}: {problem}"


def _field_at(root: type, loc: tuple) -> tuple[Any, Any, type | None]:
    """The type, pydantic FieldInfo (None for a plain dataclass) and owning dataclass at
    ``loc``; the type is None where ``loc`` leaves the declared fields (an unknown key)."""
    tp, info, owner = root, None, None
    for part in loc:
        tp = _unwrap(tp)
        if dataclasses.is_dataclass(tp) and isinstance(part, str):
            owner, fields = tp, getattr(tp, "__pydantic_fields__", {})
            if part not in _fields(tp):
                return None, None, owner
            info = fields.get(part)
            tp = info.annotation if info is not None else typing.get_type_hints(tp)[part]
        elif typing.get_origin(tp) in (dict, tuple):
            tp, info = typing.get_args(tp)[-1 if typing.get_origin(tp) is dict else 0], None
        else:
            return None, None, owner
    return _unwrap(tp), info, owner


def _unwrap(tp: Any) -> Any:
    """``X`` of ``X | None`` and ``Annotated[X, ...]``."""
    if typing.get_origin(tp) is typing.Annotated:
        return _unwrap(typing.get_args(tp)[0])
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return _unwrap(args[0]) if len(args) == 1 else tp
    return tp


def _fields(cls: type | None) -> dict[str, dataclasses.Field]:
    return {f.name: f for f in dataclasses.fields(cls)} if cls is not None else {}


def _valid(info: Any) -> str:
    """The field's range, e.g. ``>= 0 and < 1``; empty when it has none."""
    metadata = info.metadata if info is not None else ()
    bounds = [f"{sign} {getattr(m, attr)}" for m in metadata
              for cls, attr, sign in _BOUNDS if isinstance(m, cls)]
    return " and ".join(bounds)


def _setting(loc: tuple, value: Any = dataclasses.MISSING) -> str:
    """``[a.b] key[0] = value`` as a TOML file would spell the setting."""
    keys = [i for i, p in enumerate(loc) if isinstance(p, str)]
    last = keys[-1] if keys else 0
    table = ".".join(str(p) for p in loc[:last])
    key = "".join([str(loc[last]), *(f"[{p}]" for p in loc[last + 1:])]) if loc else ""
    text = f"[{table}] {key}" if table else key
    return text if value is dataclasses.MISSING else f"{text} = {_toml(value)}"


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, (str, int, float)):
        return json.dumps(value)
    return str(value)
