"""Schema messages: JSON Schema validation errors as the one message a user can act on.

``check_schema`` validates a document (or a part of it) against a schema and
raises a located ``TaskError`` for the deepest, most specific problem, worded
as what was expected (``missing key 'speed'``, ``expected a number > 0, got
-3``) rather than as jsonschema's own message.
"""

from __future__ import annotations

import json
from importlib import resources
from typing import TYPE_CHECKING

from .cache import DiskCache, digest
from .errors import TaskError
from .yamlsource import Located

if TYPE_CHECKING:
    import jsonschema


def task_schema() -> dict:
    """The JSON Schema of the task format, as shipped in the package."""
    text = (resources.files("iterplan_compiler") / "schema" / "task.schema.json").read_text("utf-8")
    return json.loads(text)


# Documents found valid before, by the SHA-256 of schema and document: a hit skips jsonschema
# (and its import, a fifth of a short command's time). Only verdicts of "valid" are kept.
_VALID = DiskCache("schema-valid", limit=1024)


def check_schema(src: Located, schema: dict, instance, prefix: tuple) -> None:
    """Validate ``instance`` (found at ``prefix`` in the document) against ``schema``; raise the
    located TaskError of its most specific problem."""
    if prefix == () and schema.get("title") == "iterplan task":
        instance = compact_bulk_lists(instance)
    try:
        key = digest(json.dumps(schema, sort_keys=True), json.dumps(instance, sort_keys=True, default=repr))
    except (TypeError, ValueError, RecursionError):
        key = None
    if key is not None and _VALID.get(key) is not None:
        return
    import jsonschema

    errors = list(jsonschema.Draft202012Validator(schema).iter_errors(instance))
    if not errors:
        if key is not None:
            _VALID.put(key, b"")
        return
    err = min(errors, key=_error_rank)
    raise _schema_error(src, err, prefix)


# Where a task holds long lists of cells or points: jsonschema costs tens of microseconds an item,
# so a list whose every item is well formed is checked here in one pass and shown to jsonschema as
# its first item only (these lists have no length bounds in the schema).
_CELL_LISTS = (("regions", "*", "cells"), ("sensors", "*", "scenario", "cells"), ("iterator", "order"))
_POINT_LISTS = (("regions", "*", "polygon"),)
_BULK = 64
MAX_INDEX = 10**8


def compact_bulk_lists(doc):
    """``doc`` with each long, well-formed list of cells or points cut to its first item."""
    if not isinstance(doc, dict):
        return doc
    doc = dict(doc)
    for pattern in _CELL_LISTS:
        _compact(doc, pattern, _is_cell)
    for pattern in _POINT_LISTS:
        _compact(doc, pattern, _is_point)
    return doc


def _compact(node: dict, pattern: tuple, ok) -> None:
    head, rest = pattern[0], pattern[1:]
    keys = list(node) if head == "*" else [head]
    for key in keys:
        value = node.get(key)
        if not rest:
            if isinstance(value, list) and len(value) > _BULK and all(ok(v) for v in value):
                node[key] = value[:1]
        elif isinstance(value, dict):
            node[key] = dict(value)
            _compact(node[key], rest, ok)


def _is_cell(v) -> bool:
    return (type(v) is list and len(v) == 2 and type(v[0]) is int and type(v[1]) is int
            and 0 <= v[0] <= MAX_INDEX and 0 <= v[1] <= MAX_INDEX)


def _is_point(v) -> bool:
    return (type(v) is list and len(v) == 2 and type(v[0]) in (int, float) and type(v[1]) in (int, float)
            and -90 <= v[0] <= 90 and -180 <= v[1] <= 180)


def _error_rank(err: jsonschema.ValidationError):
    # Report the deepest, most specific problem first: that is the node to fix.
    return (-len(err.absolute_path), err.validator in ("oneOf", "anyOf"), str(err.absolute_path))


def _schema_error(src: Located, err: jsonschema.ValidationError, prefix: tuple) -> TaskError:
    path = prefix + tuple(err.absolute_path)
    v, value = err.validator, err.instance
    if v == "required":
        missing = [k for k in err.validator_value if k not in value]
        return src.error(f"missing key '{missing[0]}'", path)
    if v == "additionalProperties" and err.validator_value is False:
        allowed = sorted((err.schema.get("properties") or {}).keys())
        extra = sorted(set(value) - set(allowed), key=str)
        hint = f" (expected one of: {', '.join(allowed)})" if allowed else ""
        return src.error(f"unknown key '{extra[0]}'{hint}", path + (extra[0],), key=True)
    if v == "type":
        want = err.validator_value
        want = " or ".join(want) if isinstance(want, list) else want
        return src.error(f"expected {_article(want)}, got {_show(value)}", path)
    if v == "enum":
        opts = ", ".join(str(o) for o in err.validator_value)
        return src.error(f"expected one of {opts}, got {_show(value)}", path)
    if v == "const":
        return src.error(f"expected {_show(err.validator_value)}, got {_show(value)}", path)
    if v in ("minimum", "exclusiveMinimum", "maximum", "exclusiveMaximum"):
        rel = {"minimum": ">=", "exclusiveMinimum": ">", "maximum": "<=", "exclusiveMaximum": "<"}[v]
        return src.error(f"expected a number {rel} {err.validator_value}, got {_show(value)}", path)
    if v in ("minItems", "maxItems"):
        n = err.validator_value
        rel = "at least" if v == "minItems" else "at most"
        return src.error(f"expected {rel} {n} item{'s' if n != 1 else ''}, got {len(value)}", path)
    if v in ("minProperties", "maxProperties"):
        keys = ", ".join(sorted((err.schema.get("properties") or {}).keys()))
        return src.error(f"expected exactly one of: {keys}", path)
    if v == "pattern":
        return src.error(f"{_show(value)} does not match the expected form {err.validator_value}", path)
    if v == "uniqueItems":
        return src.error("expected items without repetition", path)
    if v == "oneOf" and isinstance(value, dict) and "workspace" in path[-1:]:
        return src.error("expected exactly one of 'grid' or 'geojson'", path)
    if v == "oneOf":
        return src.error(f"{_show(value)} is not a valid value here"
                         f"{': ' + err.schema['description'] if 'description' in err.schema else ''}", path)
    return src.error(err.message, path)


def _article(word: str) -> str:
    names = {"object": "a mapping", "array": "a list", "string": "a string", "integer": "an integer",
             "number": "a number", "boolean": "true or false", "null": "nothing"}
    return names.get(word, word)


def _show(value) -> str:
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return "a list"
    if value is None:
        return "nothing"
    return repr(value)
