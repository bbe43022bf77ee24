"""Validated configuration tables (TOML) as pydantic v2 dataclasses, every error reported at once.

A table is a ``@table`` dataclass. A key declares what it accepts with its annotation (taken
exactly: no number from text, no bool as a number; ``Literal[...]`` for choices) and with
``spec(default, lo=..., hi=..., unit=..., doc=...)`` for its range. ``load(cls, data)``
validates a nested dict and raises one ``ConfigError`` listing every problem, each naming the
dotted key and what is allowed, e.g. ``vesicle.nu = 1.3 is out of range: allowed 0.55 <= nu
<= 1.0``; an unknown key is a problem too, naming the valid keys at its level. A table's
``__post_init__`` (checks across its keys, or a component's own, see ``construct``) runs once
its keys are valid and adds its problems to the list. ``Overrides`` is the base of a table of
a component's fields left at the component's default unless set, checked by the component.
"""
from __future__ import annotations

import dataclasses
import functools
import reprlib
import types
import typing
from typing import Any, Literal, NamedTuple

# pydantic is imported where it is used: the image pipeline imports show() alone, and starts faster
_SHORT = reprlib.Repr()
_SHORT.maxlevel, _SHORT.maxstring, _SHORT.maxother, _SHORT.maxlong = 3, 60, 60, 40
_SHORT.maxlist = _SHORT.maxtuple = _SHORT.maxdict = _SHORT.maxset = 6
MAX_LISTED = 20          # problems spelled out in a message (ConfigError.problems holds them all)

TABLE = dict(extra="forbid", allow_inf_nan=False)   # a table's pydantic config: no key that does nothing; finite


def show(value: Any) -> str:
    """A value for an error message: its repr cut short (a huge or deeply nested value must not
    fill the terminal, nor raise RecursionError)."""
    try:
        return _SHORT.repr(value)
    except Exception:     # a repr that fails
        return f"<{type(value).__name__}>"


class Problem(NamedTuple):
    """One thing wrong with a table: ``loc`` the key path from the table validated; ``text``
    follows the key (" = 1.3 is out of range: ...", ": give either ..."); kind "unknown":
    the key is not one of ``text`` (the valid keys at that level)."""

    loc: tuple
    text: str
    kind: str = "value"

    def under(self, loc: tuple) -> Problem:
        return self._replace(loc=tuple(loc) + self.loc)

    def __str__(self) -> str:
        if self.kind == "unknown":
            *table, key = self.loc
            name = key if isinstance(key, str) and len(key) <= 60 else show(key).strip("'")
            if not table:
                return f"unknown section [{name}]: allowed sections are {self.text}"
            return f"unknown key {_dotted(table)}.{name}: allowed keys in [{_dotted(table)}] are {self.text}"
        key = _dotted(self.loc)
        return key + self.text if key else self.text.lstrip(": ")


def _dotted(loc: tuple) -> str:
    """("imaging", "camera", "shape", 1) -> "imaging.camera.shape[1]"."""
    out = ""
    for part in loc:
        if isinstance(part, int) and not isinstance(part, bool):
            out += f"[{part}]"
        else:
            name = part if isinstance(part, str) and len(part) <= 60 else show(part).strip("'")
            out += f".{name}" if out else name
    return out


class ConfigError(ValueError):
    """Invalid configuration: ``problems`` lists every one; the message names each key and what
    is allowed (one line, or a count and one line per problem)."""

    def __init__(self, problems: str | list[Problem]) -> None:
        self.problems = [Problem((), problems)] if isinstance(problems, str) else list(problems)
        lines = [str(p) for p in self.problems]
        if len(lines) == 1:
            message = lines[0]
        else:
            message = f"{len(lines)} errors:\n  " + "\n  ".join(lines[:MAX_LISTED])
            if len(lines) > MAX_LISTED:
                message += f"\n  ... and {len(lines) - MAX_LISTED} more"
        super().__init__(message)


REQUIRED = dataclasses.MISSING


def table(cls: type | None = None, /, *, repr: bool = True) -> Any:
    """Decorator: a configuration table, a pydantic dataclass that refuses unknown keys and takes
    each value of exactly its annotated type; built in Python too, its problems are a
    ConfigError (``@table(repr=False)`` for an ``Overrides`` table, which keeps its short repr)."""
    from pydantic import ValidationError
    from pydantic.dataclasses import dataclass as pydantic_dataclass

    def make(c: type) -> type:
        c.__annotations__ = {k: _strict(v) for k, v in typing.get_type_hints(c).items()}
        c = pydantic_dataclass(c, config=TABLE, repr=repr)
        validate = c.__init__

        @functools.wraps(validate)
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            try:
                validate(self, *args, **kwargs)
            except ValidationError as exc:
                raise _config_error(c, exc, kwargs) from None
        c.__init__ = __init__
        return c
    return make if cls is None else make(cls)


