"""TOML tables checked against schemas declared once as msgspec Structs, with errors in handmap's words.

    class FingerTable(msgspec.Struct, forbid_unknown_fields=True):
        name: str
        lengths_mm: Annotated[tuple[float, float, float], msgspec.Meta(description="a list of 3 numbers")]

    finger = decode_table(data, FingerTable, fail)     # fail(key, why) -> the parser's own error, raised

msgspec converts (strictly: a bool is not a number, an int is fine for a float, a list becomes a
tuple; an unknown key of the top table is met first, as the likeliest cause of what else is
wrong); `decode_table` turns its msgspec.ValidationError into `fail(key, why)`. The key is the path
in the file, `finger[0].lengths_mm`, with an array's table named by its `name` (`finger.index`);
why is one of
- `unknown key; valid keys: a, b, c` (the table's fields),
- `missing`,
- `expected 3 numbers, got 2` (an array of the wrong length; one without numbers says its description),
- `expected <description>, got <the value as TOML reads>` (`the integer 3`, `the string 'x'`), said
  at the nearest key whose field has a `Meta(description=...)`; a key of a Literal, a string, a number,
  an integer, a bool or a table describes itself, an item of an array without a description is said
  by its array (`base_rpy_deg: expected a list of 3 numbers`).
Checks between fields, ranges the errors of which say more, and references to other files stay
with each parser.
"""

from __future__ import annotations

import re
import sys
import types
import typing
from collections.abc import Callable
from typing import Annotated, Any, TypeVar

import msgspec

T = TypeVar("T")
# a number that is neither infinite nor NaN (TOML has inf and nan); msgspec's bounds refuse both
Finite = Annotated[float, msgspec.Meta(ge=-sys.float_info.max, le=sys.float_info.max, description="a finite number")]
_WORDS = {str: "a string", float: "a number", int: "an integer", bool: "true or false"}  # undescribed fields
_AT = re.compile(r"\.([^.\[]+)|\[(\d+|\.\.\.)\]")  # `$.finger[0].lengths_mm[1]`, `$.joints[...]` chunks


def kind(value: Any, key: str = "") -> str:
    """How a TOML value reads, for errors: `the integer 3`, `the string 'x'`, `one [finger] table`."""
    if isinstance(value, dict):
        return f"one [{key.rsplit('.', 1)[-1]}] table" if key else "a table"
    kinds = {bool: "the boolean", int: "the integer", float: "the number", str: "the string", list: "the array"}
    text = repr(value)
    return f"{kinds.get(type(value), type(value).__name__)} {text if len(text) <= 40 else text[:37] + '...'}"


def _parts(hint: Any) -> tuple[Any, str | None]:
    """(the type without Annotated, its Meta description or None)."""
    if typing.get_origin(hint) is typing.Annotated:
        base, *extras = typing.get_args(hint)
        described = [m.description for m in extras if isinstance(m, msgspec.Meta) and m.description]
        return base, (described[-1] if described else None)  # the outermost: the most specific
    return hint, None


def _member(hint: Any, value: Any) -> Any:
    """The member of a union that a value of this shape goes to (a table: the Struct or dict)."""
    if typing.get_origin(hint) not in (typing.Union, types.UnionType):
        return hint
    args = typing.get_args(hint)
    tables = [a for a in args if _is_table(_parts(a)[0])]
    return tables[0] if isinstance(value, dict) and tables else args[0]


def _bare(hint: Any, value: Any) -> Any:
    """The type a value of this shape is checked as: without Annotated, the union's member for it."""
    return _parts(_member(_parts(hint)[0], value))[0]


def _is_table(hint: Any) -> bool:
    return (isinstance(hint, type) and issubclass(hint, msgspec.Struct)) or typing.get_origin(hint) is dict


def _child(hint: Any, chunk: str | int) -> Any:
    """The annotation of field / item / entry `chunk` of a value annotated `hint` (no Annotated, no union)."""
    if isinstance(hint, type) and issubclass(hint, msgspec.Struct):
        return typing.get_type_hints(hint, include_extras=True)[str(chunk)]
    args = typing.get_args(hint)
    if typing.get_origin(hint) is dict:
        return args[1]
    if typing.get_origin(hint) is tuple and args[-1:] != (Ellipsis,):
        return args[int(chunk)]
    return args[0]


