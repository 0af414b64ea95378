"""Type checks of configuration dataclasses, read from their own field annotations.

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
class. Range checks stay with each config.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from pathlib import Path
from typing import Any

from app.errors import ConfigError, HandmapError


class _Refused(Exception):
    """Internal: a value does not fit; args[0] says what would have worked."""


_HINTS: dict[type, dict[str, Any]] = {}  # class -> its resolved field annotations


def _hints(cls: type) -> dict[str, Any]:
    if cls not in _HINTS:
        _HINTS[cls] = typing.get_type_hints(cls)
    return _HINTS[cls]


def _short(value: Any) -> str:
    text = repr(value)
    text = text if len(text) <= 60 else text[:57] + "..."
    return f"{text} ({type(value).__name__})"


def _conform(value: Any, hint: Any, may_be_empty: bool) -> Any:
    """value converted to the annotation `hint` (int -> float, str -> Path, list -> tuple); raises _Refused."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        refused = []
        for inner in (a for a in args if a is not type(None)):
            try:
                return _conform(value, inner, may_be_empty)
            except _Refused as e:
                refused.append(e.args[0])
        raise _Refused(" or ".join(refused + ["None"] * (type(None) in args))) from None
    if origin is typing.Literal:
        if isinstance(value, str) and value in args:
            return value
        raise _Refused(f"one of {', '.join(map(str, args))}")
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise _Refused(f"a list of {_name(args[0])}")
        items = args[:1] * len(value) if args[-1:] == (Ellipsis,) else args
        if len(items) != len(value):
            raise _Refused(f"a list of {len(items)} values")
        try:
            return tuple(_conform(v, h, False) for v, h in zip(value, items, strict=True))
        except _Refused as e:
            raise _Refused(f"a list of {_name(args[0])} ({e.args[0]} each)") from None
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise _Refused("a finite number")
        try:
            number = float(value)
        except OverflowError:
            raise _Refused("a finite number") from None
        if not math.isfinite(number):
            raise _Refused("a finite number")
        return number
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise _Refused("an integer")
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise _Refused("true or false")
        return value
    if hint is str:
        if not isinstance(value, str) or not (value or may_be_empty):
            raise _Refused("a string" if may_be_empty else "a non-empty string")
        return value
    if hint is Path:
        if isinstance(value, Path):
            return value
        if not isinstance(value, str) or not value:
            raise _Refused("a file path")
        return Path(value)
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        if not isinstance(value, hint):
            raise _Refused(f"a {hint.__name__}")
        return value
    raise TypeError(f"check_fields: no rule for the annotation {hint!r}")  # a programming error, not input


def _example(default: int | float | str | Path) -> str:
    return repr(str(default)) if isinstance(default, Path) else repr(default)


def _name(hint: Any) -> str:
    return {float: "numbers", int: "integers", str: "strings", bool: "bools"}.get(hint, str(hint))


def check_fields(config: Any, error: type[HandmapError] = ConfigError, may_be_empty: tuple[str, ...] = ()) -> None:
    """Check every field of the dataclass instance `config` against its annotation (module docstring).

    Stores the converted values (frozen dataclasses too); raises `error` naming the first bad field.
    """
    hints = _hints(type(config))
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        try:
            converted = _conform(value, hints[f.name], f.name in may_be_empty)
        except _Refused as e:
            example = f", e.g. {_example(f.default)}" if isinstance(f.default, int | float | str | Path) else ""
            raise error(f"{f.name}: expected {e.args[0]}{example}; got {_short(value)}") from None
        if converted is not value:
            object.__setattr__(config, f.name, converted)
