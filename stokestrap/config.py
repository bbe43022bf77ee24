"""Validated configuration from nested dicts (TOML): dataclasses with ranges in their metadata.

A field declares what it accepts with ``spec(default, lo=..., hi=..., choices=..., unit=...)``.
``build(cls, data, path)`` checks every key (unknown keys, missing values, wrong types, values
out of range) and raises ``ConfigError`` naming the key path and what is allowed, e.g.
``vesicle.nu = 1.3 is out of range: allowed 0 < nu <= 1``. A sub-table is a dataclass field
(built recursively); ``Overrides`` is the base of a table that overrides some of a component's
own defaults (None: the component's default), checked by the component itself (``construct``).
"""
from __future__ import annotations

import dataclasses
import math
import reprlib
import typing
from typing import Any

_SHORT = reprlib.Repr()
_SHORT.maxlevel, _SHORT.maxstring, _SHORT.maxother, _SHORT.maxlong = 3, 60, 60, 40
_SHORT.maxlist = _SHORT.maxtuple = _SHORT.maxdict = _SHORT.maxset = 6


def show(value: Any) -> str:
    """A value for an error message: its repr cut short (a huge or deeply nested value must not
    fill the terminal, nor raise RecursionError)."""
    try:
        return _SHORT.repr(value)
    except Exception:     # a repr that fails
        return f"<{type(value).__name__}>"


class ConfigError(ValueError):
    """Invalid configuration; the message names the key and the allowed values."""


REQUIRED = dataclasses.MISSING


def spec(default: Any = REQUIRED, *, lo: float | None = None, hi: float | None = None, lo_open: bool = False,
         hi_open: bool = False, choices: tuple | None = None, unit: str = "", doc: str = "",
         typed_by_owner: bool = False) -> Any:
    """A dataclass field with its allowed range or choices (and unit) in the metadata.

    typed_by_owner: ``build`` passes the raw table on and the dataclass's ``__post_init__`` gives
    it its type (for a table whose type depends on another key, e.g. controller.settings).
    """
    meta = {"lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open, "choices": choices, "unit": unit, "doc": doc,
            "typed_by_owner": typed_by_owner}
    if isinstance(default, (dict, list)) or dataclasses.is_dataclass(default):
        return dataclasses.field(default_factory=lambda d=default: _copy(d), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def _copy(d: Any) -> Any:
    return dataclasses.replace(d) if dataclasses.is_dataclass(d) else type(d)(d)


def describe_range(name: str, meta: dict) -> str:
    if meta.get("choices"):
        return "one of " + ", ".join(repr(c) for c in meta["choices"])
    lo, hi = meta.get("lo"), meta.get("hi")
    parts = []
    if lo is not None:
        parts.append(f"{lo} {'<' if meta.get('lo_open') else '<='} {name}")
    if hi is not None:
        parts.append(f"{name} {'<' if meta.get('hi_open') else '<='} {hi}")
    rng = (parts[0] + parts[1][len(name):]) if len(parts) == 2 else (parts[0] if parts else "any value")
    return rng + (f" ({meta['unit']})" if meta.get("unit") else "")


def check_value(path: str, name: str, value: Any, meta: dict) -> None:
    """Raise ConfigError when ``value`` is outside the field's choices or range."""
    if meta.get("choices") and value not in meta["choices"]:
        raise ConfigError(f"{path} = {show(value)} is not allowed: {describe_range(name, meta)}")
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        lo, hi = meta.get("lo"), meta.get("hi")
        bad = not math.isfinite(value)
        if lo is not None:
            bad |= value <= lo if meta.get("lo_open") else value < lo
        if hi is not None:
            bad |= value >= hi if meta.get("hi_open") else value > hi
        if bad:
            raise ConfigError(f"{path} = {show(value)} is out of range: allowed {describe_range(name, meta)}")


def _coerce(path: str, value: Any, tp: Any) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin is typing.Union or str(origin) == "<class 'types.UnionType'>":
        if value is None and type(None) in args:
            return None
        for a in args:
            if a is type(None):
                continue
            try:
                return _coerce(path, value, a)
            except ConfigError:
                continue
        raise ConfigError(f"{path} = {show(value)} has the wrong type: expected {tp}")
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{path} = {show(value)} has the wrong type: expected a number")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{path} = {show(value)} has the wrong type: expected an integer")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{path} = {show(value)} has the wrong type: expected true or false")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{path} = {show(value)} has the wrong type: expected a string")
        return value
    if origin is tuple and args and args[-1] is not Ellipsis:
        if not isinstance(value, (list, tuple)) or len(value) != len(args):
            raise ConfigError(f"{path} = {show(value)} has the wrong type: expected {len(args)} values {tp}")
        return tuple(_coerce(f"{path}[{i}]", v, a) for i, (v, a) in enumerate(zip(value, args)))
    if origin is dict or tp is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{path} must be a table")
        return dict(value)
    if dataclasses.is_dataclass(tp):
        return build(tp, value, path)
    return value


