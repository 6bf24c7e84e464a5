"""Elaboration: processes and composites of a spec -> explicit LTSs (LTSA semantics)."""

from __future__ import annotations

from ..lts import LTS
from . import lts_ops, mts
from .declarations import BUILT_KINDS, TRANSFORM_KINDS, Composite, Resolver
from .errors import FspError
from .fltl import FormulaExpander, atoms, parameter_env
from .monitor import Monitor, MonitorTooLarge, NotSafety
from .parser import maybe_label_error
from .process import ProcessBuilder, relabel_pairs
from .syntax import Token, Tree

# Above this many states an ltl_property monitor is composed on the fly instead.
MONITOR_EXPLICIT_CAP = 20000


class Elaboration:
    """Processes, composites and safety automata of a spec, built on demand and cached."""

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
        builder = ProcessBuilder(self.scope, tree, env, _instance_name(name, args),
                                 sequential=self._sequential_part)
        lts = builder.build()
        self.warnings += [w for w in builder.warnings if w not in self.warnings]
        lts = self._apply_prefixes(lts, prefixes, tree)
        self._process_cache[key] = lts
        self._end_states[key] = builder.end_state if not prefixes else None
        return lts

    def _sequential_part(self, name: str, args: tuple, where) -> tuple[LTS, int | None]:
        """A top-level process instance and its END state, for ``A; B; Q``."""
        if name not in self.processes:
            raise self._err(where, f"process definition not found- {name}")
        lts = self.process(name, args)
        return lts, self._end_states.get((name, tuple(args)))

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
            if comp.kind not in BUILT_KINDS:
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
        if comp.kind in TRANSFORM_KINDS:
            return self.transform(comp, resolve)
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
        self.refuse_maybe(machines, f"the plain composite ||{name}")
        lts = lts_ops.compose(machines, name)
        lts = self._apply_priority(comp, lts, env)
        lts = self._apply_hiding(comp, lts, env)
        lts = self._apply_prefixes(lts, comp.prefixes, comp.tree)
        if key is not None:
            self._composite_cache[key] = lts
        return lts

    def transform(self, comp: Composite, resolve: Resolver | None = None) -> LTS:
        """``starenv`` (the star model of the composed plant), ``plant`` (the plant with
        the goal fluents embedded: the game arena) and ``controlled_det`` (the controlled
        determinisation of a nondeterministic plant, marker -1 kept), as MTSA builds them."""
        machines = self.body_machines(comp.name, resolve, flatten=self.maybe_label is not None)
        maybe = mts.has_maybe(machines)
        if maybe and comp.kind != "starenv":
            raise maybe_label_error(self.maybe_label, self.filename, f"{comp.kind} ||{comp.name}")
        lts = mts.compose_mts(machines, comp.name) if maybe else lts_ops.compose(machines, comp.name)
        if lts_ops.has_tau(lts):
            raise self._err(comp.tree, f"{comp.kind} ||{comp.name}: a plant with tau (hidden) "
                                       "moves is not supported here")
        if comp.kind == "starenv":
            return lts_ops.renamed(mts.starred(lts)[0], comp.name)
        cspec = self.controller_specs[comp.goal]
        if comp.kind == "plant":
            names = [n for key in ("assumption", "liveness") for n, _ in self._names(cspec, key)]
            fluents = []
            for n in names:
                goal = self._goal(n, None, "liveness")
                for f in dict.fromkeys(a[1] for a in atoms(goal.formula) if a[0] == "fluent"):
                    if f not in [fl.name for fl in fluents]:
                        fluents.append(self.fluents[f])
            return lts_ops.compose([lts] + [lts_ops.fluent_lts(f) for f in fluents], comp.name)
        if lts_ops.is_deterministic(lts):
            return lts
        if "controllable" not in cspec.entries:
            raise self._err(comp.tree, "Controllable actions not defined. (MTSA, controlled_det "
                                       f"||{comp.name})")
        controllable = self._controllable(cspec, lts, [])
        return lts_ops.controlled_determinisation(lts, controllable)

    def refuse_maybe(self, machines, where: str) -> None:
        """Refuse MTS maybe labels outside the MTS control path: LTS composition would
        treat ``a?`` and ``a`` as different actions."""
        if self.maybe_label is not None and mts.has_maybe(machines):
            raise maybe_label_error(self.maybe_label, self.filename, where)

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
                    other.kind not in BUILT_KINDS or self._uses_controllers(other.name, seen)):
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

    def body_machines(self, name: str, resolve: Resolver | None = None,
                      flatten: bool = False) -> list[LTS]:
        """The machines of a composite's body, in order (the first one is MTSA's
        environment for controller composites). With ``flatten`` a nested plain
        composite contributes its own machines instead of their composition, as
        MTSA's ``CompositionExpression.compose`` does for ``heuristic`` composites."""
        comp = self.composites[name]
        env = self._composite_env(comp)
        body = [c for c in comp.tree.children[1:] if isinstance(c, Tree)
                and c.data in ("comp_elem", "comp_forall")]
        if not body:
            raise self._err(comp.tree, f"||{name} has no body")
        outer, self._flatten = getattr(self, "_flatten", False), flatten
        try:
            return self._elements(body[0], env, resolve)
        finally:
            self._flatten = outer

    def _apply_priority(self, comp: Composite, lts: LTS, env: dict) -> LTS:
        for c in comp.tree.children:
            if isinstance(c, Tree) and c.data in ("high_priority", "low_priority"):
                labels = frozenset(self.scope.set_labels(c.children[0], env))
                lts = lts_ops.prioritise(lts, labels, high=c.data == "high_priority")
        return lts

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
        if prefix is not None and prefix.data == "label_prefix":
            # `n[i:1..N]:P(i)`: one instance per label, the bound index visible to P's
            # arguments (LTSA's labelled process instances).
            machines = []
            for label, env2 in self.scope.labels_binding(prefix.children[0], env):
                inner = self._atom(atom, env2, resolve)
                if len(inner) > 1:
                    inner = [lts_ops.compose(inner, "(group)")]
                machines += [lts_ops.prefix_labels(m, label) for m in inner]
        else:
            machines = self._atom(atom, env, resolve)
            if (relabel is not None or prefix is not None) and len(machines) > 1:
                machines = [lts_ops.compose(machines, "(group)")]
            if prefix is not None:
                labels = self.scope.labels(prefix.children[0], env)
                machines = [lts_ops.share_labels(m, labels) for m in machines]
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
        if name in self.ltl_properties or name in self.constraints:
            # LTSA composes safety automata by name, instantiated with the actual
            # parameters (AssertDefinition.compileConstraint: the machine is `P(0)`).
            return [self.monitor(name, tuple(args))]
        if name in self.composites:
            comp = self.composites[name]
            if args:
                raise self._err(atom, f"parameters of composite {name} are not supported")
            if comp.kind not in BUILT_KINDS:
                if resolve is None:
                    raise self._err(atom, f"{name} is a {comp.kind} composite: it needs "
                                          "synthesis first (pass resolve=)")
                return [resolve(name)]
            if getattr(self, "_flatten", False):
                return self._flattened(comp, atom, resolve)
            return [self.compose(name, resolve)]
        raise self._err(atom, f"process or composite not defined: {name}")

    def _flattened(self, comp: Composite, where, resolve) -> list[LTS]:
        """The machines of nested composite ``comp`` for a heuristic (DCS) composite.
        Hiding or prefixes on it would change what DCS sees in ways not pinned
        down here (docs/mtsa-dialect-extensions.md §11), so they are refused."""
        hidden = any(isinstance(c, Tree) and c.data in ("hide", "expose") for c in comp.tree.children)
        if hidden or comp.prefixes:
            raise self._err(where, f"||{comp.name} is nested in a heuristic composite (which MTSA "
                                   "flattens into its machines) or in one over an MTS plant "
                                   "(composed as MTSs); iterplan does not support hiding or "
                                   "prefixes on such a nested composite")
        return self.body_machines(comp.name, resolve, flatten=True)

    # =================================================================== safety
    def monitor(self, name: str, args: tuple = ()) -> LTS:
        """The explicit, minimised safety automaton of ``ltl_property`` (with ERROR)
        or ``constraint`` (ERROR transitions removed: it blocks, as in the current
        MTSA source), its parameters bound to ``args`` (else their defaults)."""
        key = (name, tuple(args))
        if key not in self._monitor_cache:
            lts = self.lazy_monitor(name, args).to_lts()
            # MTSA minimises its safety automata; the minimal DFA keeps plant sizes equal.
            self._monitor_cache[key] = lts_ops.minimise(lts)
        return self._monitor_cache[key]

    def lazy_monitor(self, name: str, args: tuple = ()) -> Monitor:
        """The same automaton as ``monitor(name, args)`` before minimisation, built on demand."""
        is_constraint = name in self.constraints and name not in self.ltl_properties
        tree = self.constraints[name] if is_constraint else self.ltl_properties[name]
        env = parameter_env(self.scope, tree, args, tree)
        ext: list[str] = []
        formula_tree = None
        for c in tree.children[1:]:
            if isinstance(c, Tree) and c.data == "params":
                continue
            if isinstance(c, Tree) and c.data == "alph_ext":
                ext = self.scope.set_labels(c.children[0], env)
            else:
                formula_tree = c
        formula = self._expander().expand(formula_tree, env)
        shown = name + ("(" + ",".join(map(str, args)) + ")" if args else "")
        try:
            return Monitor(shown, formula, self.fluents, ext,
                           blocking=is_constraint)
        except NotSafety as exc:
            why = f" ({exc.args[1]})" if len(exc.args) > 1 else ""
            raise self._err(tree, f"LTL constraint must be safety: {name}{why}") from None
        except ValueError as exc:
            raise self._err(tree, str(exc)) from None

    def _plant_monitor(self, name: str, warnings: list[str]):
        """Explicit minimised monitor when it is small (MTSA-identical plant sizes),
        else the on-the-fly monitor (same traces, only reachable pairs built)."""
        if (name, ()) in self._monitor_cache:
            return self._monitor_cache[(name, ())]
        lazy = self.lazy_monitor(name)
        try:
            lts = lazy.to_lts(cap=MONITOR_EXPLICIT_CAP)
        except MonitorTooLarge:
            warnings.append(f"monitor {name} has more than {MONITOR_EXPLICIT_CAP} states; it is "
                            "composed on the fly and not minimised, so the plant's state count "
                            "may differ from MTSA's (same traces)")
            return self.lazy_monitor(name)
        self._monitor_cache[(name, ())] = lts_ops.minimise(lts)
        return self._monitor_cache[(name, ())]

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


def _instance_name(name: str, args: tuple) -> str:
    return name + ("(" + ",".join(map(str, args)) + ")" if args else "")
