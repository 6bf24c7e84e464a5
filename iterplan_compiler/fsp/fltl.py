"""FLTL formula trees -> expanded formula tuples.

Formula tuples (hashable):
  ("true",) ("false",) ("fluent", name) ("action", frozenset(labels))
  ("not", f) ("and", f, g) ("or", f, g) ("implies", f, g) ("iff", f, g)
  ("X", f) ("G", f) ("F", f) ("U", f, g) ("W", f, g)
Assert names are inlined as macros (fluents are looked up first, as MTSA does);
``forall``/``exists`` are expanded to conjunctions/disjunctions.
"""

from __future__ import annotations

from .syntax import Token, Tree
from .values import Scope

_BINOPS = {"->": "implies", "<->": "iff", "U": "U", "W": "W"}


class FormulaExpander:
    """Expands formula trees against the spec's fluents and asserts."""

    def __init__(self, scope: Scope, fluent_names, asserts: dict):
        self.scope = scope
        self.fluent_names = fluent_names      # container of expanded fluent names ("F.1")
        self.asserts = asserts                # name -> assert_def tree
        self._active: list[str] = []

    def expand(self, node, env: dict):
        """Expand one formula tree under index bindings ``env``."""
        if isinstance(node, Token):
            raise self.scope.err(node, f"unexpected {node!s} in an LTL formula")
        kind = node.data
        ch = node.children
        if kind == "l_not":
            return ("not", self.expand(ch[0], env))
        if kind == "l_always":
            return ("G", self.expand(ch[0], env))
        if kind == "l_eventually":
            return ("F", self.expand(ch[0], env))
        if kind == "l_next":
            return ("X", self.expand(ch[1], env))
        if kind in ("l_and", "l_or"):
            op = "and" if kind == "l_and" else "or"
            result = self.expand(ch[0], env)
            for c in ch[1:]:
                result = (op, result, self.expand(c, env))
            return result
        if kind == "l_bin":
            return (_BINOPS[str(ch[1])], self.expand(ch[0], env), self.expand(ch[2], env))
        if kind in ("l_forall", "l_exists"):
            decls, body = ch[:-1], ch[-1]
            parts = [self.expand(body, e) for e in self.scope.bindings(decls, env)]
            op = "and" if kind == "l_forall" else "or"
            if not parts:
                return ("true",) if op == "and" else ("false",)
            result = parts[0]
            for p in parts[1:]:
                result = (op, result, p)
            return result
        if kind == "l_rigid":
            return ("true",) if self.scope.int_of(ch[0], env) else ("false",)
        if kind == "ltl_action":
            return ("action", frozenset(self.scope.labels(node, env)))
        if kind == "l_name":
            return self._name(node, env)
        if kind == "l_call":
            base = str(ch[0])
            if base not in self.asserts:
                raise self.scope.err(node, f"LTL assertion not defined: {base} (only asserts "
                                           "take arguments in a formula)")
            return self.inline_assert(base, node, [self.scope.eval(a, env) for a in ch[1:]])
        raise self.scope.err(node, f"unsupported LTL construct: {kind}")

    def _index_values(self, node: Tree, env: dict) -> list[str]:
        part = node.children[0] if node.data == "ltl_index" else node
        return [seg for seg, _ in self.scope._segment(part, env)]

    def _name(self, node: Tree, env: dict):
        base = str(node.children[0])
        names = [base]
        for part in node.children[1:]:
            names = [f"{n}.{v}" for n in names for v in self._index_values(part, env)]
        idx = node.children[1:]
        if len(names) > 1:
            # FormulaFactory.make(sym, range): F[R] is the disjunction of the F.v
            missing = [n for n in names if n not in self.fluent_names]
            if missing:
                raise self.scope.err(node, f"LTL fluent or assertion not defined: {missing[0]}")
            result = ("fluent", names[0])
            for n in names[1:]:
                result = ("or", result, ("fluent", n))
            return result
        name = names[0]
        if name in self.fluent_names:
            return ("fluent", name)
        if base in self.asserts and not idx:
            return self.inline_assert(base, node)
        if base in ("True", "False", "TRUE", "FALSE"):
            raise self.scope.err(node, f"LTL fluent or assertion not defined: {base} "
                                       "(MTSA FLTL has no True/False literals; use a fluent or "
                                       "an assert such as (F || !F))")
        raise self.scope.err(node, f"LTL fluent or assertion not defined: {name}")

    def inline_assert(self, name: str, where, args=()):
        """The expanded formula of ``assert name``: a macro, its parameters bound to
        ``args`` and the rest to their defaults (``FormulaSyntax.expand``)."""
        if name in self._active:
            raise self.scope.err(where, f"assert {name} is defined in terms of itself")
        tree = self.asserts[name]
        body = tree.children[-1]
        env = parameter_env(self.scope, tree, args, where)
        self._active.append(name)
        try:
            return self.expand(body, env)
        finally:
            self._active.pop()


def parameter_env(scope: Scope, tree: Tree, args, where) -> dict:
    """Bindings of a definition's ``(P=default, ...)`` list for actual ``args``."""
    params = [p for c in tree.children[1:] if isinstance(c, Tree) and c.data == "params"
              for p in c.children]
    if args and tree.data == "assert_def" and len(args) != len(params):
        raise scope.err(where, f"Actual parameters do not match formals: {tree.children[0]} "
                               f"({len(params)} declared, {len(args)} given)")
    if len(args) > len(params):
        raise scope.err(where, f"{tree.children[0]}: actuals do not match formal parameters "
                               f"({len(params)} declared, {len(args)} given)")
    env: dict = {}
    for i, p in enumerate(params):
        env[str(p.children[0])] = args[i] if i < len(args) else scope.eval(p.children[1], env)
    return env


def atoms(formula):
    """All ("fluent", n) and ("action", s) atoms of an expanded formula."""
    if formula[0] in ("fluent", "action"):
        yield formula
        return
    for sub in formula[1:]:
        yield from atoms(sub)


def temporal_operator(formula):
    """The first temporal operator in ``formula`` (None when propositional)."""
    if formula[0] in ("X", "G", "F", "U", "W"):
        return formula[0]
    if formula[0] in ("fluent", "action", "true", "false"):
        return None
    for sub in formula[1:]:
        op = temporal_operator(sub)
        if op:
            return op
    return None


OPERATOR_TEXT = {"X": "X", "G": "[]", "F": "<>", "U": "U", "W": "W"}