def _strict(tp: Any) -> Any:
    """``tp`` with every scalar strict: no number from text, no bool as a number (a tuple stays a
    tuple of strict items, read from a TOML array; a sub-table checks its own keys)."""
    from pydantic import Strict

    args = typing.get_args(tp)
    if typing.get_origin(tp) is tuple and args and args[-1] is not Ellipsis:
        return tuple[tuple(_strict(a) for a in args)]
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        return typing.Union[tuple(_strict(a) for a in args)]
    if tp is type(None) or tp is Any or dataclasses.is_dataclass(tp) or typing.get_origin(tp) is Literal:
        return tp          # (a choice is an exact value already)
    return typing.Annotated[tp, Strict()]


def spec(default: Any = REQUIRED, *, lo: float | None = None, hi: float | None = None, lo_open: bool = False,
         hi_open: bool = False, unit: str = "", doc: str = "") -> Any:
    """A key of a table: its default, its range (closed unless ``lo_open``/``hi_open``) and unit,
    and a one-line doc (all three in the JSON Schema)."""
    from pydantic import Field

    bounds = {}
    if lo is not None:
        bounds["gt" if lo_open else "ge"] = lo
    if hi is not None:
        bounds["lt" if hi_open else "le"] = hi
    kw: dict[str, Any] = dict(description=doc or None, json_schema_extra={"unit": unit} if unit else None, **bounds)
    if dataclasses.is_dataclass(default):        # a sub-table
        return Field(default_factory=lambda d=default: dataclasses.replace(d), **kw)
    return Field(... if default is REQUIRED else default, **kw)


class Overrides:
    """Base of a table of optional overrides of a component's defaults: every field defaults
    to None, which means "the component's own default"; the component checks the values."""

    def given(self) -> dict[str, Any]:
        """The fields that are set (not None), as keyword arguments of the component."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if getattr(self, f.name) is not None}

    def __repr__(self) -> str:      # subclasses are declared with @table(repr=False)
        return f"{type(self).__name__}({', '.join(f'{k}={v!r}' for k, v in self.given().items())})"


def construct(path: str, factory: Any, kwargs: dict[str, Any]) -> Any:
    """``factory(**kwargs)``, its ValueError a ConfigError under ``path`` (dotted; "" for none): a
    message that starts with one of the keys ("horizon: must be ...") names that key."""
    try:
        return factory(**kwargs)
    except ConfigError:
        raise
    except ValueError as exc:
        names = {f.name for f in dataclasses.fields(factory)} if dataclasses.is_dataclass(factory) else set(kwargs)
        loc = tuple(path.split(".")) if path else ()
        raise ConfigError([_keyed(loc, str(exc), names)]) from None


def _keyed(loc: tuple, message: str, names: set[str]) -> Problem:
    key, sep, rest = message.partition(":")
    if sep and key in names:
        return Problem(loc + (key,), ":" + rest)
    return Problem(loc, ": " + message)


@functools.lru_cache(maxsize=None)
def _adapter(cls: type) -> Any:
    from pydantic import TypeAdapter
    return TypeAdapter(cls)


def load(cls: type, data: Any) -> Any:
    """The ``@table`` dataclass ``cls`` validated from ``data``, or a ConfigError listing every problem."""
    from pydantic import ValidationError

    try:
        return _adapter(cls).validate_python(data)
    except ValidationError as exc:
        raise _config_error(cls, exc, data) from None


def json_schema(cls: type) -> dict[str, Any]:
    """The JSON Schema of the ``cls`` table (ranges, choices, defaults, units, docs). TOML has no
    null: a key that may be None is one that may be left out, its schema is its value's."""
    from pydantic.json_schema import GenerateJsonSchema

    class TomlSchema(GenerateJsonSchema):
        def nullable_schema(self, schema: Any) -> Any:
            return self.generate_inner(schema["schema"])

        def default_schema(self, schema: Any) -> Any:       # (no "default": null either)
            if "default" in schema and schema["default"] is None:
                return self.generate_inner(schema["schema"])
            return super().default_schema(schema)

    return _adapter(cls).json_schema(schema_generator=TomlSchema)


# -- pydantic's errors as problems -----------------------------------------------------------------
RANGE_ERRORS = ("greater_than", "greater_than_equal", "less_than", "less_than_equal", "finite_number")
UNKNOWN_KEY_ERRORS = ("unexpected_keyword_argument", "extra_forbidden", "invalid_key")


def _config_error(root: type, exc: Any, data: Any) -> ConfigError:
    """The ConfigError of pydantic's ValidationError ``exc`` from validating ``data`` as ``root``."""
    problems: list[Problem] = []
    for err in exc.errors(include_url=False):
        problems += [p for p in _problems(root, err, data) if p not in problems]
    return ConfigError(problems)


