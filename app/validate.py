"""Type checks of configuration dataclasses, read from their own field annotations and done by msgspec.

    @dataclass(frozen=True)
    class GloveConfig:
        rate_hz: float = 100.0
        def __post_init__(self) -> None:
            check_fields(self, GloveError)     # then the range checks of the fields

`check_fields` refuses a value that does not fit its field's annotation, naming the field, the
type that would have worked and the default, e.g. `rate_hz: expected a finite number, e.g. 100.0;
got True (bool)`. The rules: a bool is not a number; an int is fine for a float (stored as a
float); every float must be finite; a `str` must not be empty (unless the field is listed in
`may_be_empty`); a `Path` also takes a non-empty string (stored as a Path); `tuple[X, ...]` takes
a list or tuple of X (stored as a tuple); `X | None` takes None; `X | Y` takes what X takes, else
what Y takes; `Literal[...]` takes one of its values; a dataclass field takes an instance of that
class. msgspec converts and refuses (`msgspec.convert` with the annotation made strict: floats within
the finite range, strings of length >= 1); `_describe` says the same rule in words. Range checks stay
with each config.
"""

from __future__ import annotations

import dataclasses
import functools
import sys
import types
import typing
from pathlib import Path
from typing import Annotated, Any

import msgspec

from app.errors import ConfigError, HandmapError

_FINITE = Annotated[float, msgspec.Meta(ge=-sys.float_info.max, le=sys.float_info.max)]  # refuses NaN and inf
_NON_EMPTY = Annotated[str, msgspec.Meta(min_length=1)]


def _is_union(hint: Any) -> bool:
    return typing.get_origin(hint) in (typing.Union, types.UnionType)


@functools.cache
def _strict(hint: Any, may_be_empty: bool) -> Any:
    """The annotation as msgspec checks it: finite floats, non-empty strings (unless may_be_empty)."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if _is_union(hint):
        return functools.reduce(lambda a, b: a | b, (_strict(a, may_be_empty) for a in args))
    if origin is tuple:
        return tuple[tuple(_strict(a, False) if a is not Ellipsis else a for a in args)]  # type: ignore[misc]
    return {float: _FINITE, str: str if may_be_empty else _NON_EMPTY}.get(hint, hint)


def _name(hint: Any) -> str:
    return {float: "numbers", int: "integers", str: "strings", bool: "bools"}.get(hint, str(hint))


def _describe(hint: Any, may_be_empty: bool) -> str:
    """What a value of the annotation is, in words: 'a finite number or None', 'a list of numbers', ..."""
    args = typing.get_args(hint)
    if _is_union(hint):
        return " or ".join(_describe(a, may_be_empty) if a is not type(None) else "None" for a in args)
    if typing.get_origin(hint) is typing.Literal:
        return f"one of {', '.join(map(str, args))}"
    if typing.get_origin(hint) is tuple:
        return f"a list of {_name(args[0])} ({_describe(args[0], False)} each)"
    words = {float: "a finite number", int: "an integer", bool: "true or false", Path: "a file path"}
    if hint is str:
        return "a string" if may_be_empty else "a non-empty string"
    return words.get(hint) or f"a {hint.__name__}"


def _path(kind: type, value: Any) -> Any:  # msgspec's hook for the one type it does not know
    if kind is Path and isinstance(value, Path | str) and str(value):
        return Path(value)
    raise ValueError("expected a file path")


def _convert(value: Any, hint: Any, may_be_empty: bool) -> Any:
    """value as the annotation's type (int -> float, str -> Path, list -> tuple); raises msgspec.ValidationError."""
    options = typing.get_args(hint) if _is_union(hint) else (hint,)
    classes = tuple(a for a in options if isinstance(a, type) and dataclasses.is_dataclass(a))
    if classes:  # a nested config: an instance, built (and checked) by its own class, never a dict
        if isinstance(value, classes) or (value is None and type(None) in options):
            return value
        raise msgspec.ValidationError(f"expected {classes[0]}")
    return msgspec.convert(_plain(value), _strict(hint, may_be_empty), dec_hook=_path)


def _plain(value: Any) -> Any:
    """value with float subclasses (numpy.float64: msgspec refuses them) as floats, in lists and tuples too."""
    if isinstance(value, float):
        return float(value)
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


_HINTS: dict[type, dict[str, Any]] = {}  # class -> its resolved field annotations


def _hints(cls: type) -> dict[str, Any]:
    if cls not in _HINTS:
        _HINTS[cls] = typing.get_type_hints(cls)
    return _HINTS[cls]


def _short(value: Any) -> str:
    text = repr(value)
    text = text if len(text) <= 60 else text[:57] + "..."
    return f"{text} ({type(value).__name__})"


def _example(default: int | float | str | Path) -> str:
    return repr(str(default)) if isinstance(default, Path) else repr(default)


def check_fields(config: Any, error: type[HandmapError] = ConfigError, may_be_empty: tuple[str, ...] = ()) -> None:
    """Check every field of the dataclass instance `config` against its annotation (module docstring).

    Stores the converted values (frozen dataclasses too); raises `error` naming the first bad field.
    """
    hints = _hints(type(config))
    for f in dataclasses.fields(config):
        value, empty = getattr(config, f.name), f.name in may_be_empty
        try:
            converted = _convert(value, hints[f.name], empty)
        except msgspec.ValidationError:
            example = f", e.g. {_example(f.default)}" if isinstance(f.default, int | float | str | Path) else ""
            expected = _describe(hints[f.name], empty)
            raise error(f"{f.name}: expected {expected}{example}; got {_short(value)}") from None
        if converted is not value:
            object.__setattr__(config, f.name, converted)
