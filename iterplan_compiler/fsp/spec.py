"""A loaded FSP spec: declarations, composites, and the synthesis problems they ask."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from lark import Token, Tree

from ..lts import LTS, Fluent, Goal, SynthesisProblem
from . import lts_ops
from .errors import FspError
from .fltl import OPERATOR_TEXT, FormulaExpander, atoms, temporal_operator
from .monitor import Monitor, MonitorTooLarge, NotSafety
from .parser import parse
from .process import ProcessBuilder, relabel_pairs
from .values import Scope

# MTSA's fixed prefix order (LTSCompiler.java); `gr` is a synonym of `controller`.
PREFIX_ORDER = ["closure", "abstract", "deterministic", "minimal", "compose", "property",
                "optimistic", "pessimistic", "component", "controller", "gr", "rtc",
                "rtcAnalysis", "starenv", "plant", "checkCompatibility", "controlled_det",
                "probabilistic", "mdp", "heuristic", "monolithicDirector"]
SUPPORTED_PREFIXES = {"deterministic", "minimal", "property", "controller", "gr",
                      "checkCompatibility", "heuristic"}
CONTROLLER_KINDS = ("controller", "heuristic", "checkCompatibility")
SUPPORTED_SPEC_KEYS = ("safety", "assumption", "liveness", "controllable", "nonblocking")
UNSUPPORTED_SPEC_KEYS = ("permissive", "buchi", "failure", "lazyness", "marking",
                         "non_transient", "reachability", "concurrencyFluents",
                         "activityFluents", "test_latency", "disturbances",
                         "exceptionHandling", "controlstack")

NONDET_MESSAGE = ("MTSA would solve this with its nondeterministic/partial-information "
                  "algorithm, which iterplan does not implement")

Resolver = Callable[[str], LTS]

# Above this many states an ltl_property monitor is composed on the fly instead.
MONITOR_EXPLICIT_CAP = 20000


@dataclass
class Composite:
    """One ``||NAME = ...`` definition."""

    name: str
    kind: str                      # "controller", "heuristic", "checkCompatibility", "plain"
    prefixes: frozenset[str]       # e.g. {"minimal"}; the kind keyword is not repeated here
    line: int
    goal: str | None = None        # the controllerSpec of ``~{G}``
    tree: Tree | None = field(default=None, repr=False)


@dataclass
class ControllerSpec:
    """A ``controllerSpec`` block: key -> value tree (None for flags)."""

    name: str
    line: int
    entries: dict[str, object]
    entry_lines: dict[str, int]


class Spec:
    """Everything declared in one FSP text. Build it with ``load_spec``."""

    def __init__(self, text: str, filename: str = "<spec>"):
        self.filename = filename
        self.scope = Scope(filename)
        self.processes: dict[str, tuple[Tree, frozenset[str]]] = {}
        self.composites: dict[str, Composite] = {}
        self.fluents: dict[str, Fluent] = {}
        self.asserts: dict[str, Tree] = {}
        self.ltl_properties: dict[str, Tree] = {}
        self.constraints: dict[str, Tree] = {}
        self.controller_specs: dict[str, ControllerSpec] = {}
        self.warnings: list[str] = []
        self._process_cache: dict[tuple, LTS] = {}
        self._monitor_cache: dict[str, LTS] = {}
        self._composite_cache: dict[str, LTS] = {}
        self._declare(parse(text, filename))
        self._check_goal_references()

    # ============================================================ declarations
    def _err(self, node, message: str) -> FspError:
        return self.scope.err(node, message)

    def _declare(self, tree: Tree) -> None:
        for item in tree.children:
            handler = getattr(self, "_decl_" + item.data)
            handler(item)

    def _unique(self, node, name: str) -> None:
        tables = (self.processes, self.composites, self.scope.consts, self.scope.ranges,
                  self.scope.sets)
        if any(name in t for t in tables):
            raise self._err(node, f"{name} is defined twice")

    def _decl_const_def(self, item: Tree):
        name = str(item.children[0])
        self._unique(item, name)
        self.scope.consts[name] = self.scope.eval(item.children[1], {})

    def _decl_range_def(self, item: Tree):
        name = str(item.children[0])
        self._unique(item, name)
        self.scope.ranges[name] = (self.scope.int_of(item.children[1], {}),
                                   self.scope.int_of(item.children[2], {}))

    def _decl_set_def(self, item: Tree):
        name = str(item.children[0])
        self._unique(item, name)
        self.scope.sets[name] = self.scope.set_labels(item.children[1], {})

    def _decl_fun_def(self, item: Tree):
        name = str(item.children[0])
        params = [str(t) for t in item.children[1:-1]]
        self.scope.funs[name] = (params, item.children[-1])

    def _decl_progress_def(self, item: Tree):
        self.warnings.append(f"line {item.meta.line}: progress {item.children[0]} ignored")

    def _decl_menu_def(self, item: Tree):
        pass  # menus only drive the LTSA animator

    def _decl_definition(self, item: Tree):
        prefixes = [str(t) for t in item.children[0].children]
        body = item.children[1]
        self._check_prefixes(item, prefixes)
        name = str(body.children[0])
        self._unique(body, name)
        if body.data == "process_def":
            for p in prefixes:
                if p not in ("property", "deterministic", "minimal"):
                    raise self._err(item, f"'{p}' on process {name}: The operation requires "
                                          "a composite model (write ||" + name + " = ...)")
            self.processes[name] = (body, frozenset(prefixes))
            return
        kinds = [p for p in prefixes if p in ("controller", "gr", "heuristic", "checkCompatibility")]
        if len(kinds) > 1:
            raise self._err(item, f"{name}: only one of controller/heuristic/checkCompatibility")
        kind = {"gr": "controller"}.get(kinds[0], kinds[0]) if kinds else "plain"
        goal = None
        for c in body.children:
            if isinstance(c, Tree) and c.data == "goal":
                goal = str(c.children[0])
        if kind != "plain" and goal is None:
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
                                      "(supported: deterministic minimal property controller "
                                      "checkCompatibility heuristic)")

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
            self.fluents[full] = Fluent(full, ini, term, value)
        self._fluent_families = getattr(self, "_fluent_families", set()) | {name}

    def _decl_assert_def(self, item: Tree):
        self._not_an_operator(item, "assert")
        self.asserts[str(item.children[0])] = item

    def _decl_ltl_property_def(self, item: Tree):
        self.ltl_properties[str(item.children[0])] = item

    def _decl_constraint_def(self, item: Tree):
        self.constraints[str(item.children[0])] = item

    def _decl_controller_spec(self, item: Tree):
        name = str(item.children[0])
        entries: dict[str, object] = {}
        lines: dict[str, int] = {}
        for entry in item.children[1:]:
            key = str(entry.children[0])
            entries[key] = entry.children[1] if len(entry.children) > 1 else None
            lines[key] = entry.children[0].line
        self.controller_specs[name] = ControllerSpec(name, item.meta.line, entries, lines)

    def _check_goal_references(self) -> None:
        for comp in self.composites.values():
            if comp.kind != "plain" and comp.goal not in self.controller_specs:
                raise self._err(comp.tree, f"controllerSpec {comp.goal} is not defined "
                                           f"(used by ||{comp.name})")

    # ================================================================ processes
    def _expander(self) -> FormulaExpander:
        return FormulaExpander(self.scope, self.fluents, self.asserts)

    def process(self, name: str, args: tuple = ()) -> LTS:
        """The LTS of FSP process ``name`` with positional parameter values ``args``."""
        key = (name, tuple(args))
        if key in self._process_cache:
            return self._process_cache[key]
        tree, prefixes = self.processes[name]
        env: dict = {}
        params = [c for c in tree.children if isinstance(c, Tree) and c.data == "params"]
        plist = params[0].children if params else []
        if len(args) > len(plist):
            raise self._err(tree, f"process {name} takes {len(plist)} parameters, got {len(args)}")
        for i, p in enumerate(plist):
            pname = str(p.children[0])
            env[pname] = args[i] if i < len(args) else self.scope.eval(p.children[1], env)
        builder = ProcessBuilder(self.scope, tree, env, _instance_name(name, args))
        lts = builder.build()
        self.warnings += [w for w in builder.warnings if w not in self.warnings]
        lts = self._apply_prefixes(lts, prefixes, tree)
        self._process_cache[key] = lts
        return lts

    def _apply_prefixes(self, lts: LTS, prefixes, where) -> LTS:
        if "property" in prefixes:
            if not lts_ops.is_deterministic(lts):
                raise self._err(where, f"property {lts.name} is not deterministic")
            lts = lts_ops.make_property(lts)
        if "deterministic" in prefixes:
            lts = lts_ops.determinise(lts)
        if "minimal" in prefixes:
            if lts_ops.has_tau(lts):
                raise self._err(where, f"minimal {lts.name}: minimisation of an LTS with tau "
                                       "(hidden actions) is not supported")
            lts = lts_ops.minimise(lts)
        return lts

    # =============================================================== composites
    def lts(self, name: str, resolve: Resolver | None = None) -> LTS:
        """The LTS of any process or composite name. Controller composites are
        obtained from ``resolve(name)`` (the synthesis layer supplies it)."""
        if name in self.processes:
            return self.process(name)
        if name in self.composites:
            comp = self.composites[name]
            if comp.kind != "plain":
                if resolve is None:
                    raise FspError(f"{name} is a {comp.kind} composite: its LTS comes from "
                                   "synthesis (pass resolve=)", comp.line, None, self.filename)
                return resolve(name)
            return self.compose(name, resolve)
        raise FspError(f"process or composite not defined: {name}", None, None, self.filename)

    def compose(self, name: str, resolve: Resolver | None = None) -> LTS:
        """The LTS of plain composite ``name`` (machines composed, relabelled, hidden,
        then property/deterministic/minimal). ``resolve`` is called for every
        controller/heuristic/checkCompatibility composite the body uses."""
        comp = self.composites.get(name)
        if comp is None:
            raise FspError(f"composite not defined: {name}", None, None, self.filename)
        if comp.kind != "plain":
            if resolve is None:
                raise self._err(comp.tree, f"{name} is a {comp.kind} composite; use "
                                           "synthesis_problem() or pass resolve=")
            return resolve(name)
        # Only controller-free composites are cached: resolve() may change between calls.
        key = None if self._uses_controllers(name) else name
        if key is not None and key in self._composite_cache:
            return self._composite_cache[key]
        env = self._composite_env(comp)
        machines = self.body_machines(name, resolve)
        lts = lts_ops.compose(machines, name)
        lts = self._apply_hiding(comp, lts, env)
        lts = self._apply_prefixes(lts, comp.prefixes, comp.tree)
        if key is not None:
            self._composite_cache[key] = lts
        return lts

    def _uses_controllers(self, name: str, seen=None) -> bool:
        """Does composite ``name`` (transitively) use a controller composite?"""
        seen = seen if seen is not None else set()
        if name in seen:
            return False
        seen.add(name)
        for tok in self.composites[name].tree.scan_values(lambda v: isinstance(v, Token)
                                                          and v.type == "UPPER"):
            other = self.composites.get(str(tok))
            if other is not None and other.name != name and (
                    other.kind != "plain" or self._uses_controllers(other.name, seen)):
                return True
        return False

    def _composite_env(self, comp: Composite, args: tuple = ()) -> dict:
        env: dict = {}
        for c in comp.tree.children:
            if isinstance(c, Tree) and c.data == "params":
                for i, p in enumerate(c.children):
                    env[str(p.children[0])] = args[i] if i < len(args) else \
                        self.scope.eval(p.children[1], env)
        return env

    def body_machines(self, name: str, resolve: Resolver | None = None) -> list[LTS]:
        """The machines of a composite's body, in order (the first one is MTSA's
        environment for controller composites)."""
        comp = self.composites[name]
        env = self._composite_env(comp)
        body = [c for c in comp.tree.children[1:] if isinstance(c, Tree)
                and c.data in ("comp_elem", "comp_forall")]
        if not body:
            raise self._err(comp.tree, f"||{name} has no body")
        return self._elements(body[0], env, resolve)

    def _apply_hiding(self, comp: Composite, lts: LTS, env: dict) -> LTS:
        for c in comp.tree.children:
            if isinstance(c, Tree) and c.data in ("hide", "expose"):
                pats = self.scope.set_labels(c.children[0], env)
                lts = lts_ops.hide(lts, pats, expose=c.data == "expose")
        return lts

    def _elements(self, node: Tree, env: dict, resolve) -> list[LTS]:
        if node.data == "comp_forall":
            decls, inner = node.children[:-1], node.children[-1]
            out = []
            for e in self.scope.bindings(decls, env):
                out += self._elements(inner, e, resolve)
            return out
        prefix = relabel = None
        atom = None
        for c in node.children:
            if c.data in ("label_prefix", "share_prefix"):
                prefix = c
            elif c.data == "relabel":
                relabel = c
            else:
                atom = c
        machines = self._atom(atom, env, resolve)
        if (relabel is not None or prefix is not None) and len(machines) > 1:
            machines = [lts_ops.compose(machines, "(group)")]
        if prefix is not None:
            labels = self.scope.labels(prefix.children[0], env)
            if prefix.data == "share_prefix":
                machines = [lts_ops.share_labels(m, labels) for m in machines]
            else:
                machines = [lts_ops.prefix_labels(m, p) for m in machines for p in labels]
        if relabel is not None:
            pairs = relabel_pairs(self.scope, relabel, env)
            machines = [lts_ops.relabel(m, pairs) for m in machines]
        return machines

    def _atom(self, atom: Tree, env: dict, resolve) -> list[LTS]:
        if atom.data == "comp_group":
            parts = atom.children
            machines = []
            for el in parts[0].children:
                machines += self._elements(el, env, resolve)
            if len(parts) > 1:   # `(A || B)/{...}` : relabel the composed group
                pairs = relabel_pairs(self.scope, parts[1], env)
                machines = [lts_ops.relabel(lts_ops.compose(machines, "(group)"), pairs)]
            return machines
        name = str(atom.children[0])
        args: list = []
        for c in atom.children[1:]:
            if c.data == "index":
                args.append(self.scope.eval(c.children[0], env))
            elif c.data == "args":
                args += [self.scope.eval(a, env) for a in c.children]
        if name in self.processes:
            return [self.process(name, tuple(args))]
        if (name in self.ltl_properties or name in self.constraints) and not args:
            return [self.monitor(name)]      # LTSA composes safety automata by name
        if name in self.composites:
            comp = self.composites[name]
            if args:
                raise self._err(atom, f"parameters of composite {name} are not supported")
            if comp.kind != "plain":
                if resolve is None:
                    raise self._err(atom, f"{name} is a {comp.kind} composite: it needs "
                                          "synthesis first (pass resolve=)")
                return [resolve(name)]
            return [self.compose(name, resolve)]
        raise self._err(atom, f"process or composite not defined: {name}")

    # =================================================================== safety
    def monitor(self, name: str) -> LTS:
        """The explicit, minimised safety automaton of ``ltl_property`` (with ERROR)
        or ``constraint`` (ERROR transitions removed: it blocks, as in the current
        MTSA source)."""
        if name not in self._monitor_cache:
            lts = self.lazy_monitor(name).to_lts()
            # MTSA minimises its safety automata; the minimal DFA keeps plant sizes equal.
            self._monitor_cache[name] = lts_ops.minimise(lts)
        return self._monitor_cache[name]

    def lazy_monitor(self, name: str) -> Monitor:
        """The same automaton as ``monitor(name)`` before minimisation, built on demand."""
        is_constraint = name in self.constraints and name not in self.ltl_properties
        tree = self.constraints[name] if is_constraint else self.ltl_properties[name]
        env: dict = {}
        ext: list[str] = []
        formula_tree = None
        for c in tree.children[1:]:
            if isinstance(c, Tree) and c.data == "params":
                for p in c.children:
                    env[str(p.children[0])] = self.scope.eval(p.children[1], env)
            elif isinstance(c, Tree) and c.data == "alph_ext":
                ext = self.scope.set_labels(c.children[0], env)
            else:
                formula_tree = c
        formula = self._expander().expand(formula_tree, env)
        try:
            return Monitor(name, formula, self.fluents, ext, require_box=not is_constraint,
                           blocking=is_constraint)
        except NotSafety:
            raise self._err(tree, f"LTL constraint must be safety: {name}") from None
        except ValueError as exc:
            raise self._err(tree, str(exc)) from None

    def _plant_monitor(self, name: str, warnings: list[str]):
        """Explicit minimised monitor when it is small (MTSA-identical plant sizes),
        else the on-the-fly monitor (same traces, only reachable pairs built)."""
        if name in self._monitor_cache:
            return self._monitor_cache[name]
        lazy = self.lazy_monitor(name)
        try:
            lts = lazy.to_lts(cap=MONITOR_EXPLICIT_CAP)
        except MonitorTooLarge:
            warnings.append(f"monitor {name} has more than {MONITOR_EXPLICIT_CAP} states; it is "
                            "composed on the fly and not minimised, so the plant's state count "
                            "may differ from MTSA's (same traces)")
            return self.lazy_monitor(name)
        self._monitor_cache[name] = lts_ops.minimise(lts)
        return self._monitor_cache[name]

    def safety_machine(self, name: str, resolve: Resolver | None = None, where=None,
                       warnings: list[str] | None = None) -> tuple[str, LTS]:
        """Resolve a ``safety`` entry as MTSA does: process, then ltl_property /
        constraint, then composite. Returns (kind, LTS); a large monitor is returned
        as an on-the-fly ``Monitor`` (same ``alphabet``/``initial``/``trans[s]`` interface)."""
        warnings = warnings if warnings is not None else []
        if name in self.processes:
            kind = "property" if "property" in self.processes[name][1] else "process"
            return kind, self.process(name)
        if name in self.ltl_properties:
            return "ltl_property", self._plant_monitor(name, warnings)
        if name in self.constraints:
            return "constraint", self._plant_monitor(name, warnings)
        if name in self.composites:
            return "composite", self.lts(name, resolve)
        hint = " (it is an assert; use ltl_property for safety)" if name in self.asserts else ""
        raise self._err(where, f"Safety property {name} is not defined{hint}")

    # =========================================================== synthesis side
    def controller_spec(self, name: str) -> ControllerSpec:
        """The controllerSpec used by controller composite ``name``."""
        comp = self._controller_composite(name)
        return self.controller_specs[comp.goal]

    def _controller_composite(self, name: str) -> Composite:
        comp = self.composites.get(name)
        if comp is None:
            raise FspError(f"composite not defined: {name}", None, None, self.filename)
        if comp.kind == "plain":
            raise self._err(comp.tree, f"||{name} is not a controller composite")
        return comp

    def environment_alphabet(self, name: str, resolve: Resolver | None = None) -> frozenset[str]:
        """Alphabet of the body of composite ``name`` (no safety automata)."""
        machines = self.body_machines(name, resolve)
        return frozenset().union(*(m.alphabet for m in machines))

    def synthesis_problem(self, name: str, resolve: Resolver | None = None) -> SynthesisProblem:
        """The GR(1) problem of a controller/heuristic/checkCompatibility composite.

        plant = body machines || safety items (reachable), then the composite's
        ``deterministic``/``minimal`` prefixes (MTSA applies them to the plant).
        Refuses nondeterministic or tau plants and unsupported controllerSpec keys."""
        comp = self._controller_composite(name)
        cspec = self.controller_specs[comp.goal]
        self._check_spec_keys(cspec)
        warnings: list[str] = []
        machines = self.body_machines(name, resolve)
        env_alpha = frozenset().union(*(m.alphabet for m in machines))
        safety_names = self._names(cspec, "safety")
        safety = []
        for sname, where in safety_names:
            kind, lts = self.safety_machine(sname, resolve, where, warnings)
            if kind == "constraint":
                warnings.append(f"constraint {sname} in safety blocks both players (current MTSA "
                                "source; the 2014 binary treats it as a property): use "
                                "ltl_property for requirements")
            if kind in ("ltl_property", "constraint", "property"):
                foreign = sorted(lts.alphabet - env_alpha)
                if foreign:
                    warnings.append(f"{kind} {sname}: actions {', '.join(foreign)} are not in the "
                                    "environment alphabet; they become free moves of the "
                                    "safety automaton")
            safety.append(lts)
        plant = lts_ops.compose(machines + safety, name)
        plant = self._apply_prefixes(plant, comp.prefixes - {"property"}, comp.tree)
        plant = LTS(name, plant.alphabet, plant.trans, plant.initial)
        self._check_plant(comp, plant)
        controllable = self._controllable(cspec, plant, warnings)
        assumptions = [self._goal(n, w, "assumption") for n, w in self._names(cspec, "assumption")]
        guarantees = [self._goal(n, w, "liveness") for n, w in self._names(cspec, "liveness")]
        fluents = {}
        for g in assumptions + guarantees:
            for fname in _formula_fluents(g.formula):
                fluents[fname] = self.fluents[fname]
        for fl in fluents.values():
            foreign = sorted((fl.initiating | fl.terminating) - plant.alphabet)
            if foreign:
                warnings.append(f"fluent {fl.name}: actions {', '.join(foreign)} are not in the "
                                "plant alphabet; the fluent automaton performs them alone, as a "
                                "free (uncontrollable unless listed) move in every state")
        self.warnings += [w for w in warnings if w not in self.warnings]
        return SynthesisProblem(name, plant, controllable, assumptions, guarantees, fluents,
                                [n for n, _ in safety_names], warnings)

    def _check_spec_keys(self, cspec: ControllerSpec) -> None:
        for key in cspec.entries:
            if key in SUPPORTED_SPEC_KEYS:
                continue
            line = cspec.entry_lines[key]
            if key in UNSUPPORTED_SPEC_KEYS:
                why = f"the controllerSpec key '{key}' is not supported by iterplan"
            else:
                why = f"unknown controllerSpec key '{key}' (MTSA: Controller symbol expected)"
            raise FspError(f"{why}; supported: {', '.join(SUPPORTED_SPEC_KEYS)}; not supported: "
                           f"{', '.join(UNSUPPORTED_SPEC_KEYS)}", line, None, self.filename)
        if "controllable" not in cspec.entries:
            raise FspError(f"controllerSpec {cspec.name} has no controllable set (MTSA throws a "
                           "NullPointerException)", cspec.line, None, self.filename)

    def _check_plant(self, comp: Composite, plant: LTS) -> None:
        if lts_ops.has_tau(plant):
            raise self._err(comp.tree, f"the plant of {comp.name} has tau (hidden) moves: "
                                       f"{NONDET_MESSAGE}")
        if not lts_ops.is_deterministic(plant):
            for s, row in enumerate(plant.trans):
                for a, t in row.items():
                    if len(t) > 1:
                        raise self._err(comp.tree, f"the plant of {comp.name} is nondeterministic "
                                                   f"(state {s} has {len(t)} '{a}' moves): "
                                                   f"{NONDET_MESSAGE}")

    def _names(self, cspec: ControllerSpec, key: str) -> list[tuple[str, object]]:
        """Names listed under ``key`` (``F[1]`` becomes ``F.1``), with their trees."""
        value = cspec.entries.get(key)
        if value is None:
            return []
        if not isinstance(value, Tree) or value.data != "set_literal":
            raise FspError(f"{key} = {{...}} expected in controllerSpec {cspec.name}",
                           cspec.entry_lines[key], None, self.filename)
        names = []
        for item in value.children:
            head = item.children[0]
            if isinstance(head, Tree) and head.data == "set_name":
                idx = [str(self.scope.eval(c.children[0], {})) for c in item.children[1:]
                       if isinstance(c, Tree) and c.data == "index_value"]
                names.append((".".join([str(head.children[0])] + idx), head.children[0]))
            else:
                label = self.scope.labels(item, {})
                if key in ("liveness", "assumption"):
                    raise self._err(item, "Liveness goals and assumptions may not use events. "
                                          f"Please define a fluent instead ({', '.join(label)}; "
                                          "the 2014 MTSA build says: Undefined predicate)")
                raise self._err(item, f"{key} lists names, not the action {', '.join(label)}")
        return names

    def _controllable(self, cspec, plant: LTS, warnings: list[str]) -> frozenset[str]:
        value = cspec.entries["controllable"]
        if isinstance(value, Tree) and value.data == "set_literal":
            labels = self.scope.set_labels(value, {})
        elif isinstance(value, Tree) and value.data == "spec_name":
            labels = self.scope.set_labels(Tree("set_name", [value.children[0]]), {})
        else:
            raise FspError("controllable = {...} expected", cspec.entry_lines["controllable"],
                           None, self.filename)
        missing = [a for a in labels if a not in plant.alphabet]
        if missing:
            warnings.append(f"controllable actions not in the plant: {', '.join(missing)} "
                            "(MTSA accepts them silently)")
        return frozenset(labels)

    def _goal(self, name: str, where, key: str) -> Goal:
        if name in self.fluents and key == "liveness" and name not in self.asserts:
            return Goal(name, ("fluent", name))
        if name not in self.asserts:
            if key == "assumption" and name in self.fluents:
                raise self._err(where, f"Assertion not defined [{name}]: an assumption must "
                                       "name an assert, not a fluent")
            what = "ltl_property" if name in self.ltl_properties else "name"
            raise self._err(where, f"Fluent/assertion not defined: {name}"
                                   + (" (an ltl_property cannot be a goal)"
                                      if what == "ltl_property" else ""))
        formula = self._expander().inline_assert(name, where)
        op = temporal_operator(formula)
        if op:
            raise self._err(self.asserts[name],
                            f"assert {name} is used in {key} but has the temporal operator "
                            f"{OPERATOR_TEXT[op]}: liveness and assumption formulas must be "
                            "propositional over fluents, the []<> is implicit "
                            "(MTSA: UnsupportedOperationException)")
        actions = sorted(lab for a in atoms(formula) if a[0] == "action" for lab in a[1])
        if actions:
            raise self._err(self.asserts[name],
                            "Liveness goals and assumptions may not use events. Please define a "
                            f"fluent instead (assert {name} uses {', '.join(actions)}; the 2014 "
                            f"MTSA build says: Undefined predicate: {actions[0]})")
        return Goal(name, formula)

    def finish_controller(self, name: str, controller: LTS) -> LTS:
        """What MTSA shows as ``C`` after synthesis: the controller with the
        composite's hiding applied (recomposing with the safety automata is
        trace-neutral and skipped)."""
        comp = self._controller_composite(name)
        out = self._apply_hiding(comp, controller, self._composite_env(comp))
        return LTS(name, out.alphabet, out.trans, out.initial)


def _formula_fluents(formula) -> list[str]:
    return list(dict.fromkeys(a[1] for a in atoms(formula) if a[0] == "fluent"))


def _instance_name(name: str, args: tuple) -> str:
    return name + ("(" + ",".join(map(str, args)) + ")" if args else "")


def load_spec(text: str, filename: str = "<spec>") -> Spec:
    """Parse and check an FSP spec text."""
    return Spec(text, filename)


def load_spec_file(path) -> Spec:
    """Load a spec from a file (its name is used in error messages)."""
    p = Path(path)
    return Spec(p.read_text(encoding="utf-8", errors="replace"), str(p))
