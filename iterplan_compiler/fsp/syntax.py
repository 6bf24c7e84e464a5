"""The FSP syntax tree the front end works on: ``Tree`` and ``Token``, the part of lark's API that
the elaboration uses (``data``, ``children``, ``meta.line``/``column``, ``scan_values``; a token is
a ``str`` with ``type``, ``line`` and ``column``).

The parser (``parser.py``) turns lark's tree into this one once, right after parsing, so that a
spec whose tree comes from the disk cache (``trees.py``) is elaborated without importing lark at
all: lark is most of the front end's import time and only a parse needs it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

__all__ = ["Meta", "Tree", "Token", "from_lark"]


class Meta:
    """Where a tree starts in the text (1-based line and column); ``empty`` when unknown."""

    __slots__ = ("line", "column")

    def __init__(self, line: int | None = None, column: int | None = None):
        self.line = line
        self.column = column

    @property
    def empty(self) -> bool:
        """True when the position is unknown (a tree built by the elaboration, not parsed)."""
        return self.line is None

    def __reduce__(self):
        return Meta, (self.line, self.column)


_NOWHERE = Meta()


class Tree:
    """A rule's node: its rule name ``data`` and its ``children`` (trees and tokens)."""

    __slots__ = ("data", "children", "meta")

    def __init__(self, data: str, children: list, meta: Meta | None = None):
        self.data = data
        self.children = children
        self.meta = _NOWHERE if meta is None else meta

    def __reduce__(self):
        return Tree, (self.data, self.children, self.meta)

    def __eq__(self, other) -> bool:
        return isinstance(other, Tree) and self.data == other.data and self.children == other.children

    def __hash__(self) -> int:
        return hash((self.data, tuple(self.children)))

    def __repr__(self) -> str:
        return f"Tree({self.data!r}, {self.children!r})"

    def iter_subtrees(self) -> Iterator[Tree]:
        """This tree and every tree below it (each once, parents before children)."""
        stack = [self]
        while stack:
            node = stack.pop()
            yield node
            stack.extend(c for c in reversed(node.children) if isinstance(c, Tree))

    def scan_values(self, pred: Callable[[object], bool]) -> Iterator:
        """Every leaf (a child that is not a tree) below this tree for which ``pred`` holds."""
        for node in self.iter_subtrees():
            for c in node.children:
                if not isinstance(c, Tree) and pred(c):
                    yield c


class Token(str):
    """A terminal: its text, with the terminal's ``type`` and where it starts."""

    def __new__(cls, type_: str, value: str, line: int | None = None, column: int | None = None):
        self = super().__new__(cls, value)
        self.type = type_
        self.line = line
        self.column = column
        return self

    @property
    def value(self) -> str:
        """The token's text."""
        return str(self)

    def __reduce__(self):
        return Token, (self.type, str(self), self.line, self.column)

    def __repr__(self) -> str:
        return f"Token({self.type!r}, {str(self)!r})"


def from_lark(root) -> Tree:
    """The same tree as lark's ``root``, built from this module's classes (no recursion, so a
    deep tree converts too)."""
    import lark  # only ever called right after a parse, which imported it already

    def leaf(tok):
        return Token(tok.type, str(tok), tok.line, tok.column) if isinstance(tok, lark.Token) else tok

    def shell(node) -> Tree:
        meta = node.meta
        return Tree(str(node.data), [], Meta(meta.line, meta.column) if not meta.empty else None)

    top = shell(root)
    stack = [(root, top)]
    while stack:
        src, dst = stack.pop()
        for child in src.children:
            if isinstance(child, lark.Tree):
                new = shell(child)
                stack.append((child, new))
                dst.children.append(new)
            else:
                dst.children.append(leaf(child))
    return top
