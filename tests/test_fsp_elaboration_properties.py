"""Property test: FSP elaboration checked against an independent direct expansion.

Hypothesis draws small FSP programs with a local process indexed over a range or over a
set of bracketed numbers (the MEDICAL5 class), `when` guards, index arithmetic (Java
integer semantics), label sets, bound prefixes ``go[k:R]`` and references that leave
the declared index domain (LTSA: ERROR). The test renders each program as FSP text and,
separately, expands it directly in Python from the same abstract description; the LTS
the front end builds must be strongly bisimilar to the direct expansion and have the
same alphabet.
"""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from iterplan_compiler.fsp import load_spec
from iterplan_compiler.lts import ERROR, TAU

# ------------------------------------------------------------------ expressions
# An expression is ("int", c) | ("var",) | ("const",) | (op, e1, e2) with op in + - * %.
# ("const",) is the spec constant K. Guards: ("cmp", op, e1, e2) | ("and", g, h) |
# ("or", g, h) | ("not", g) | ("true",).


def jdiv_mod(a: int, b: int) -> int:
    """Java's % (truncating)."""
    return a - b * int(a / b)


def ev(e, i: int, k: int) -> int:
    tag = e[0]
    if tag == "int":
        return e[1]
    if tag == "var":
        return i
    if tag == "const":
        return k
    a, b = ev(e[1], i, k), ev(e[2], i, k)
    if tag == "+":
        return a + b
    if tag == "-":
        return a - b
    if tag == "*":
        return a * b
    return jdiv_mod(a, b)          # "%", divisor kept non-zero by construction


def show(e) -> str:
    tag = e[0]
    if tag == "int":
        return str(e[1])
    if tag == "var":
        return "i"
    if tag == "const":
        return "K"
    return f"({show(e[1])} {tag} {show(e[2])})"


def holds(g, i: int, k: int) -> bool:
    tag = g[0]
    if tag == "true":
        return True
    if tag == "not":
        return not holds(g[1], i, k)
    if tag == "and":
        return holds(g[1], i, k) and holds(g[2], i, k)
    if tag == "or":
        return holds(g[1], i, k) or holds(g[2], i, k)
    _, op, a, b = g
    x, y = ev(a, i, k), ev(b, i, k)
    return {"==": x == y, "!=": x != y, "<": x < y, "<=": x <= y, ">": x > y, ">=": x >= y}[op]


def show_guard(g) -> str:
    tag = g[0]
    if tag == "not":
        return f"!({show_guard(g[1])})"
    if tag in ("and", "or"):
        sym = "&&" if tag == "and" else "||"
        return f"({show_guard(g[1])} {sym} {show_guard(g[2])})"
    _, op, a, b = g
    return f"({show(a)} {op} {show(b)})"


leaf = st.one_of(st.builds(lambda c: ("int", c), st.integers(0, 3)), st.just(("var",)),
                 st.just(("const",)))


def _binary(children):
    return st.one_of(
        st.tuples(st.sampled_from(["+", "-", "*"]), children, children),
        st.tuples(st.just("%"), children, st.builds(lambda c: ("int", c), st.integers(1, 4))),
    )


exprs = st.recursive(leaf, _binary, max_leaves=4)
comparisons = st.tuples(st.just("cmp"), st.sampled_from(["==", "!=", "<", "<=", ">", ">="]),
                        exprs, exprs)
guards = st.recursive(
    comparisons,
    lambda g: st.one_of(st.tuples(st.just("and"), g, g), st.tuples(st.just("or"), g, g),
                        st.tuples(st.just("not"), g)),
    max_leaves=3,
)

# A branch: (guard or None, [label stems], index expr or None, target expr or None = STOP)
branches = st.tuples(
    st.one_of(st.none(), guards),
    st.lists(st.sampled_from(["a", "b", "c"]), min_size=1, max_size=2, unique=True),
    st.one_of(st.none(), exprs),
    st.one_of(st.none(), exprs),
)


@st.composite
def programs(draw):
    n = draw(st.integers(0, 3))                          # range R = 0..N
    k = draw(st.integers(0, 3))                          # const K
    over_set = draw(st.booleans())
    if over_set:                                         # set S = {[v], ...}: MEDICAL5 class
        domain = draw(st.lists(st.integers(0, 4), min_size=1, max_size=4, unique=True))
    else:
        domain = list(range(n + 1))
    body = draw(st.lists(branches, min_size=1, max_size=3))
    start = draw(st.sampled_from(["alias", "prefix", "bound"]))
    init = draw(st.integers(0, 4))
    return {"n": n, "k": k, "over_set": over_set, "domain": domain, "body": body,
            "start": start, "init": init}


