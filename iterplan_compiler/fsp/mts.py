"""MTS (modal transition system) plants: labels with ``?`` are *maybe* transitions.

MTSA's lexer keeps ``?`` inside identifiers and ``MTSUtils.isMaybe`` reads any label
containing ``?`` as a maybe transition on the label without it. A ``controller``
composite over such a plant solves the MTS control problem (D'Ippolito, Braberman,
Piterman, Uchitel, "The modal transition system control problem", FM 2012;
docs/mtsa-dialect-extensions.md §6):

1. compose the components as MTSs (a synchronised move is maybe when any of its parts
   is maybe); the result must be deterministic;
2. star construction (``ControllerUtils.generateStarredEnvModel``): every state with
   moves gets, for each subset S of its maybe labels (not the empty one when it has no
   required move), an uncontrollable step named by the printed set (``[]``, ``[idle]``)
   into a copy whose moves are the required ones plus those of S, all required;
3. GR(1) with the star steps uncontrollable: winning means "All implementations of C
   can be controlled"; otherwise with them controllable: winning means "Some ...",
   losing "No implementation of C can be controlled".
"""

from __future__ import annotations

from itertools import combinations

from ..lts import ERROR, LTS, TAU

MAYBE_MARK = "?"


def is_maybe(label: str) -> bool:
    """MTSUtils.isMaybe: the label contains ``?``."""
    return MAYBE_MARK in label


def base(label: str) -> str:
    """The action a (maybe) label stands for."""
    return label.replace(MAYBE_MARK, "")


def has_maybe(machines) -> bool:
    """Does any machine have a maybe label in its alphabet or on a transition?"""
    return any(is_maybe(a) for m in machines for a in m.alphabet) or any(
        is_maybe(a) for m in machines for row in m.trans for a in row)


def compose_mts(machines: list[LTS], name: str) -> LTS:
    """MTS parallel composition (reachable part) over the base labels. The result
    labels a maybe move ``a?`` and a required one ``a``; its alphabet has base labels."""
    alphas = [frozenset(base(a) for a in m.alphabet) for m in machines]
    alphabet = frozenset().union(*alphas)
    owners: dict[str, list[int]] = {}
    for i, al in enumerate(alphas):
        for a in al:
            owners.setdefault(a, []).append(i)

    def moves(i: int, s: int) -> dict[str, list[tuple[int, bool]]]:
        out: dict[str, list[tuple[int, bool]]] = {}
        for label, targets in machines[i].trans[s].items():
            for t in targets:
                out.setdefault(base(label), []).append((t, is_maybe(label)))
        return out

    init = tuple(m.initial for m in machines)
    if ERROR in init:
        return LTS(name, alphabet, [], ERROR)
    index = {init: 0}
    order = [init]
    trans: list[dict[str, list[int]]] = []
    k = 0
    while k < len(order):
        state = order[k]
        k += 1
        rows = [moves(i, s) for i, s in enumerate(state)]
        out: dict[str, list[int]] = {}
        labels = {a for row in rows for a in row}
        for a in sorted(labels):
            if a == TAU:
                combos = [((i, t), m) for i, row in enumerate(rows) for t, m in row.get(TAU, [])]
                results = [(state[:i] + (t,) + state[i + 1:], mb) for (i, t), mb in combos]
            else:
                parts = owners[a]
                if any(a not in rows[i] for i in parts):
                    continue
                results = [(state, False)]
                for i in parts:
                    results = [(st[:i] + (t,) + st[i + 1:], mb or m2)
                               for st, mb in results for t, m2 in rows[i][a]]
            for st, maybe in results:
                if ERROR in st:
                    tgt = ERROR
                else:
                    tgt = index.get(st)
                    if tgt is None:
                        tgt = index[st] = len(order)
                        order.append(st)
                key = a + MAYBE_MARK if maybe else a
                lst = out.setdefault(key, [])
                if tgt not in lst:
                    lst.append(tgt)
        trans.append(out)
    return LTS(name, alphabet, trans, 0)


def nondeterministic_state(mts: LTS) -> int | None:
    """A state with two moves on one base label (or a tau move), else None."""
    for s, row in enumerate(mts.trans):
        seen: set[str] = set()
        for label, targets in row.items():
            b = base(label)
            if b == TAU or len(targets) > 1 or b in seen:
                return s
            seen.add(b)
    return None


def star_label(maybe_labels) -> str:
    """The printed form of a set of maybe labels, as MTSA names its star actions."""
    return "[" + ", ".join(sorted(maybe_labels)) + "]"


def starred(mts: LTS) -> tuple[LTS, frozenset[str]]:
    """The star model of a deterministic MTS and the set of star labels it uses."""
    n = len(mts.trans)
    trans: list[dict[str, list[int]]] = [dict() for _ in range(n)]
    stars: set[str] = set()
    for s, row in enumerate(mts.trans):
        if not row:
            continue
        required = {a: t for a, t in row.items() if not is_maybe(a)}
        maybe = {base(a): t for a, t in row.items() if is_maybe(a)}
        names = sorted(maybe)
        for size in range(len(names) + 1):
            if size == 0 and not required:
                continue
            for chosen in combinations(names, size):
                label = star_label(chosen)
                stars.add(label)
                copy = len(trans)
                trans.append({**{a: list(t) for a, t in required.items()},
                              **{a: list(maybe[a]) for a in chosen}})
                trans[s][label] = [copy]
    alphabet = frozenset(mts.alphabet | stars)
    return LTS(mts.name, alphabet, trans, mts.initial), frozenset(stars)
