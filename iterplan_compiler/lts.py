"""Plain data shared by the FSP front end, the GR(1) engine and the checker.

An LTS is explicit: states are 0..n-1, state 0 is initial unless ``initial`` says
otherwise, and ``ERROR`` (-1) is the single LTSA error state, which has no
successors. Transitions are kept per state as ``{label: [targets]}`` so that a
nondeterministic process can be represented (and refused where MTSA refuses it).
"""

from __future__ import annotations

from dataclasses import dataclass, field

ERROR = -1
TAU = "tau"


@dataclass
class LTS:
    """A labelled transition system over an explicit alphabet."""

    name: str
    alphabet: frozenset[str]
    trans: list[dict[str, list[int]]]
    initial: int = 0

    @property
    def n_states(self) -> int:
        """Number of states, ERROR excluded."""
        return len(self.trans)

    def edges(self):
        """Yield every transition as ``(source, label, target)``."""
        for s, out in enumerate(self.trans):
            for label, targets in out.items():
                for t in targets:
                    yield s, label, t

    def is_deterministic(self) -> bool:
        """True when no state has two targets for one label and no tau moves."""
        return all(
            len(ts) == 1 and label != TAU for out in self.trans for label, ts in out.items()
        )


@dataclass(frozen=True)
class Fluent:
    """``fluent NAME = <initiating, terminating> initially v`` after expansion."""

    name: str
    initiating: frozenset[str]
    terminating: frozenset[str]
    initially: bool = False


# Propositional formulas over fluents (liveness and assumption asserts) are tuples:
#   ("true",) ("false",) ("fluent", name) ("not", f) ("and", f, g) ("or", f, g)
#   ("implies", f, g) ("iff", f, g)
Formula = tuple


@dataclass
class Goal:
    """One GR(1) assumption or guarantee: []<> formula, named as in the spec."""

    name: str
    formula: Formula


@dataclass
class SynthesisProblem:
    """What a ``controller ||C = (E)~{S}.`` composite asks, ready for a game solver.

    ``plant`` is E composed with every safety item of S (reachable part; it may
    reach ERROR). ``fluents`` holds every fluent the goal formulas mention. The
    goal lists keep the spec order, which MTSA's controller depends on.
    """

    name: str
    plant: LTS
    controllable: frozenset[str]
    assumptions: list[Goal]
    guarantees: list[Goal]
    fluents: dict[str, Fluent]
    safety_names: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    # controllerSpec ``failure``: states where these hold excuse every guarantee, i.e.
    # []<>G_j is read as []<>(G_j or F) (MTSA GRRankSystem / GRGameSolver.best).
    failures: list[Goal] = field(default_factory=list)
    # controllerSpec ``marking`` on a heuristic/monolithicDirector composite: the
    # nonblocking objective of synthesis/nonblocking.py replaces the GR(1) goals.
    marking: frozenset[str] | None = None
    # MTS plants (labels with ``?``): the star steps of fsp/mts.py; the solver answers
    # All / Some / No implementations (MTS control, FM 2012).
    star_actions: frozenset[str] | None = None
    # Plant-side marker actions (controlled determinisation's ``-1``) that MTSA closes
    # the controller under (TraceInclusionClosure): hidden in the shown controller.
    closure_actions: frozenset[str] = frozenset()
    # controllerSpec ``permissive``: the controller also shows the winning but rank-worse
    # controllable moves, relabelled ``#w#_a`` (same verdict).
    permissive: bool = False
    # controllerSpec ``lazyness = N``: MTSA's LazyGRGameSolver strategy (same ranks and
    # verdict; up to N rank-worse winning controllable moves in a row between guarantees).
    lazyness: int = 0
