"""YAML loading that remembers where every node came from.

PyYAML's composer gives each node a start mark; we build plain Python data and,
beside it, a map from document path (a tuple of keys and indices) to
``(line, column)``, so that a schema error deep in the document can be reported
at the exact node a user has to fix.
"""

from __future__ import annotations

from dataclasses import dataclass

import yaml

from .errors import TaskError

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


def load_yaml_text(text: str, file: str) -> Located:
    """Parse one YAML document; malformed YAML and duplicate keys are TaskErrors."""
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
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
    data = _build(node, (), marks, key_marks, constructor, file)
    return Located(data, marks, key_marks, file)


def load_yaml_file(path: str) -> Located:
    """Read and parse a YAML file; an unreadable file is a TaskError."""
    try:
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
    except OSError as err:
        raise TaskError(f"cannot read the file: {err.strerror}", str(path)) from None
    except UnicodeDecodeError:
        raise TaskError("the file is not UTF-8 text", str(path)) from None
    return load_yaml_text(text, str(path))


def _build(node, path, marks, key_marks, constructor, file):
    marks[path] = (node.start_mark.line + 1, node.start_mark.column + 1)
    if isinstance(node, yaml.MappingNode):
        out = {}
        for key_node, value_node in node.value:
            if not isinstance(key_node, yaml.ScalarNode):
                raise TaskError("mapping keys must be plain names", file,
                                key_node.start_mark.line + 1, key_node.start_mark.column + 1)
            key = constructor.construct_object(key_node)
            if key in out:
                raise TaskError(f"duplicate key '{key}'", file, key_node.start_mark.line + 1,
                                key_node.start_mark.column + 1, format_path(path + (key,)))
            key_marks[path + (key,)] = (key_node.start_mark.line + 1, key_node.start_mark.column + 1)
            out[key] = _build(value_node, path + (key,), marks, key_marks, constructor, file)
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_build(child, path + (i,), marks, key_marks, constructor, file)
                for i, child in enumerate(node.value)]
    return constructor.construct_object(node)
