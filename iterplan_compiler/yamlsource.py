"""YAML loading that remembers where every node came from.

PyYAML's composer gives each node a start mark; we build plain Python data and,
beside it, a map from document path (a tuple of keys and indices) to
``(line, column)``, so that a schema error deep in the document can be reported
at the exact node a user has to fix.

Hardening (``limits``): the file is read only when it is a regular file of at
most the task size limit; the document may expand to a number of nodes linear
in its size, so an alias bomb (nested anchors that repeat each other) fails
fast instead of filling memory; nesting deeper than ``YAML_MAX_DEPTH`` (and a
recursive alias) is refused; ``.nan`` and ``.inf`` are refused where they
appear. Numbers are read as YAML 1.2 does: ``1e9`` is the number 10^9 (YAML 1.1,
PyYAML's default, reads it as the string "1e9"). libyaml's parser is used when
PyYAML has it, so loading time is linear in the file's size and small.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import yaml

from runtime.safe_files import read_text

from .errors import TaskError
from .limits import YAML_MAX_DEPTH, max_task_bytes, yaml_node_budget

Path = tuple


@dataclass
class Located:
    """Data loaded from a YAML document with the position of every node."""

    data: object
    marks: dict[Path, tuple[int, int]]
    key_marks: dict[Path, tuple[int, int]]
    file: str

    def where(self, path: Path, key: bool = False) -> tuple[int | None, int | None]:
        """Line and column (1-based) of the node at ``path``, or of its nearest ancestor."""
        table = self.key_marks if key else self.marks
        path = tuple(path)
        if key and path in table:
            return table[path]
        while path not in self.marks and path:
            path = path[:-1]
        return self.marks.get(path, (None, None))

    def error(self, message: str, path: Path, key: bool = False) -> TaskError:
        """A TaskError pointing at the node at ``path``."""
        line, col = self.where(path, key)
        return TaskError(message, self.file, line, col, format_path(path))


def format_path(path: Path) -> str:
    """``('regions', 'a', 'cells', 3)`` -> ``regions.a.cells[3]``."""
    out = ""
    for part in path:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "<document>"


class TaskLoader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):
    """PyYAML's safe loader (libyaml's when there is one), reading floats as YAML 1.2 does."""


# YAML 1.2's float, which also takes 1e9 and 6.02E23 (YAML 1.1 needs a dot: 1.0e9).
TaskLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+
                  |[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                  |\.[0-9][0-9_]*(?:[eE][-+]?[0-9]+)?
                  |[-+]?\.(?:inf|Inf|INF)
                  |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."))


_INT_TAG = "tag:yaml.org,2002:int"
_COLLECTION_TAGS = ("tag:yaml.org,2002:map", "tag:yaml.org,2002:seq")


class _Budget:
    """How many more nodes the document may expand to."""

    def __init__(self, nodes: int):
        self.left = nodes
        self.total = nodes


def load_yaml_text(text: str, file: str) -> Located:
    """Parse one YAML document; malformed YAML and duplicate keys are TaskErrors."""
    try:
        node = yaml.compose(text, Loader=TaskLoader)
    except RecursionError:
        raise TaskError(f"the document nests too deeply (at most {YAML_MAX_DEPTH} levels)", file) from None
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        problem = err.problem or "malformed YAML"
        if err.context:
            problem = f"{err.context}: {problem}"
        raise TaskError(f"malformed YAML: {problem}", file,
                        mark.line + 1 if mark else None, mark.column + 1 if mark else None) from None
    except yaml.YAMLError as err:
        raise TaskError(f"malformed YAML: {err}", file) from None
    if node is None:
        raise TaskError("the file is empty: expected a task mapping", file, 1, 1)
    marks: dict[Path, tuple[int, int]] = {}
    key_marks: dict[Path, tuple[int, int]] = {}
    constructor = yaml.SafeLoader("")
    budget = _Budget(yaml_node_budget(len(text)))
    data = _build(node, (), marks, key_marks, constructor, file, budget)
    return Located(data, marks, key_marks, file)


def load_yaml_file(path: str) -> Located:
    """Read and parse a YAML file; an unreadable, irregular or oversized file is a TaskError."""
    text = read_text(path, max_task_bytes(), "file", "ITERPLAN_MAX_TASK_BYTES", TaskError)
    return load_yaml_text(text, str(path))


def _build(node, path, marks, key_marks, constructor, file, budget: _Budget):
    where = (node.start_mark.line + 1, node.start_mark.column + 1)
    budget.left -= 1
    if budget.left < 0:
        raise TaskError(f"the document expands to more than {budget.total} nodes (aliases repeating "
                        "aliases, an 'alias bomb'?): expected a task without nested aliases", file, *where)
    if len(path) > YAML_MAX_DEPTH:
        raise TaskError(f"the document nests more than {YAML_MAX_DEPTH} levels deep (or an alias "
                        "contains itself)", file, *where)
    marks[path] = where
    if not isinstance(node, yaml.ScalarNode) and node.tag not in _COLLECTION_TAGS:
        raise TaskError(f"malformed YAML: the tag {node.tag} is not allowed in a task", file, *where)
    if isinstance(node, yaml.MappingNode):
        out = {}
        for key_node, value_node in node.value:
            if not isinstance(key_node, yaml.ScalarNode):
                raise TaskError("mapping keys must be plain names", file,
                                key_node.start_mark.line + 1, key_node.start_mark.column + 1)
            key = _scalar(key_node, constructor, file, (key_node.start_mark.line + 1,
                                                        key_node.start_mark.column + 1))
            if not isinstance(key, str):  # every key of the task format is a name
                raise TaskError(f"expected a name as the key, got {key!r}", file, key_node.start_mark.line + 1,
                                key_node.start_mark.column + 1, format_path(path))
            if key in out:
                raise TaskError(f"duplicate key '{key}'", file, key_node.start_mark.line + 1,
                                key_node.start_mark.column + 1, format_path(path + (key,)))
            key_marks[path + (key,)] = (key_node.start_mark.line + 1, key_node.start_mark.column + 1)
            out[key] = _build(value_node, path + (key,), marks, key_marks, constructor, file, budget)
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_build(child, path + (i,), marks, key_marks, constructor, file, budget)
                for i, child in enumerate(node.value)]
    value = _scalar(node, constructor, file, where)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise TaskError(f"expected a finite number, got {node.value}", file, *where, format_path(path))
        if value.is_integer() and abs(value) < 2**63:
            # 1e9 and 7.0 are whole numbers: an integer field (rows, a seed) takes them, and a
            # number field takes the int as well, so the plan holds one type whichever was written.
            return int(value)
    return value


def _scalar(node, constructor, file: str, where: tuple[int, int]):
    """The value of a scalar node; a tag PyYAML's safe constructor refuses is a TaskError."""
    v = node.value
    if node.tag == _INT_TAG and v.isascii() and v.isdigit() and (v[0] != "0" or v == "0"):
        return int(v)  # the common case, decimal, without PyYAML's slower constructor
    try:
        return constructor.construct_object(node)
    except yaml.YAMLError as err:
        problem = getattr(err, "problem", None) or str(err)
        raise TaskError(f"malformed YAML: {problem}", file, *where) from None
    except Exception:  # noqa: BLE001 - a constructor may fail any way on a crafted scalar
        raise TaskError(f"malformed YAML: {node.value!r} is not a valid {node.tag.rsplit(':', 1)[-1]}",
                        file, *where) from None
