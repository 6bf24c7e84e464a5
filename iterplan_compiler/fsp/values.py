"""Constants, ranges, sets, functions; expression evaluation and label expansion.

Values are ints or label strings ('car). A label is the exact string MTSA uses:
segments joined by dots, so ``go[1]`` is ``go.1`` and ``[s].bind`` is ``car.bind``.
"""

from __future__ import annotations

import re
from itertools import product

from .errors import FspError, error_at
from .syntax import Token, Tree

_INT_LABEL = re.compile(r"-?[0-9]+")
_DECIMAL_LABEL = re.compile(r"-?[0-9]+\.[0-9]+")


class Scope:
    """The global declarations that expressions and labels can refer to."""

    def __init__(self, filename: str = "<spec>"):
        self.filename = filename
        self.consts: dict[str, int | str] = {}
        self.ranges: dict[str, tuple[int, int]] = {}
        self.sets: dict[str, list[str]] = {}
        self.funs: dict[str, tuple[list[str], Tree]] = {}

    def err(self, node, message: str) -> FspError:
        return error_at(node, message, self.filename)

    # ------------------------------------------------------------ expressions
    def eval(self, node, env: dict) -> int | str:
        """Evaluate an integer/label expression tree under variable bindings ``env``."""
        if isinstance(node, Token):
            return self._eval_token(node, env)
        kind = node.data
        ch = node.children
        if kind == "e_int":
            return int(ch[0])
        if kind == "e_var":
            name = str(ch[0])
            if name in env:
                return env[name]
            raise self.err(ch[0], f"variable not defined: {name}")
        if kind == "e_const":
            return self.constant(ch[0], env)
        if kind == "e_label":
            return str(ch[0])[1:]
        if kind == "e_label_indexed":
            return ".".join([str(ch[0])[1:]] + [str(self.eval(i.children[0], env)) for i in ch[1:]])
        if kind == "e_neg":
            return -self.int_of(ch[0], env)
        if kind == "e_not":
            return int(not self.int_of(ch[0], env))
        if kind == "e_and":
            return int(all(self.int_of(c, env) for c in ch))
        if kind == "e_or":
            return int(any(self.int_of(c, env) for c in ch))
        if kind == "e_cmp":
            return self._compare(ch, env)
        if kind == "e_arith":
            return self._arith(ch, env)
        if kind == "ternary":
            return self.eval(ch[1] if self.int_of(ch[0], env) else ch[2], env)
        if kind == "e_call":
            return self._call(node, env)
        raise self.err(node, f"unsupported expression: {kind}")

    def _eval_token(self, tok: Token, env: dict):
        if tok.type == "INT":
            return int(tok)
        if tok.type == "LOWER" and str(tok) in env:
            return env[str(tok)]
        if tok.type == "UPPER":
            return self.constant(tok, env)
        raise self.err(tok, f"cannot evaluate {tok!s}")

    def constant(self, tok: Token, env: dict):
        name = str(tok)
        if name in env:
            return env[name]
        if name in self.consts:
            return self.consts[name]
        raise self.err(tok, f"constant or parameter not defined- {name}")

    def int_of(self, node, env: dict) -> int:
        value = self.eval(node, env)
        if not isinstance(value, int):
            raise self.err(node, f"integer expected, got label '{value}'")
        return value

    def _compare(self, ch, env):
        left, op, right = self.eval(ch[0], env), str(ch[1]), self.eval(ch[2], env)
        if op == "==":
            return int(left == right)
        if op == "!=":
            return int(left != right)
        if not (isinstance(left, int) and isinstance(right, int)):
            raise self.err(ch[1], f"'{op}' needs integers")
        return int({"<": left < right, "<=": left <= right, ">": left > right,
                    ">=": left >= right}[op])

    def _arith(self, ch, env):
        value = self.int_of(ch[0], env)
        for i in range(1, len(ch), 2):
            op, rhs = str(ch[i]), self.int_of(ch[i + 1], env)
            if op == "+":
                value += rhs
            elif op == "-":
                value -= rhs
            elif op == "*":
                value *= rhs
            elif rhs == 0:
                raise self.err(ch[i], "division by zero")
            elif op == "/":
                value = int(value / rhs)  # Java integer division truncates
            else:
                value = value - rhs * int(value / rhs)
        return value

    def _call(self, node, env):
        name = str(node.children[0])
        if name not in self.funs:
            raise self.err(node, f"function not defined: {name}")
        params, body = self.funs[name]
        args = [self.eval(a, env) for a in node.children[1:]]
        if len(args) != len(params):
            raise self.err(node, f"{name} takes {len(params)} arguments, got {len(args)}")
        return self.eval(body, dict(zip(params, args)))

    # ----------------------------------------------------------------- ranges
    def range_values(self, node, env: dict) -> list:
        """Values of a ``range_spec`` (a range name, a set name, or ``lo..hi``)."""
        ch = node.children
        if len(ch) == 1 and isinstance(ch[0], Token) and ch[0].type == "UPPER":
            name = str(ch[0])
            if name in self.ranges:
                lo, hi = self.ranges[name]
                return list(range(lo, hi + 1))
            if name in self.sets:
                return [self._set_value(ch[0], label) for label in self.sets[name]]
            raise self.err(ch[0], f"range or set not defined: {name}")
        lo, hi = self.int_of(ch[0], env), self.int_of(ch[1], env)
        return list(range(lo, hi + 1))

    def _set_value(self, where, label: str) -> int | str:
        """The value a variable bound over a set takes: LTSA's ``Value(String)``
        turns a label that reads as a number into that number, so ``[s:{[0],[1]}]``
        binds s to the integers 0 and 1 (``s == 0`` holds, ``R[0]`` matches)."""
        if _INT_LABEL.fullmatch(label):
            return int(label)
        if _DECIMAL_LABEL.fullmatch(label):
            raise self.err(where, f"the set label '{label}' reads as the decimal number "
                                  f"{label} in MTSA (BigDecimal); iterplan does not support "
                                  "decimal index values")
        return label

    def bindings(self, decls, env: dict) -> list[dict]:
        """All environments for a list of ``index_decl`` trees ``[i:R][j:S]``."""
        envs = [dict(env)]
        for decl in decls:
            var = str(decl.children[0])
            values = self.range_values(decl.children[1], env)
            envs = [{**e, var: v} for e in envs for v in values]
        return envs

    # ----------------------------------------------------------------- labels
    def labels(self, node, env: dict) -> list[str]:
        """Expand an action-label or set tree into its labels (no new bindings kept)."""
        return _dedupe(label for label, _ in self.labels_binding(node, env))

    def labels_binding(self, node, env: dict) -> list[tuple[str, dict]]:
        """Expand labels, returning each label with the bindings ``[i:R]`` it made."""
        kind = node.data
        if kind in ("set_name", "set_literal", "set_diff"):
            return [(label, env) for label in self.set_labels(node, env)]
        results: list[tuple[list[str], dict]] = [([], env)]
        for part in node.children:
            step = []
            for segs, e in results:
                for seg, e2 in self._segment(part, e):
                    step.append((segs + [seg], e2))
            results = step
        return [(".".join(segs), e) for segs, e in results]

    def _segment(self, part, env: dict):
        if isinstance(part, Token):
            if part.type == "LOWER":
                return [(str(part), env)]
            if part.type == "SET_DOT":          # `Name.` of `Name.[i]::P`
                return [(label, env) for label in self.set_labels(
                    Tree("set_name", [Token("UPPER", str(part)[:-1])]), env)]
            raise self.err(part, f"unexpected {part!s} in a label")
        if part.data == "index_value":
            expr = part.children[0]
            # `a[R]` with R a range or set name expands like `a[i:R]` (LTSA).
            if isinstance(expr, Tree) and expr.data == "e_const":
                name = str(expr.children[0])
                if name not in env and name not in self.consts and (
                        name in self.ranges or name in self.sets):
                    return [(str(v), env) for v in self.range_values(
                        Tree("range_spec", [expr.children[0]]), env)]
            return [(str(self.eval(expr, env)), env)]
        if part.data == "index_range":
            lo, hi = self.int_of(part.children[0], env), self.int_of(part.children[1], env)
            return [(str(v), env) for v in range(lo, hi + 1)]
        if part.data == "index_bind":
            var = str(part.children[0])
            return [(str(v), {**env, var: v}) for v in self.range_values(part.children[1], env)]
        return [(label, env) for label in self.set_labels(part, env)]

    def set_labels(self, node, env: dict) -> list[str]:
        """Expand a set term: a set name, ``{...}``, or a difference ``A\\{x}``."""
        kind = node.data
        if kind == "set_name":
            name = str(node.children[0])
            if name not in self.sets:
                raise self.err(node.children[0], f"set not defined: {name}")
            return list(self.sets[name])
        if kind == "set_literal":
            return _dedupe(lab for c in node.children for lab in self.labels(c, env))
        if kind == "set_diff":
            first = self.set_labels(node.children[0], env)
            drop = {lab for c in node.children[1:] for lab in self.set_labels(c, env)}
            return [lab for lab in first if lab not in drop]
        if kind in ("action_labels", "ltl_action", "prefix_labels"):
            return self.labels(node, env)
        raise self.err(node, f"label set expected, got {kind}")


def _dedupe(items) -> list[str]:
    return list(dict.fromkeys(items))


def cartesian(lists):
    """Cartesian product as a list of tuples (small helper for index lists)."""
    return list(product(*lists))