def build(cls: type, data: Any, path: str) -> Any:
    """Instantiate dataclass ``cls`` from ``data`` (a dict), validating every key."""
    if dataclasses.is_dataclass(data):
        return data
    if not isinstance(data, dict):
        raise ConfigError(f"{path} must be a table of keys, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - set(fields), key=str)
    if unknown:
        raise ConfigError(f"unknown key {path + '.' if path else ''}{show(unknown[0]).strip(chr(39))}: allowed keys in "
                          f"[{path or 'scene'}] are {', '.join(sorted(fields))}")
    kwargs = {}
    for name, f in fields.items():
        key = f"{path}.{name}" if path else name
        if name in data:
            value = data[name] if f.metadata.get("typed_by_owner") else _coerce(key, data[name], hints[name])
            check_value(key, name, value, f.metadata)
            kwargs[name] = value
        elif f.default is REQUIRED and f.default_factory is REQUIRED:  # type: ignore[misc]
            raise ConfigError(f"missing value {key}: {describe_range(name, f.metadata)}"
                              + (f" — {f.metadata['doc']}" if f.metadata.get("doc") else ""))
    return construct(path, cls, kwargs)


def construct(path: str, factory: Any, kwargs: dict[str, Any]) -> Any:
    """``factory(**kwargs)``, its ValueError a ConfigError under ``path``: a message that starts
    with one of the keys ("horizon: must be ...") becomes "<path>.horizon: must be ..."."""
    try:
        return factory(**kwargs)
    except ConfigError:
        raise
    except ValueError as exc:
        msg = str(exc)
        key = msg.split(":", 1)[0]
        names = {f.name for f in dataclasses.fields(factory)} if dataclasses.is_dataclass(factory) else set(kwargs)
        raise ConfigError(f"{path}.{msg}" if key in names and path else f"{path}: {msg}") from None


class Overrides:
    """Base of a dataclass of optional overrides of a component's defaults: every field defaults
    to None, which means "the component's own default"; the component checks the values."""

    def given(self) -> dict[str, Any]:
        """The fields that are set (not None), as keyword arguments of the component."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if getattr(self, f.name) is not None}

    def __repr__(self) -> str:      # subclasses are declared with @dataclass(repr=False)
        return f"{type(self).__name__}({', '.join(f'{k}={v!r}' for k, v in self.given().items())})"


def validate(obj: Any, path: str) -> None:
    """Check the ranges of an already constructed dataclass (for Scene(...) built in Python)."""
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        key = f"{path}.{f.name}" if path else f.name
        if dataclasses.is_dataclass(value):
            validate(value, key)
        elif value is not None:
            check_value(key, f.name, value, f.metadata)


def to_dict(obj: Any) -> dict:
    """Nested plain dict of a configuration dataclass (None values dropped, TOML-friendly)."""
    out = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            v = to_dict(v)
        if v is not None:
            out[f.name] = v
    return out