# ------------------------------------------------------------------- rendering
def render(prog) -> str:
    lines = [f"const N = {prog['n']}", f"const K = {prog['k']}", "range R = 0..N"]
    if prog["over_set"]:
        lines.append("set S = {" + ", ".join(f"[{v}]" for v in prog["domain"]) + "}")
    dom = "S" if prog["over_set"] else "R"
    start = {"alias": f"P = Q[{prog['init']}]",
             "prefix": f"P = (start -> Q[{prog['init']}])",
             "bound": "P = (go[j:R] -> Q[j])"}[prog["start"]]
    choices = []
    for guard, stems, index, target in prog["body"]:
        labels = [s + (f"[{show(index)}]" if index is not None else "") for s in stems]
        label = labels[0] if len(labels) == 1 else "{" + ", ".join(labels) + "}"
        rest = f"Q[{show(target)}]" if target is not None else "STOP"
        when = f"when {show_guard(guard)} " if guard is not None else ""
        choices.append(f"{when}{label} -> {rest}")
    lines.append(f"{start},\nQ[i:{dom}] = ({' | '.join(choices)}).")
    return "\n".join(lines)


# ----------------------------------------------------------- direct expansion
def expand(prog):
    """(initial node, {node: {label: {targets}}}, alphabet), written from the description."""
    k, domain = prog["k"], prog["domain"]
    graph: dict = {"STOP": {}}
    alphabet: set[str] = set()

    def node_of(i):
        return ("Q", i) if i in domain else ERROR

    for i in domain:
        out: dict = {}
        for guard, stems, index, target in prog["body"]:
            if guard is not None and not holds(guard, i, k):
                continue
            dest = node_of(ev(target, i, k)) if target is not None else "STOP"
            for s in stems:
                label = s + (f".{ev(index, i, k)}" if index is not None else "")
                out.setdefault(label, set()).add(dest)
                alphabet.add(label)
        graph[("Q", i)] = out
    start = prog["start"]
    if start == "alias":
        init = node_of(prog["init"])
        if init == ERROR:       # LTSA: an ERROR-initial process is 0 -tau-> ERROR
            graph["P"] = {TAU: {ERROR}}
            return "P", graph, alphabet
        return init, graph, alphabet
    if start == "prefix":
        graph["P"] = {"start": {node_of(prog["init"])}}
        alphabet.add("start")
    else:
        graph["P"] = {}
        for j in range(prog["n"] + 1):
            graph["P"].setdefault(f"go.{j}", set()).add(node_of(j))
            alphabet.add(f"go.{j}")
    return "P", graph, alphabet


# ------------------------------------------------------------ bisimulation
def bisimilar(g1, init1, g2, init2) -> bool:
    """Strong bisimilarity of two finite graphs {node: {label: {targets}}} (ERROR is a
    node with no moves), by naive partition refinement over their disjoint union."""
    nodes = [(1, n) for n in g1] + [(2, n) for n in g2] + [(1, ERROR), (2, ERROR)]
    succ = {}
    for tag, g in ((1, g1), (2, g2)):
        for n, out in g.items():
            succ[(tag, n)] = {a: {(tag, t) for t in ts} for a, ts in out.items()}
        succ[(tag, ERROR)] = {}
    block = {n: (n[1] == ERROR) for n in nodes}
    while True:
        sig = {n: (block[n], frozenset((a, frozenset(block[t] for t in ts))
                                       for a, ts in succ[n].items())) for n in nodes}
        ids: dict = {}
        new = {n: ids.setdefault(sig[n], len(ids)) for n in nodes}
        if len(set(new.values())) == len(set(block.values())):
            return new[(1, init1)] == new[(2, init2)]
        block = new


def as_graph(lts):
    g = {s: {a: set(ts) for a, ts in row.items()} for s, row in enumerate(lts.trans)}
    return g, lts.initial


@settings(max_examples=300, deadline=None)
@given(programs())
def test_elaboration_matches_direct_expansion(prog):
    text = render(prog)
    lts = load_spec(text).process("P")
    init, graph, alphabet = expand(prog)
    got, got_init = as_graph(lts)
    assert lts.alphabet == alphabet, text
    assert bisimilar(got, got_init, graph, init), text


def test_the_direct_expansion_can_tell_a_wrong_elaboration():
    # The checker itself: the MEDICAL5 bug (set labels left as strings, so Q[0] is ERROR)
    # is not bisimilar to the right expansion.
    prog = {"n": 0, "k": 0, "over_set": True, "domain": [1, 0], "start": "prefix", "init": 0,
            "body": [(("cmp", "==", ("var",), ("int", 0)), ["go"], None, ("int", 1)),
                     (("cmp", "==", ("var",), ("int", 1)), ["done"], None, None)]}
    init, graph, _ = expand(prog)
    wrong = {"P": {"start": {ERROR}}}
    assert not bisimilar(wrong, "P", graph, init)
    got, got_init = as_graph(load_spec(render(prog)).process("P"))
    assert bisimilar(got, got_init, graph, init)
