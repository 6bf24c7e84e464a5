"""controllerSpec -> SynthesisProblem: the plant, controllable set and goals of a
controller composite, with MTSA's checks and refusals."""

from __future__ import annotations

from ..lts import LTS, Fluent, Goal, SynthesisProblem
from . import lts_ops, mts
from .declarations import (
    NONDET_MESSAGE,
    SUPPORTED_SPEC_KEYS,
    UNSUPPORTED_SPEC_KEYS,
    Composite,
    ControllerSpec,
    Resolver,
)
from .errors import FspError
from .fltl import OPERATOR_TEXT, atoms, temporal_operator
from .parser import maybe_label_error
from .syntax import Tree


class Problems:
    """The synthesis side of a spec."""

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
        if comp.kind == "updatingController":
            raise self._err(comp.tree, f"updatingController {name} is a dynamic controller "
                                       "update: solve it with synthesis.update.solve_update "
                                       "(solve_composite does), not as a controllerSpec game")
        return comp

    def update_references(self, name: str) -> dict[str, str]:
        """The references of updatingController ``name``, checked: the four of MTSA's
        ``compose`` must be there, and each must name the right kind of definition."""
        comp = self.composites.get(name)
        if comp is None or comp.kind != "updatingController":
            raise FspError(f"updatingController not defined: {name}", None, None, self.filename)
        refs = comp.update
        for key in ("oldController", "mapping", "oldGoal", "newGoal"):
            if key not in refs:
                raise self._err(comp.tree, f"updatingController {name}: {key} = Name, expected "
                                           "(MTSA looks up all four of oldController, mapping, "
                                           "oldGoal, newGoal)")
        for key in ("oldController", "mapping"):
            if refs[key] not in self.composites:
                raise self._err(comp.tree, f"updatingController {name}: {key} = {refs[key]}: "
                                           "composite not defined")
        for key in ("oldGoal", "newGoal"):
            if refs[key] not in self.controller_specs:
                raise self._err(comp.tree, f"updatingController {name}: {key} = {refs[key]}: "
                                           "controllerSpec not defined")
        if "transition" in refs and refs["transition"] not in self.ltl_properties:
            raise self._err(comp.tree, f"updatingController {name}: transition = "
                                       f"{refs['transition']}: ltl_property not defined")
        return dict(refs)

    def property_state_formula(self, prop: str, update: str):
        """The body of ``ltl_property prop`` with its leading []s removed, as MTSA's
        update goals read it; it must then be a state formula (no X, U, W, <>)."""
        where = self.composites[update].tree
        if prop not in self.ltl_properties:
            raise self._err(where, f"updatingController {update}: safety item {prop} is not an "
                                   "ltl_property (the update reads only ltl_property bodies)")
        tree = self.ltl_properties[prop]
        body = [c for c in tree.children[1:]
                if not (isinstance(c, Tree) and c.data in ("params", "alph_ext"))][-1]
        formula = self._expander().expand(body, {})
        while formula[0] == "G":
            formula = formula[1]
        op = temporal_operator(formula)
        if op:
            raise self._err(tree, f"ltl_property {prop} used by updatingController {update}: "
                                  f"{OPERATOR_TEXT[op]} is not supported in an update goal (MTSA "
                                  "reads a state formula after removing the leading [])")
        return formula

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
        lazyness = self._lazyness(comp, cspec)
        warnings: list[str] = []
        if self.maybe_label is not None:
            leaves = self.body_machines(name, resolve, flatten=True)
            if mts.has_maybe(leaves):
                if lazyness:
                    raise self._err(comp.tree, "lazyness on an MTS plant is not supported by "
                                               "iterplan")
                return self._mts_problem(comp, cspec, leaves, warnings)
        if comp.kind == "heuristic":
            # DCS composes on the fly over the flattened components and never takes a
            # tau step (mtsa-dialect-extensions §11): same plant as dropping every tau.
            machines = [lts_ops.drop_tau(m) for m in self.body_machines(name, resolve, flatten=True)]
        else:
            machines = self.body_machines(name, resolve)
        env_alpha = frozenset().union(*(m.alphabet for m in machines))
        safety_names = self._names(cspec, "safety")
        safety = self._safety_items(safety_names, resolve, env_alpha, warnings)
        self.refuse_maybe(machines + safety, f"{comp.kind} ||{name} (its safety items)")
        plant = lts_ops.compose(machines + safety, name)
        if any(isinstance(c, Tree) and c.data in ("high_priority", "low_priority")
               for c in comp.tree.children):
            if comp.kind in ("heuristic", "monolithicDirector"):
                raise self._err(comp.tree, f"priorities on a {comp.kind} composite are not "
                                           "supported by iterplan (DCS composes on the fly)")
            plant = self._apply_priority(comp, plant, self._composite_env(comp))
        if comp.prefixes & {"deterministic", "minimal"}:
            # CompositeState.applyOperations hides *before* determinise/minimise, so the
            # plant those prefixes (and then synthesis) see has the hidden labels as tau.
            plant = self._apply_hiding(comp, plant, self._composite_env(comp))
        plant = self._apply_prefixes(plant, comp.prefixes - {"property"}, comp.tree)
        plant = LTS(name, plant.alphabet, plant.trans, plant.initial)
        controllable = self._controllable(cspec, plant, warnings) \
            if "controllable" in cspec.entries else frozenset()
        plant, closure = self._legal_plant(comp, cspec, plant, controllable, warnings)
        self._check_plant(comp, plant, self._knowledge_path(comp, cspec, plant, lazyness, warnings))
        # DCS reads an event in a heuristic goal as a fluent over the plant's actions.
        events = plant.alphabet - {"tau"} if comp.kind == "heuristic" else None
        self._event_fluents = {}
        assumptions = [self._goal(n, w, "assumption", events)
                       for n, w in self._names(cspec, "assumption")]
        guarantees = [self._goal(n, w, "liveness", events) for n, w in self._names(cspec, "liveness")]
        guarantees += self._buchi(comp, cspec, assumptions, guarantees, warnings)
        failures = self._failures(comp, cspec)
        if comp.kind == "checkCompatibility" and failures:
            # checkGRAssumptionsCompatibility: the failure-initiating actions become
            # controllable and the failures are dropped (the guarantee is FALSE anyway).
            for g in failures:
                for fname in _formula_fluents(g.formula):
                    controllable |= self._fluent(fname).initiating
            failures = []
        marking = self._marking(comp, cspec, assumptions, guarantees, warnings)
        if comp.kind == "heuristic":
            self._heuristic_goal_actions(comp, assumptions + guarantees, plant)
        fluents = self._goal_fluents(assumptions + guarantees + failures, plant, warnings)
        self.warnings += [w for w in warnings if w not in self.warnings]
        warnings = list(self.warnings)   # elaboration warnings (ERROR references) first
        return SynthesisProblem(name, plant, controllable, assumptions, guarantees, fluents,
                                [n for n, _ in safety_names], warnings, failures, marking,
                                closure_actions=closure, permissive="permissive" in cspec.entries,
                                lazyness=lazyness)

    def _safety_items(self, safety_names, resolve, env_alpha, warnings: list[str]) -> list[LTS]:
        """The automata of the controllerSpec's ``safety`` items, with MTSA's warnings."""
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
        return safety

    def _legal_plant(self, comp, cspec, plant: LTS, controllable, warnings: list[str]):
        """(plant, closure markers): MTSA's legal-controller paths for tau and nondeterministic plants."""
        name = plant.name
        closure: frozenset[str] = frozenset()
        if self._legal_path(comp, cspec, plant, tau=True):
            # "Solving the partial observability control problem." (tau in the plant)
            warnings.append(f"the plant of {name} has tau (hidden) moves: solved as MTSA does, "
                            "after its tau removal (marker -2 at the start), on the legal "
                            "controllers; the markers are hidden in the controller")
            plant = lts_ops.tau_removal(plant)
            plant = LTS(name, plant.alphabet, plant.trans, plant.initial)
            closure = frozenset({lts_ops.MU_MARKER})
        if self._legal_path(comp, cspec, plant):
            # "Solving the nondeterministic control problem. Checking for Legal LTS
            # controllers." (TransitionSystemDispatcher.synthesise, no nonblocking)
            warnings.append(f"the plant of {name} is nondeterministic: solved on its controlled "
                            "determinisation (MTSA's legal controllers); the marker step -1 is "
                            "hidden in the controller")
            plant = lts_ops.controlled_determinisation(plant, controllable)
            plant = LTS(name, plant.alphabet, plant.trans, plant.initial)
            closure = closure | {lts_ops.CONTROL_MARKER}
        return plant, closure

    def _goal_fluents(self, goals, plant: LTS, warnings: list[str]) -> dict:
        """The fluents the goals name, warning about actions outside the plant's alphabet."""
        fluents = {}
        for g in goals:
            for fname in _formula_fluents(g.formula):
                fluents[fname] = self._fluent(fname)
        for fl in fluents.values():
            foreign = sorted((fl.initiating | fl.terminating) - plant.alphabet)
            if foreign:
                warnings.append(f"fluent {fl.name}: actions {', '.join(foreign)} are not in the "
                                "plant alphabet; the fluent automaton performs them alone, as a "
                                "free (uncontrollable unless listed) move in every state")
        return fluents

    def _legal_path(self, comp: Composite, cspec: ControllerSpec, plant: LTS,
                    tau: bool = False) -> bool:
        """Does MTSA take its controlled-determinisation path (``tau``: its tau removal
        first) for this plant?"""
        if tau != lts_ops.has_tau(plant) or (not tau and lts_ops.is_deterministic(plant)):
            return False
        if comp.kind != "controller" or "nonblocking" in cspec.entries:
            return False      # NondetControlProblem / DCS / other paths: refused below
        return True

    def _mts_problem(self, comp: Composite, cspec: ControllerSpec, machines,
                     warnings: list[str]) -> SynthesisProblem:
        """The starred GR(1) problem of a controller composite over an MTS plant
        (``mts.py``); ``star_actions`` tells the solver to try All, then Some."""
        name = comp.name
        if comp.kind != "controller" or comp.prefixes:
            raise maybe_label_error(self.maybe_label, self.filename, f"{comp.kind} ||{name}"
                                    + (" with prefixes" if comp.prefixes else ""))
        if "marking" in cspec.entries:
            raise maybe_label_error(self.maybe_label, self.filename, f"||{name} with marking")
        # Safety items join the MTS composition as ordinary (all-required) machines.
        safety = [self.safety_machine(n, None, w, warnings)[1] for n, w in self._names(cspec, "safety")]
        plant = mts.compose_mts(machines + safety, name)
        bad = mts.nondeterministic_state(plant)
        if bad is not None:
            raise self._err(comp.tree, f"The domain model [{name}] must be deterministic "
                                       f"[FM-2012] (MTSA; state {bad} of the MTS plant)")
        star_plant, stars = mts.starred(plant)
        star_plant = LTS(name, star_plant.alphabet, star_plant.trans, star_plant.initial)
        controllable = self._controllable(cspec, plant, warnings) - stars
        assumptions = [self._goal(n, w, "assumption") for n, w in self._names(cspec, "assumption")]
        guarantees = [self._goal(n, w, "liveness") for n, w in self._names(cspec, "liveness")]
        failures = self._failures(comp, cspec)
        fluents = {f: self.fluents[f] for g in assumptions + guarantees + failures
                   for f in _formula_fluents(g.formula)}
        self.warnings += [w for w in warnings if w not in self.warnings]
        return SynthesisProblem(name, star_plant, controllable, assumptions, guarantees, fluents,
                                [n for n, _ in self._names(cspec, "safety")], list(self.warnings),
                                failures, star_actions=stars)

    def _marking(self, comp: Composite, cspec: ControllerSpec, assumptions, guarantees,
                 warnings: list[str]) -> frozenset[str] | None:
        """The marked actions of a heuristic/monolithicDirector composite, with MTSA's
        checks (TransitionSystemDispatcher.hcs / monolithicDirectorSynthesis); None for
        a GR(1) problem."""
        has_marking = "marking" in cspec.entries
        line = cspec.entry_lines.get("marking", cspec.line)
        where = f"(controllerSpec {cspec.name}, {comp.kind} ||{comp.name})"

        def refuse(message: str):
            raise FspError(f"{message} {where}", line, None, self.filename)

        if comp.kind == "monolithicDirector":
            if guarantees or assumptions:
                refuse("monolithic director implements a nonblocking director for marked "
                       "states, not goals and assumptions as in GR1 (MTSA leaves the "
                       "composition unchanged)")
            if not has_marking:
                refuse("monolithicDirector needs a marking = {...} set")
        elif comp.kind == "heuristic":
            if bool(guarantees) == has_marking:
                refuse("Marking or liveness requirements (only one of them) are required for "
                       "heuristic analysis.")
            if not has_marking:
                if "nonblocking" in cspec.entries:
                    refuse("a heuristic composite with liveness and nonblocking runs MTSA's "
                           "nonblocking DCS over the goal automata, which iterplan does not "
                           "implement")
                return None
            if assumptions:
                refuse("assumptions together with marking in a heuristic composite are not "
                       "supported by iterplan")
            if "nonblocking" not in cspec.entries:
                refuse("marking without nonblocking runs MTSA's blocking DCS, whose meaning "
                       "for marked states iterplan does not implement; add nonblocking")
        elif has_marking:
            warnings.append(f"marking in controllerSpec {cspec.name} is ignored by {comp.kind} "
                            f"||{comp.name} (MTSA's GR(1) path never reads it)")
            return None
        else:
            return None
        value = cspec.entries["marking"]
        if not isinstance(value, Tree) or value.data != "set_literal":
            refuse("marking = {...} expected")
        return frozenset(self.scope.set_labels(value, {}))

    def _heuristic_goal_actions(self, comp: Composite, goals, plant: LTS) -> None:
        """hcs refuses goal fluents over actions the plant does not have (it prints this
        and builds nothing), where the GR(1) path would let them move freely."""
        used = set()
        for g in goals:
            for fname in _formula_fluents(g.formula):
                fl = self._fluent(fname)
                used |= fl.initiating | fl.terminating
        missing = sorted(used - plant.alphabet - {"tau"})
        if missing:
            raise self._err(comp.tree, "Assumptions and Guarantees cant include actions that "
                                       "are not permited by the plant (MTSA, heuristic "
                                       f"||{comp.name}): {', '.join(missing)}")

    def _buchi(self, comp: Composite, cspec: ControllerSpec, assumptions, guarantees,
               warnings: list[str]) -> list[Goal]:
        """``buchi = {B}``: MTSA's BGR solver for []<>B (at most one entry). Alone, it is
        the GR(1) game with the single guarantee B (same arena, same turn rules), so
        the verdict is the same; BGR's strategy memory differs, so the controller may be
        another winning one. With other goals, or other kinds, it is refused."""
        names = self._names(cspec, "buchi")
        if not names:
            return []
        line = cspec.entry_lines["buchi"]
        if len(names) > 1:
            raise FspError(f"buchi takes at most one assert (MTSA's BGRControlProblem), "
                           f"controllerSpec {cspec.name} lists {len(names)}", line, None,
                           self.filename)
        if assumptions or guarantees or cspec.entries.get("failure"):
            raise FspError(f"buchi together with assumptions, liveness or failure is not "
                           f"supported by iterplan (controllerSpec {cspec.name}: MTSA's BGR "
                           "solver combines them)", line, None, self.filename)
        if comp.kind != "controller":
            raise FspError(f"buchi on a {comp.kind} composite is not supported by iterplan "
                           f"(controllerSpec {cspec.name})", line, None, self.filename)
        warnings.append(f"buchi: solved as the GR(1) game with the single guarantee "
                        f"{names[0][0]} (same verdict as MTSA's BGR solver; the controller may be "
                        "another winning one)")
        return [self._goal(n, w, "liveness") for n, w in names]

    def _lazyness(self, comp: Composite, cspec: ControllerSpec) -> int:
        """``lazyness = N``: MTSA's LazyGRGameSolver (LTSControllerSynthesiserImpl when
        N > 0): the same ranks and verdict, a strategy that may take N rank-worse winning
        controllable moves in a row. Only on the GR(1) path, where MTSA reads it."""
        if "lazyness" not in cspec.entries:
            return 0
        value = cspec.entries["lazyness"]
        line = cspec.entry_lines["lazyness"]
        if not (isinstance(value, Tree) and value.data == "spec_int"):
            raise FspError(f"lazyness = N (a number) expected in controllerSpec {cspec.name}",
                           line, None, self.filename)
        if comp.kind not in ("controller", "checkCompatibility") or \
                cspec.entries.get("buchi") is not None or "marking" in cspec.entries:
            raise FspError(f"lazyness on a {comp.kind} composite or with buchi/marking is not "
                           f"supported by iterplan (controllerSpec {cspec.name})", line, None,
                           self.filename)
        return int(str(value.children[0]))

    def _failures(self, comp: Composite, cspec: ControllerSpec) -> list[Goal]:
        """``failure = {A, ...}``: assert names, propositional like assumptions."""
        names = self._names(cspec, "failure")
        if not names:
            return []
        line = cspec.entry_lines["failure"]
        if comp.kind == "heuristic":
            # hcs prints this and leaves the composition null: an error, not a verdict.
            raise FspError("Failure tag is not supported for heuristic analysis. (MTSA; "
                           f"controllerSpec {cspec.name} used by heuristic ||{comp.name})",
                           line, None, self.filename)
        return [self._goal(n, w, "assumption") for n, w in names]

    def _check_spec_keys(self, cspec: ControllerSpec) -> None:
        for key, value in cspec.entries.items():
            if key in SUPPORTED_SPEC_KEYS:
                continue     # disturbances: checked per composite (``disturbances``)
            if key == "concurrencyFluents" and _empty_set(value):
                # applyLatencyHeuristic prunes only when the list is non-empty (or with
                # non_transient): an empty list leaves MTSA's GR(1) controller as it is.
                continue
            line = cspec.entry_lines[key]
            if key in UNSUPPORTED_SPEC_KEYS:
                why = f"the controllerSpec key '{key}' is not supported by iterplan"
            else:
                why = f"unknown controllerSpec key '{key}' (MTSA: Controller symbol expected)"
            raise FspError(f"{why}; supported: {', '.join(SUPPORTED_SPEC_KEYS)}; not supported: "
                           f"{', '.join(UNSUPPORTED_SPEC_KEYS)}", line, None, self.filename)
        if "controllable" not in cspec.entries and "marking" not in cspec.entries:
            raise FspError(f"controllerSpec {cspec.name} has no controllable set (MTSA throws a "
                           "NullPointerException)", cspec.line, None, self.filename)

    def disturbances(self, name: str) -> frozenset[str] | None:
        """controllerSpec ``disturbances = {..}`` of monolithicDirector composite ``name``
        (MTSA's director must act where only disturbances are uncontrollable), or None.
        Refused on other composites, whose MTSA solvers do not read it."""
        comp = self._controller_composite(name)
        cspec = self.controller_specs[comp.goal]
        value = cspec.entries.get("disturbances")
        if value is None:
            return None
        line = cspec.entry_lines["disturbances"]
        if comp.kind != "monolithicDirector":
            raise FspError(f"the controllerSpec key 'disturbances' is only supported on "
                           f"monolithicDirector composites (controllerSpec {cspec.name}, "
                           f"{comp.kind} ||{name})", line, None, self.filename)
        if not isinstance(value, Tree) or value.data != "set_literal":
            raise FspError("disturbances = {...} expected", line, None, self.filename)
        return frozenset(self.scope.set_labels(value, {}))

    def _knowledge_path(self, comp: Composite, cspec: ControllerSpec, plant: LTS, lazyness: int,
                        warnings: list[str]) -> bool:
        """Does MTSA solve this plant with NondetControlProblem ("Checking for Nonblocking
        LTS controllers": a nondeterministic, tau-free plant and ``nonblocking``)? Then
        the solver plays the knowledge game (synthesis/knowledge.py)."""
        if comp.kind != "controller" or "nonblocking" not in cspec.entries or lazyness \
                or lts_ops.has_tau(plant) or lts_ops.is_deterministic(plant):
            return False
        warnings.append(f"the plant of {comp.name} is nondeterministic and the controllerSpec "
                        "says nonblocking: solved as MTSA's NondetControlProblem, on the "
                        "knowledge (subset) game, where the controller keeps a move enabled in "
                        "every state it may be in")
        return True

    def _check_plant(self, comp: Composite, plant: LTS, nondeterministic: bool = False) -> None:
        if lts_ops.has_tau(plant):
            raise self._err(comp.tree, f"the plant of {comp.name} has tau (hidden) moves: "
                                       f"{NONDET_MESSAGE}")
        if comp.kind == "checkCompatibility" or nondeterministic:
            return   # checkGRAssumptionsCompatibility plays on the plain state graph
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

    def _fluent(self, name: str) -> Fluent:
        """A spec fluent, or the fluent of an event in a heuristic goal."""
        event_fluents = getattr(self, "_event_fluents", None) or {}
        return event_fluents[name] if name in event_fluents else self.fluents[name]

    def _event_goal(self, name: str, formula, events: frozenset[str]):
        """``formula`` with each event ``a`` replaced by MTSA's fluent ``a_a`` =
        <{a}, {*}> initially false (FormulaTransformerVisitor.generateFluentFromEvent),
        where DCS turns ``*`` into every other action of the plant
        (FormulaToMarkedLTS.populateAsterisk): ``a_a`` holds right after an ``a``."""
        def event_fluent(labels: frozenset[str]):
            if len(labels) != 1:
                raise self._err(self.asserts[name], f"assert {name}: the action set "
                                f"{{{', '.join(sorted(labels))}}} in a heuristic goal is not "
                                "supported by iterplan (MTSA makes one fluent named after the "
                                "set's text); name one action, or define a fluent")
            (label,) = labels
            if label not in events:
                raise self._err(self.asserts[name], "Assumptions and Guarantees cant include "
                                "actions that are not permited by the plant (MTSA, heuristic): "
                                f"{label}")
            fl = Fluent(f"{label}_a", frozenset([label]), frozenset(events - {label}), False)
            if self.fluents.get(fl.name, fl) != fl:
                raise self._err(self.asserts[name], f"assert {name}: the event {label} is the "
                                f"fluent {fl.name} for MTSA's DCS, which is also a fluent of "
                                "the spec with another definition")
            self._event_fluents[fl.name] = fl
            return ("fluent", fl.name)

        def walk(f):
            if f[0] == "action":
                return event_fluent(f[1])
            if f[0] in ("fluent", "true", "false"):
                return f
            return (f[0],) + tuple(walk(g) for g in f[1:])
        return walk(formula)

    def _goal(self, name: str, where, key: str, events: frozenset[str] | None = None) -> Goal:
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
        if actions and events is not None:
            return Goal(name, self._event_goal(name, formula, events))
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


def _empty_set(value) -> bool:
    """``{}`` in a controllerSpec entry."""
    return isinstance(value, Tree) and value.data == "set_literal" and \
        not [c for c in value.children if c is not None]


def _formula_fluents(formula) -> list[str]:
    return list(dict.fromkeys(a[1] for a in atoms(formula) if a[0] == "fluent"))
