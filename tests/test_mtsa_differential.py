"""The builtin engine against MTSA itself on specs that are not in this
repository: random small controller problems, generated here, solved by both.

Runs only where a jar is given (``MTSA_JAR=/path/to/mtsa.jar``); each spec costs
one JVM start. The vectors in tests/vectors/conformance are checked elsewhere.
"""

from __future__ import annotations

import os
import random

import pytest

from iterplan_compiler.fsp import load_spec
from iterplan_compiler.synthesis.api import solve
from iterplan_compiler.synthesis.minimise import minimise, trace_equivalent

pytestmark = pytest.mark.skipif(not os.environ.get("MTSA_JAR"), reason="MTSA_JAR is not set")

N_SPECS = int(os.environ.get("ITERPLAN_DIFF_SPECS", "40"))


def random_spec(seed: int) -> str:
    """A random deterministic environment, controllable set, fluents, goals and a safety property."""
    rng = random.Random(seed)
    labels = ["a", "b", "c", "d", "u", "v"]
    n = rng.randint(2, 5)
    lines = []
    for s in range(n):
        k = rng.randint(1, 3)
        choices = rng.sample(labels, k)
        body = " | ".join(f"{a} -> S{rng.randrange(n)}" for a in choices)
        lines.append(f"S{s} = ({body})")
    env = "ENV = S0,\n  " + ",\n  ".join(lines) + "."
    used = sorted({a for line in lines for a in labels if f"{a} ->" in line})
    ctrl = [a for a in used if a in "abcd" and rng.random() < 0.7] or used[:1]
    f1, f2 = rng.sample(used, 2) if len(used) >= 2 else (used[0], used[0])
    rest = [a for a in used if a != f1] or [f2]
    text = [f"set Ctrl = {{{', '.join(ctrl)}}}", env,
            f"fluent F = <{f1}, {{{', '.join(rest)}}}>",
            f"fluent G = <{used[-1]}, {{{', '.join(x for x in used if x != used[-1]) or 'zz'}}}>",
            "assert GOAL = F"]
    spec_items = []
    if rng.random() < 0.5:
        text.append("assert ASM = !G")
        spec_items.append("    assumption = {ASM}")
    if rng.random() < 0.5:
        p, q = rng.choice(used), rng.choice(used)
        text.append(f"ltl_property P = []({p} -> (!{q} W F))")
        spec_items.insert(0, "    safety = {P}")
    spec_items.append("    liveness = {GOAL}")
    spec_items.append("    controllable = {Ctrl}")
    text.append("controllerSpec S = {\n" + "\n".join(spec_items) + "\n}")
    text.append("controller ||C = (ENV)~{S}.")
    return "\n".join(text) + "\n"


@pytest.mark.parametrize("seed", range(N_SPECS))
def test_builtin_agrees_with_mtsa(tmp_path, seed):
    from iterplan_compiler.synthesis.mtsa import MtsaBackendError, synthesise_with_mtsa

    text = random_spec(seed)
    path = tmp_path / f"r{seed}.lts"
    path.write_text(text)
    try:
        ours = solve(load_spec(text, path.name).synthesis_problem("C"))
    except Exception as err:  # the front end refused it: MTSA must refuse it too
        with pytest.raises(MtsaBackendError):
            synthesise_with_mtsa(str(path), "C")
        pytest.skip(f"refused by both: {err}")
    theirs = synthesise_with_mtsa(str(path), "C")
    assert ours.verdict == theirs.verdict, text
    if ours.verdict == "realizable":
        a, b = minimise(ours.controller), minimise(theirs.controller)
        same, witness = trace_equivalent(a, b)
        if not same and is_2014_jar() and offers_at_most(a, b):
            # mtsa-semantics 3.6: the 2014 build starts false goal fluents in
            # their true component, so near the initial state its controller
            # offers more moves than the fixed MTSA (and iterplan) keep.
            pytest.xfail("the 2014 jar's initial-state bug (mtsa-semantics 3.6)")
        assert same, (witness, text)


def is_2014_jar() -> bool:
    """The 2014 build keeps its classes in the package `lts`, current MTSA in `ltsa.lts`."""
    import zipfile

    with zipfile.ZipFile(os.environ["MTSA_JAR"]) as z:
        return "lts/LTSCompiler.class" in z.namelist()


def offers_at_most(a, b) -> bool:
    """Every trace of deterministic LTS ``a`` is a trace of ``b``."""
    seen, todo = set(), [(a.initial, b.initial)]
    while todo:
        s, t = todo.pop()
        if (s, t) in seen:
            continue
        seen.add((s, t))
        for label, targets in a.trans[s].items():
            if label not in b.trans[t]:
                return False
            todo.append((targets[0], b.trans[t][label][0]))
    return True
