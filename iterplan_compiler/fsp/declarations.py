"""Declarations of an FSP spec: constants, ranges, sets, processes, composites,
fluents, asserts, properties and controllerSpecs, in MTSA's tables."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from ..lts import LTS, Fluent
from .errors import FspError
from .syntax import Token, Tree

PREFIX_ORDER = ["closure", "abstract", "deterministic", "minimal", "compose", "property",
                "optimistic", "pessimistic", "component", "controller", "gr", "rtc",
                "rtcAnalysis", "starenv", "plant", "checkCompatibility", "controlled_det",
                "probabilistic", "mdp", "heuristic", "monolithicDirector"]
SUPPORTED_PREFIXES = {"deterministic", "minimal", "compose", "property", "controller", "gr",
                      "checkCompatibility", "heuristic", "monolithicDirector", "starenv", "plant",
                      "controlled_det"}
CONTROLLER_KINDS = ("controller", "heuristic", "checkCompatibility", "monolithicDirector")
# Composites MTSA transforms without synthesis (mtsa-dialect-extensions §8): built like
# plain composites, by Elaboration.transform.
TRANSFORM_KINDS = ("starenv", "plant", "controlled_det")
BUILT_KINDS = ("plain",) + TRANSFORM_KINDS
SUPPORTED_SPEC_KEYS = ("safety", "assumption", "liveness", "controllable", "nonblocking",
                       "failure", "marking", "permissive", "buchi", "lazyness", "disturbances")
UNSUPPORTED_SPEC_KEYS = ("non_transient", "reachability", "concurrencyFluents",
                         "activityFluents", "test_latency", "exceptionHandling", "controlstack")

NONDET_MESSAGE = ("MTSA would solve this with its nondeterministic/partial-information "
                  "algorithm, which iterplan does not implement")

Resolver = Callable[[str], LTS]

# updatingController keys, in the only order MTSA's parser accepts.
UPDATE_KEYS = ("oldController", "mapping", "oldGoal", "newGoal", "transition", "nonblocking")


@dataclass
class Composite:
    """One ``||NAME = ...`` definition."""

    name: str
    kind: str                      # "controller", "heuristic", "checkCompatibility", "plain"
    prefixes: frozenset[str]       # e.g. {"minimal"}; the kind keyword is not repeated here
    line: int
    goal: str | None = None        # the controllerSpec of ``~{G}``
    tree: Tree | None = field(default=None, repr=False)
    update: dict[str, str] = field(default_factory=dict)   # updatingController references


@dataclass
class ControllerSpec:
    """A ``controllerSpec`` block: key -> value tree (None for flags)."""

    name: str
    line: int
    entries: dict[str, object]
    entry_lines: dict[str, int]



class Declarations:
    """The declaration tables of a spec and the checks MTSA makes while parsing."""

    # ============================================================ declarations
    def _err(self, node, message: str) -> FspError:
        return self.scope.err(node, message)

    def _declare(self, tree: Tree) -> None:
        for item in tree.children:
            handler = getattr(self, "_decl_" + item.data)
            handler(item)

    def _unique(self, node, name: str, table: dict, what: str) -> None:
        """MTSA keeps one table per kind of definition: a name defined twice in one
        table is fatal, with MTSA's message; the same name in two tables is allowed
        and resolved per use site (mtsa-dialect-extensions §9)."""
        if name in table:
            raise self._err(node, f"duplicate {what} definition: {name}")

    def _not_a_process_name(self, node, name: str) -> None:
        """``validateUniqueProcessName``: an assert, ltl_property, constraint or
        controllerSpec may not take the name of an already parsed process or composite."""
        if name in self.processes or name in self.composites:
            raise self._err(node, f"name already defined  {name}")

    def _decl_const_def(self, item: Tree):
        name = str(item.children[0])
        self._unique(item, name, self.scope.consts, "constant")
        self.scope.consts[name] = self.scope.eval(item.children[1], {})

    def _decl_range_def(self, item: Tree):
        name = str(item.children[0])
        self._unique(item, name, self.scope.ranges, "range")
        self.scope.ranges[name] = (self.scope.int_of(item.children[1], {}),
                                   self.scope.int_of(item.children[2], {}))

    def _decl_set_def(self, item: Tree):
        name = str(item.children[0])
        self._unique(item, name, self.scope.sets, "set")
        self.scope.sets[name] = self.scope.set_labels(item.children[1], {})

    def _decl_fun_def(self, item: Tree):
        name = str(item.children[0])
        params = [str(t) for t in item.children[1:-1]]
        self.scope.funs[name] = (params, item.children[-1])

    def _decl_progress_def(self, item: Tree):
        self.warnings.append(f"line {item.meta.line}: progress {item.children[0]} ignored")

    def _decl_animation_def(self, item: Tree):
        compose = [t for t in item.children if isinstance(t, Token) and t.type == "PREFIX_KW"]
        if compose and str(compose[0]) != "compose":
            raise self._err(compose[0], f"unexpected '{compose[0]}' in animation "
                                        f"{item.children[0]}: compose {{...}} expected")
        # animations only drive the LTSA animator: nothing to elaborate

    def _decl_menu_def(self, item: Tree):
        pass  # menus only drive the LTSA animator

    def _decl_definition(self, item: Tree):
        prefixes = [str(t) for t in item.children[0].children]
        body = item.children[1]
        self._check_prefixes(item, prefixes)
        name = str(body.children[0])
        if body.data == "process_def":
            self._unique(body, name, self.processes, "process")
        else:
            self._unique(body, name, self.composites, "composite")
        if body.data == "process_def":
            for p in prefixes:
                if p not in ("property", "deterministic", "minimal"):
                    raise self._err(item, f"'{p}' on process {name}: The operation requires "
                                          "a composite model (write ||" + name + " = ...)")
            self.processes[name] = (body, frozenset(prefixes))
            return
        kinds = [p for p in prefixes if p in ("controller", "gr") + CONTROLLER_KINDS[1:]
                 + TRANSFORM_KINDS]
        if len(kinds) > 1 or (kinds and kinds[0] in TRANSFORM_KINDS and len(prefixes) > 1):
            raise self._err(item, f"{name}: iterplan takes one of controller/heuristic/"
                                  "checkCompatibility/monolithicDirector, or starenv/plant/"
                                  "controlled_det alone")
        kind = {"gr": "controller"}.get(kinds[0], kinds[0]) if kinds else "plain"
        goal = None
        for c in body.children:
            if isinstance(c, Tree) and c.data == "goal":
                goal = str(c.children[0])
        if kind not in ("plain", "starenv") and goal is None:
            raise self._err(item, f"{kind} ||{name} needs a goal: ||{name} = (ENV)~{{Spec}}.")
        if kind == "plain" and goal is not None:
            self.warnings.append(f"line {item.meta.line}: ||{name} has ~{{{goal}}} but no "
                                 "'controller' keyword: MTSA silently ignores the goal")
        others = frozenset(p for p in prefixes if p not in kinds)
        self.composites[name] = Composite(name, kind, others, item.meta.line, goal, body)

    def _check_prefixes(self, item: Tree, prefixes: list[str]) -> None:
        positions = [PREFIX_ORDER.index(p) for p in prefixes]
        if positions != sorted(positions) or len(set(positions)) != len(positions):
            raise self._err(item, "process identifier expected: prefix keywords must come in "
                                  "MTSA's order (" + " ".join(PREFIX_ORDER) + "), e.g. "
                                  "'minimal controller ||C'")
        for p in prefixes:
            if p not in SUPPORTED_PREFIXES:
                raise self._err(item, f"the '{p}' prefix is not supported by iterplan "
                                      "(supported: " + " ".join(sorted(SUPPORTED_PREFIXES)) + ")")

    def _not_an_operator(self, item: Tree, what: str) -> None:
        name = str(item.children[0])
        if name in ("X", "U", "W"):
            raise self._err(item, f"a {what} cannot be named {name}: X, U and W are FLTL "
                                  "operators (MTSA: syntax error in LTL expression)")

    def _decl_fluent_def(self, item: Tree):
        self._not_an_operator(item, "fluent")
        ch = item.children
        name = str(ch[0])
        decls = [c for c in ch[1:] if isinstance(c, Tree) and c.data == "index_decl"]
        rest = [c for c in ch[1:] if not (isinstance(c, Tree) and c.data == "index_decl")]
        init_node, term_node = rest[0], rest[1]
        initially = rest[2] if len(rest) > 2 else None
        for env in self.scope.bindings(decls, {}):
            full = ".".join([name] + [str(env[str(d.children[0])]) for d in decls])
            ini = frozenset(self.scope.labels(init_node, env))
            term = frozenset(self.scope.labels(term_node, env))
            if ini & term:
                raise self._err(item, f"Predicate {full} True & False sets must be disjoint "
                                      f"(both hold {', '.join(sorted(ini & term))})")
            value = False
            if initially is not None:
                value = self.scope.int_of(initially.children[0], env) > 0
            self._unique(item, full, self.fluents, "LTL predicate")
            self.fluents[full] = Fluent(full, ini, term, value)

    def _decl_assert_def(self, item: Tree):
        self._not_an_operator(item, "assert")
        name = str(item.children[0])
        self._unique(item, name, self.asserts, "LTL property")
        self._not_a_process_name(item, name)
        self.asserts[name] = item

    def _decl_ltl_property_def(self, item: Tree):
        name = str(item.children[0])
        self._unique(item, name, {**self.ltl_properties, **self.constraints}, "LTL constraint/property")
        self._not_a_process_name(item, name)
        self.ltl_properties[name] = item

    def _decl_constraint_def(self, item: Tree):
        name = str(item.children[0])
        self._unique(item, name, {**self.ltl_properties, **self.constraints}, "LTL constraint/property")
        self._not_a_process_name(item, name)
        self.constraints[name] = item

    def _decl_controller_spec(self, item: Tree):
        name = str(item.children[0])
        self._unique(item, name, self.controller_specs, "Goal")
        self._not_a_process_name(item, name)
        entries: dict[str, object] = {}
        lines: dict[str, int] = {}
        for entry in item.children[1:]:
            key = str(entry.children[0])
            entries[key] = entry.children[1] if len(entry.children) > 1 else None
            lines[key] = entry.children[0].line
        self.controller_specs[name] = ControllerSpec(name, item.meta.line, entries, lines)

    def _decl_updating_controller(self, item: Tree):
        name = str(item.children[0])
        pos = -1
        refs: dict[str, str] = {}
        for entry in item.children[1:]:
            key = str(entry.children[0])
            if key not in UPDATE_KEYS or UPDATE_KEYS.index(key) <= pos:
                raise self._err(entry.children[0], f"}} expected (updatingController {name}: "
                                "the keys are " + ", ".join(UPDATE_KEYS) + ", in that order; "
                                f"'{key}' is not recognised here)")
            pos = UPDATE_KEYS.index(key)
            if (entry.data == "update_flag") != (key == "nonblocking"):
                raise self._err(entry.children[0], f"updatingController {name}: "
                                + ("nonblocking takes no value" if key == "nonblocking"
                                   else f"{key} = Name, expected"))
            if entry.data != "update_flag":
                refs[key] = str(entry.children[1])
        self._unique(item, name, self.composites, "composite")
        # MTSA registers the block as a composite under its own name.
        self.composites[name] = Composite(name, "updatingController", frozenset(), item.meta.line,
                                          None, item, refs)

    def _check_goal_references(self) -> None:
        for comp in self.composites.values():
            if comp.kind not in ("plain", "starenv", "updatingController") and \
                    comp.goal not in self.controller_specs:
                raise self._err(comp.tree, f"controllerSpec {comp.goal} is not defined "
                                           f"(used by ||{comp.name})")