def _problems(root: type, err: dict, data: Any) -> list[Problem]:
    """The problems one of pydantic's errors stands for, its key and what is allowed named from
    the field it is about (``root`` the table validated, ``data`` its input)."""
    loc, kind = tuple(err["loc"]), err["type"]
    if kind == "value_error":
        exc = err.get("ctx", {}).get("error")
        if isinstance(exc, ConfigError):              # a nested table's or a __post_init__'s own list
            return [p.under(loc) for p in exc.problems]
        return [_keyed(loc, str(exc) if exc is not None else err["msg"], set(_fields(_table_at(root, loc))))]
    if kind in UNKNOWN_KEY_ERRORS:
        return [Problem(loc, ", ".join(map(str, _fields(_table_at(root, loc[:-1])))), "unknown")]
    found = _field_at(root, loc)
    if found is None:
        return [Problem(loc, f": {err['msg']}")]
    n, name, info = found
    if kind == "missing" and len(loc) == n:
        return [Problem(loc, f": missing value: {describe(name, info)}")]
    value = show(_value_at(data, loc[:n]) if len(loc) > n else err.get("input"))   # an array's item: the array
    if kind in RANGE_ERRORS:
        return [Problem(loc, f" = {value} is out of range: allowed {describe(name, info)}")]
    if kind == "literal_error":
        return [Problem(loc, f" = {value} is not allowed: {describe(name, info)}")]
    if kind == "dataclass_type":
        return [Problem(loc, f" must be a table of keys, got {type(err.get('input')).__name__}")]
    return [Problem(loc[:n], f" = {value} has the wrong type: expected {_expected(info.annotation)}")]


def _value_at(data: Any, loc: tuple) -> Any:
    for part in loc:
        try:
            data = data[part]
        except (KeyError, IndexError, TypeError):
            return None
    return data


def _fields(cls: Any) -> dict[str, Any]:
    return getattr(cls, "__pydantic_fields__", {}) if isinstance(cls, type) else {}


def _table_of(tp: Any) -> Any:
    """The table class a field's annotation holds (``X | None`` -> X), else None."""
    options = [a for a in typing.get_args(tp) if a is not type(None)] if typing.get_args(tp) else [tp]
    tables = [a for a in options if _fields(a)]
    return tables[0] if len(tables) == 1 else None


def _table_at(root: type, loc: tuple) -> Any:
    cls = root
    for part in loc:
        info = _fields(cls).get(part) if isinstance(part, str) else None
        cls = _table_of(info.annotation) if info is not None else None
    return cls


def _field_at(root: type, loc: tuple) -> tuple[int, str, Any] | None:
    """(depth, name, FieldInfo) of the deepest key of ``loc`` that is a field, or None."""
    cls, found = root, None
    for n, part in enumerate(loc, 1):
        info = _fields(cls).get(part) if isinstance(part, str) else None
        if info is None:
            break
        found, cls = (n, part, info), _table_of(info.annotation)
    return found


def describe(name: str, info: Any) -> str:
    """What a field accepts: its choices, or its range and unit ("1.0 <= radius_um <= 50.0 (um)")."""
    choices = _choices(info.annotation)
    if choices:
        return "one of " + ", ".join(repr(c) for c in choices)
    bound = {k: getattr(m, k) for m in info.metadata for k in ("ge", "gt", "le", "lt")   # annotated_types, from spec()
             if getattr(m, k, None) is not None}
    lo = f"{bound['ge']} <= " if "ge" in bound else f"{bound['gt']} < " if "gt" in bound else ""
    hi = f" <= {bound['le']}" if "le" in bound else f" < {bound['lt']}" if "lt" in bound else ""
    extra = info.json_schema_extra if isinstance(info.json_schema_extra, dict) else {}
    text = f"{lo}{name}{hi}" if lo or hi else _expected(info.annotation)
    return text + (f" ({extra['unit']})" if extra.get("unit") else "")


def _choices(tp: Any) -> tuple:
    for a in (tp, *typing.get_args(tp)):
        a = typing.get_args(a)[0] if typing.get_origin(a) is typing.Annotated else a
        if typing.get_origin(a) is Literal:
            return typing.get_args(a)
    return ()


WORDS = {float: "number", int: "integer", bool: "true or false", str: "string"}


def _expected(tp: Any, article: bool = True) -> str:
    """A field's type in words: "a number", "an integer", "2 values (integer, integer)", ..."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is typing.Annotated:
        return _expected(args[0], article)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_expected(a, article) for a in args if a is not type(None))
    if origin is tuple:
        return f"{len(args)} values ({', '.join(_expected(a, False) for a in args)})"
    if origin is Literal:
        return "one of " + ", ".join(repr(c) for c in args)
    word = WORDS.get(tp) or ("table" if dataclasses.is_dataclass(tp) else getattr(tp, "__name__", str(tp)))
    if not article or tp is bool:
        return word
    return ("an " if word[0] in "aeiou" else "a ") + word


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
