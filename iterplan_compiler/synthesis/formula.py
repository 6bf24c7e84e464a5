"""Propositional goal formulas (tuples, see ``iterplan_compiler.lts``) over fluent bitmasks.

MTSA only accepts propositional liveness/assumption formulas over fluents
(docs/mtsa-semantics.md §4.1, §8); anything else is rejected here.
"""

from __future__ import annotations

from collections.abc import Callable

from ..lts import Formula
from .errors import SynthesisError

_BINARY = {"and", "or", "implies", "iff"}


class FormulaError(SynthesisError):
    """A goal formula that is not a propositional formula over fluents."""


def formula_fluents(f: Formula) -> list[str]:
    """Fluent names in ``f``, in order of first occurrence."""
    found: list[str] = []

    def walk(g):
        op = g[0]
        if op == "fluent":
            if g[1] not in found:
                found.append(g[1])
        elif op in ("true", "false"):
            pass
        elif op == "not":
            walk(g[1])
        elif op in _BINARY:
            walk(g[1])
            walk(g[2])
        else:
            raise FormulaError(f"unsupported operator {op!r} in a goal formula (propositional only)")

    walk(f)
    return found


def compile_formula(f: Formula, index: dict[str, int]) -> Callable[[int], bool]:
    """Return ``valuation_bitmask -> bool`` for ``f``; bit ``index[name]`` is fluent ``name``."""
    op = f[0]
    if op == "true":
        return lambda v: True
    if op == "false":
        return lambda v: False
    if op == "fluent":
        bit = 1 << index[f[1]]
        return lambda v: bool(v & bit)
    if op == "not":
        g = compile_formula(f[1], index)
        return lambda v: not g(v)
    if op in _BINARY:
        a = compile_formula(f[1], index)
        b = compile_formula(f[2], index)
        if op == "and":
            return lambda v: a(v) and b(v)
        if op == "or":
            return lambda v: a(v) or b(v)
        if op == "implies":
            return lambda v: (not a(v)) or b(v)
        return lambda v: a(v) == b(v)
    raise FormulaError(f"unsupported operator {op!r} in a goal formula (propositional only)")
