"""Reading checked JSON: every value with the file and key path it was found at.

``Node`` wraps one parsed JSON value; its methods check the type (``expect``,
``enum``) and the keys of a mapping (``obj``: these required, those optional,
nothing else) and raise the reader's error class (an ``InputError``: exit code
2) naming the file and the dotted key path, ``vehicle.speed`` or
``regions.a.cells[3]``. ``runtime.plan`` reads ``NAME.plan.json`` with it.
"""

from __future__ import annotations

import math
from enum import StrEnum
from typing import Any

from .errors import InputError

Cell = tuple[int, int]
LatLon = tuple[float, float]


def read_json_file(path, what: str, error: type[InputError] = InputError, limit: int = 256 * 1024 * 1024):
    """The JSON document in ``path``: a regular file of at most ``limit`` bytes, strict JSON (no NaN or
    Infinity), nesting Python can parse; any problem is ``error`` naming the file (and line)."""
    import json

    from .safe_files import read_text

    text = read_text(path, limit, what, "", error)
    try:
        return json.loads(text, parse_constant=_no_constant)
    except json.JSONDecodeError as err:
        raise error(f"malformed JSON: {err.msg}", file=str(path), line=err.lineno, column=err.colno) from None
    except (ValueError, RecursionError) as err:
        raise error(f"malformed JSON: {err}", file=str(path)) from None


def _no_constant(name: str):
    raise ValueError(f"{name} is not a JSON number")


def where_of(path: tuple) -> str:
    """``('regions', 'a', 'cells', 3)`` -> ``regions.a.cells[3]``."""
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else ("." if out else "") + str(part)
    return out


_KIND_WORDS = {dict: "a mapping", list: "a list", str: "a string", int: "an integer", float: "a number",
               bool: "true or false"}


def show(value) -> str:
    """A value as an error message shows it: a mapping, a list, null, or its repr."""
    if isinstance(value, (dict, list)) or value is None:
        return {dict: "a mapping", list: "a list"}.get(type(value), "null")
    return repr(value)


class Node:
    """One JSON value and where it is: every error names the file and the key path."""

    def __init__(self, file: str, value, path: tuple = (), error: type[InputError] = InputError):
        self.file, self.value, self.path, self.error = file, value, path, error

    def fail(self, message: str, path: tuple | None = None) -> InputError:
        """An error (of this reader's ``error`` class) at ``path`` (default: this node)."""
        where = where_of(self.path if path is None else path)
        return self.error(message, file=self.file, path=where or None)

    def child(self, key, value) -> Node:
        """The node of ``value``, found at ``key`` below this one."""
        return Node(self.file, value, self.path + (key,), self.error)

    def expect(self, kind: type) -> Any:
        """This value, checked to be of ``kind`` (float accepts integers; bool is never a number)."""
        v = self.value
        ok = isinstance(v, kind) and not (kind in (int, float) and isinstance(v, bool))
        if kind is float:
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
        if not ok:
            raise self.fail(f"expected {_KIND_WORDS[kind]}, got {show(v)}")
        return v

    def enum(self, cls: type[StrEnum]):
        """This value as a member of ``cls``."""
        v = self.expect(str)
        try:
            return cls(v)
        except ValueError:
            raise self.fail(f"expected one of {', '.join(m.value for m in cls)}, got {v!r}") from None

    def items(self) -> list[Node]:
        """The elements of a list."""
        return [self.child(i, v) for i, v in enumerate(self.expect(list))]

    def entries(self) -> list[tuple[str, Node]]:
        """The (key, value) pairs of a mapping."""
        return [(k, self.child(k, v)) for k, v in self.expect(dict).items()]

    def obj(self, required: tuple[str, ...], optional: tuple[str, ...] = ()) -> Obj:
        """This value as a mapping with exactly these keys (the optional ones may be absent)."""
        d = self.expect(dict)
        for k in required:
            if k not in d:
                raise self.fail(f"missing key '{k}'")
        for k in d:
            if k not in required and k not in optional:
                allowed = ", ".join(required + optional)
                raise self.fail(f"unknown key '{k}' (expected one of: {allowed})", self.path + (k,))
        return Obj(self.file, d, self.path, self.error)


class Obj(Node):
    """A checked mapping: typed access to its keys."""

    def at(self, key: str) -> Node:
        """The node of ``key`` (which must be present)."""
        return self.child(key, self.value[key])

    def has(self, key: str) -> bool:
        """True when ``key`` is present."""
        return key in self.value

    def get(self, key: str, kind: type, default=None):
        """The value of ``key`` checked to be of ``kind``, or ``default`` when absent."""
        return self.at(key).expect(kind) if key in self.value else default

    def opt(self, key: str, read):
        """``read(node)`` of ``key``, or None when absent."""
        return read(self.at(key)) if key in self.value else None


def read_pair(node: Node, kind: type) -> tuple:
    """A pair [a, b] of integers (``int``) or numbers (``float``)."""
    items = node.items()
    if len(items) != 2:
        raise node.fail(f"expected a pair of two {'integers' if kind is int else 'numbers'}, got {len(items)} items")
    return tuple(i.expect(kind) for i in items)


def read_cells(node: Node) -> tuple[Cell, ...]:
    """A list of [row, col] cells."""
    return tuple(read_pair(i, int) for i in node.items())


def read_ring(node: Node) -> tuple[LatLon, ...]:
    """A list of [lat, lon] points."""
    return tuple(read_pair(i, float) for i in node.items())


def read_strings(node: Node) -> tuple[str, ...]:
    """A list of strings."""
    return tuple(i.expect(str) for i in node.items())


def drop_none(d: dict) -> dict:
    """``d`` without its None values (absent keys stay absent in JSON)."""
    return {k: v for k, v in d.items() if v is not None}


def cells_json(cells) -> list:
    """Pairs as JSON lists."""
    return [list(c) for c in cells]