def _failing_entry(table: dict[str, Any], hint: Any) -> str:
    """The first key of a table whose entry does not convert to `hint` (msgspec says `[...]`, not which)."""
    for key, value in table.items():
        try:
            msgspec.convert(value, hint)
        except msgspec.ValidationError:
            return key
    raise AssertionError("no entry fails")  # msgspec refused one of them


def _name(chunk: str | int, value: Any, key: str) -> str:
    if isinstance(chunk, str):
        return f"{key}.{chunk}" if key else chunk
    named = isinstance(value, dict) and isinstance(value.get("name"), str)
    return f"{key}.{value['name']}" if named else f"{key}[{chunk}]"


def decode_table(
    data: Any,
    schema: type[T],
    fail: Callable[[str, str], Exception],
    shown: Callable[[Any, str], str] = kind,
    valid: str = "valid keys",
) -> T:
    """`data` (a parsed TOML table) as `schema`; raises fail(key, why) (module docstring). The words a file
    format has always used: shown(value, key), how a refused value reads (default `kind`; `repr` for
    Python's own); `valid`, what precedes the valid keys of an unknown one."""
    if isinstance(data, dict) and issubclass(schema, msgspec.Struct):  # a misspelt key first: it explains the rest
        data = dict(sorted(data.items(), key=lambda item: item[0] in schema.__struct_fields__))
    try:
        return msgspec.convert(data, schema)
    except msgspec.ValidationError as e:
        what, _, at = str(e).partition(" - at `$")
        raise _explain(what, at.rstrip("`"), data, schema, fail, (shown, valid)) from None


def _explain(
    what: str,
    at: str,
    data: Any,
    schema: Any,
    fail: Callable[[str, str], Exception],
    words: tuple[Callable[[Any, str], str], str],
) -> Exception:
    """The parser's error for msgspec's message `what` at the path `at` (`.finger[0].lengths_mm`)."""
    shown, valid = words
    value, hint, key, field = data, schema, "", ""
    described: tuple[str, str, Any] | None = None  # (key, description, value) of the nearest described field
    for field, index in _AT.findall(at):
        base = _bare(hint, value)
        chunk: str | int = field or (_failing_entry(value, _child(base, "")) if index == "..." else int(index))
        key, value, hint = _name(chunk, value[chunk], key), value[chunk], _child(base, chunk)
        description = _parts(hint)[1] or _parts(_member(_parts(hint)[0], value))[1]
        if description:
            described = (key, description, value)
    unknown = re.fullmatch(r"Object contains unknown field `(.*)`", what)
    if unknown:
        fields = _bare(hint, value).__struct_fields__
        return fail(_name(unknown[1], None, key), f"unknown key; {valid}: {', '.join(sorted(fields))}")
    missing = re.fullmatch(r"Object missing required field `(.*)`", what)
    if missing:
        return fail(_name(missing[1], None, key), "missing")
    length = re.fullmatch(r"Expected `array` of length (\d+), got (\d+)", what)
    if length and (_numbers(hint) or described is None):
        return fail(key, f"expected {length[1]} {'numbers' if _numbers(hint) else 'values'}, got {length[2]}")
    own = _own_words(_bare(hint, value))
    if own and (described is None or (field and described[0] != key)):  # a key says its type; an item, its array
        described = (key, own, value)
    if described is None:
        return fail(key or "the file", what[0].lower() + what[1:].replace("`", ""))
    key, description, value = described
    return fail(key or "the file", f"expected {description}, got {shown(value, key)}")


def _own_words(base: Any) -> str | None:
    """What a Literal, a string, a number, an integer, a bool or a table is, in words (else None)."""
    if typing.get_origin(base) is typing.Literal:
        return f"one of {', '.join(map(str, typing.get_args(base)))}"
    return _WORDS.get(base) or ("a table" if _is_table(base) else None)


def _numbers(hint: Any) -> bool:
    args = typing.get_args(_parts(hint)[0])
    return bool(args) and all(_parts(a)[0] is float for a in args if a is not Ellipsis)
