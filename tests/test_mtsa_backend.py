"""The MTSA backend (iterplan_compiler/synthesis/mtsa.py and the Java driver).

Tests in the first part need no MTSA jar. The conformance part runs only when
``MTSA_JAR`` points at a real jar: it replays every vector of
tests/vectors/conformance/ through the backend and compares verdicts, and controllers
by trace equivalence (docs/mtsa-semantics.md §6.4).
"""

from __future__ import annotations

import json
import os
import shutil
import zipfile
from collections import deque
from pathlib import Path

import pytest

from iterplan_compiler.lts import ERROR, LTS
from iterplan_compiler.synthesis import mtsa
from iterplan_compiler.synthesis.mtsa import (
    MtsaBackendError,
    compose_with_mtsa,
    driver_classpath,
    list_composites,
    run_mtsa,
    synthesise_with_mtsa,
)

VECTORS = Path(__file__).resolve().parent / "vectors" / "conformance"
MTSA_JAR = os.environ.get("MTSA_JAR")
needs_jar = pytest.mark.skipif(not MTSA_JAR, reason="set MTSA_JAR=/path/to/mtsa.jar to run against real MTSA")
needs_jdk = pytest.mark.skipif(not (shutil.which("java") and shutil.which("javac")), reason="no JDK on PATH")

T1 = """set Ctrl = {go, back}
ENV = (tick -> ENV | go -> B), B = (back -> ENV).
fluent AtB = <go, back>
assert G = AtB
controllerSpec Spec = { liveness = {G} controllable = {Ctrl} }
controller ||C = (ENV)~{Spec}.
"""


@pytest.fixture(autouse=True)
def _private_cache(tmp_path_factory, monkeypatch):
    # One driver cache per test session, never the user's ~/.cache.
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path_factory.getbasetemp() / "xdg-cache"))


@pytest.fixture
def spec(tmp_path) -> Path:
    p = tmp_path / "t1.lts"
    p.write_text(T1)
    return p


def _fake_jar(path: Path, manifest: str | None = None) -> Path:
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("META-INF/MANIFEST.MF", manifest or "Manifest-Version: 1.0\n")
        z.writestr("readme.txt", "not MTSA")
    return path


# --------------------------------------------------------------------------- no jar needed


def test_no_jar_is_a_clear_error(spec, monkeypatch):
    monkeypatch.delenv("MTSA_JAR", raising=False)
    with pytest.raises(MtsaBackendError) as e:
        synthesise_with_mtsa(spec, "C")
    assert "--mtsa-jar" in str(e.value) and "MTSA_JAR" in str(e.value)


def test_missing_jar_file_is_a_clear_error(spec, tmp_path, monkeypatch):
    monkeypatch.setenv("MTSA_JAR", str(tmp_path / "nope.jar"))
    with pytest.raises(MtsaBackendError, match="does not exist.*MTSA_JAR"):
        synthesise_with_mtsa(spec, "C")


def test_non_jar_file_is_rejected(spec, tmp_path):
    bogus = tmp_path / "mtsa.jar"
    bogus.write_text("hello")
    with pytest.raises(MtsaBackendError, match="not a jar"):
        synthesise_with_mtsa(spec, "C", jar=bogus)


def test_nonexistent_java_is_a_clear_error(spec, tmp_path):
    jar = _fake_jar(tmp_path / "mtsa.jar")
    with pytest.raises(MtsaBackendError, match="java not found.*JDK"):
        synthesise_with_mtsa(spec, "C", jar=jar, java=str(tmp_path / "no-such-jdk" / "java"))


def test_no_java_on_path_is_a_clear_error(spec, tmp_path, monkeypatch):
    jar = _fake_jar(tmp_path / "mtsa.jar")
    monkeypatch.setenv("PATH", str(tmp_path / "empty-bin"))
    monkeypatch.delenv("JAVA_HOME", raising=False)
    with pytest.raises(MtsaBackendError, match="not found on PATH or in JAVA_HOME"):
        synthesise_with_mtsa(spec, "C", jar=jar)


def test_missing_spec_is_a_clear_error(tmp_path):
    with pytest.raises(MtsaBackendError, match="does not exist"):
        run_mtsa(tmp_path / "missing.lts", "C", jar=_fake_jar(tmp_path / "mtsa.jar"))


def test_classpath_follows_manifest_or_lib_dir(tmp_path):
    (tmp_path / "lib").mkdir()
    _fake_jar(tmp_path / "lib" / "dep.jar")
    # Manifest naming every dependency: the JVM follows it, nothing is added.
    listed = _fake_jar(tmp_path / "a.jar", "Manifest-Version: 1.0\nClass-Path: lib/dep.jar\n")
    assert driver_classpath(listed) == [str(listed)]
    # No Class-Path: the sibling lib/*.jar are added.
    plain = _fake_jar(tmp_path / "b.jar")
    assert driver_classpath(plain) == [str(plain), str(tmp_path / "lib" / "dep.jar")]
    # A Class-Path naming a missing jar: fall back to lib/*.jar as well.
    broken = _fake_jar(tmp_path / "c.jar", "Manifest-Version: 1.0\nClass-Path: lib/gone.jar\n")
    assert str(tmp_path / "lib" / "dep.jar") in driver_classpath(broken)


def test_cache_key_depends_on_jar_and_driver(tmp_path):
    a = _fake_jar(tmp_path / "a.jar", "Manifest-Version: 1.0\nX: 1\n")
    b = _fake_jar(tmp_path / "b.jar", "Manifest-Version: 1.0\nX: 2\n")
    assert mtsa._driver_key(a) != mtsa._driver_key(b)
    assert mtsa._driver_key(a) == mtsa._driver_key(a)


@needs_jdk
def test_driver_compiles_without_mtsa_and_reports_non_mtsa_jar(spec, tmp_path):
    # The driver reaches MTSA only by reflection, so it compiles against any jar;
    # at run time a jar without MTSA classes is reported, not a stack trace.
    jar = _fake_jar(tmp_path / "other.jar")
    with pytest.raises(MtsaBackendError, match="is this an MTSA jar"):
        run_mtsa(spec, "C", jar=jar)
    cached = list((Path(os.environ["XDG_CACHE_HOME"]) / "iterplan" / "mtsa-driver").iterdir())
    assert any((d / "IterplanMtsaDriver.class").is_file() for d in cached)


# A stand-in for *current* MTSA's package layout (ltsa.lts.*, ltsa.dispatcher.*, and
# LTSInput in yet another package as in some forks). It is a few stubs written for
# this test, not MTSA code: it proves the driver's reflection copes with the layout.
MOCK_SOURCES = {
    "ltsa/lts/parser/ltsinput/LTSInput.java": """package ltsa.lts.parser.ltsinput;
public interface LTSInput { char nextChar(); char backChar(); int getMarker(); void resetMarker(); }""",
    "ltsa/lts/LTSOutput.java": """package ltsa.lts;
public interface LTSOutput { void out(String s); void outln(String s); void clearOutput(); }""",
    "ltsa/lts/LTSException.java": """package ltsa.lts;
public class LTSException extends RuntimeException {
  public Object marker;
  public LTSException(String m, Object marker) { super(m); this.marker = marker; } }""",
    "ltsa/lts/EventState.java": """package ltsa.lts;
public class EventState { int event; int next; EventState list; EventState nondet;
  public EventState(int e, int n) { event = e; next = n; } }""",
    "ltsa/lts/CompactState.java": """package ltsa.lts;
public class CompactState { public String name; public int maxStates; public String[] alphabet;
  public EventState[] states; }""",
    "ltsa/lts/CompositionExpression.java": """package ltsa.lts;
public class CompositionExpression {
  boolean makeController; boolean priorityIsLow = true; public Object goal; }""",
    "ltsa/lts/CompositeState.java": """package ltsa.lts;
public class CompositeState { public String name; public CompactState composition; public Object goal; }""",
    "ltsa/lts/LTSCompiler.java": """package ltsa.lts;
import java.util.*;
public class LTSCompiler {
  static Hashtable<String, CompositionExpression> composites = new Hashtable<>();
  ltsa.lts.parser.ltsinput.LTSInput in; LTSOutput out;
  public LTSCompiler(ltsa.lts.parser.ltsinput.LTSInput in, LTSOutput out, String dir) {
    this.in = in; this.out = out; }
  public void compile() {
    StringBuilder b = new StringBuilder();
    for (char c = in.nextChar(); c != 0; c = in.nextChar()) b.append(c);
    String src = b.toString();
    int bad = src.indexOf("SYNTAXERROR");
    if (bad >= 0) throw new LTSException("process identifier expected", Integer.valueOf(bad));
    java.util.regex.Matcher m =
        java.util.regex.Pattern.compile("(controller[ ]+)?[|][|]([A-Za-z0-9_]+)").matcher(src);
    while (m.find()) { CompositionExpression e = new CompositionExpression();
      e.makeController = m.group(1) != null; if (e.makeController) e.goal = "G";
      composites.put(m.group(2), e); }
    out.outln("Compiled: mock");
  }
  public Hashtable<String, CompositionExpression> getComposites() { return composites; }
  public CompositeState continueCompilation(String name) {
    CompositeState cs = new CompositeState(); cs.name = name; return cs; }
}""",
    "ltsa/dispatcher/TransitionSystemDispatcher.java": """package ltsa.dispatcher;
import ltsa.lts.*;
public class TransitionSystemDispatcher {
  public static void applyComposition(CompositeState cs, LTSOutput out) {
    if (cs.name.startsWith("U")) {
      out.outln("There is no controller for model " + cs.name + " for the given setting.");
      throw new RuntimeException("No controller"); }
    out.outln("Environment states: 2"); out.outln("Game states: 3");
    CompactState c = new CompactState(); c.name = cs.name; c.maxStates = 2;
    c.alphabet = new String[] {"tau", "go", "back"};
    c.states = new EventState[] {new EventState(1, 1), new EventState(2, 0)};
    cs.composition = c; }
  public static void minimise(CompositeState cs, LTSOutput out) { }
}""",
}

MOCK_SPEC = """ENV = (go -> back -> ENV).
controller ||C = (ENV)~{G}.
controller ||U = (ENV)~{G}.
||P = (ENV).
"""


@pytest.fixture(scope="module")
def mock_current_jar(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("mock-mtsa")
    src, out = root / "src", root / "classes"
    files = []
    for rel, text in MOCK_SOURCES.items():
        f = src / rel
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(text)
        files.append(str(f))
    import subprocess

    subprocess.run(["javac", "-nowarn", "-d", str(out), *files], check=True, capture_output=True)
    jar = root / "mtsa-current-layout.jar"
    with zipfile.ZipFile(jar, "w") as z:
        for f in out.rglob("*.class"):
            z.write(f, f.relative_to(out).as_posix())
    return jar


@needs_jdk
def test_driver_handles_current_package_layout(mock_current_jar, tmp_path):
    spec = tmp_path / "m.lts"
    spec.write_text(MOCK_SPEC)
    res = synthesise_with_mtsa(spec, "C", jar=mock_current_jar)
    assert res.verdict == "realizable" and res.stats["plant_states"] == 2
    assert sorted(res.controller.edges()) == [(0, "go", 1), (1, "back", 0)]
    assert res.controller.alphabet == {"go", "back"}
    run = run_mtsa(spec, "U", jar=mock_current_jar)
    assert run.verdict == "unrealizable" and run.lts is None
    assert run.mtsa_classes["compiler_class"] == "ltsa.lts.LTSCompiler"
    plain = compose_with_mtsa(spec, "P", jar=mock_current_jar)
    assert plain.kind == "process" and plain.verdict == "process"
    with pytest.raises(MtsaBackendError, match=r"no composite named NOPE.*\[C, P, U\]"):
        run_mtsa(spec, "NOPE", jar=mock_current_jar)
    assert list_composites(spec, jar=mock_current_jar) == ["C", "P", "U"]


@needs_jdk
def test_driver_reports_located_parse_errors(mock_current_jar, tmp_path):
    spec = tmp_path / "bad.lts"
    spec.write_text("ENV = (a -> ENV).\n  SYNTAXERROR\n")
    with pytest.raises(MtsaBackendError) as e:
        run_mtsa(spec, "C", jar=mock_current_jar)
    assert (e.value.line, e.value.column) == (2, 3)
    assert e.value.mtsa_message == "process identifier expected"
    assert str(e.value).startswith(f"{spec}:2:3: MTSA rejected the spec")


# --------------------------------------------------------------------------- helpers


def _expected_lts(name: str, comp: dict) -> LTS:
    trans: list[dict[str, list[int]]] = [dict() for _ in range(comp["states"])]
    for s, label, t in comp["transitions"]:
        trans[s].setdefault(label, []).append(t)
    return LTS(name, frozenset(lb for _, lb, _ in comp["transitions"]), trans)


def _walk(a: LTS, b: LTS, include_only: bool = False):
    """Synchronised BFS of two deterministic LTSs.

    Returns the first trace where the enabled-label sets differ (or, with
    ``include_only``, where ``a`` enables a label ``b`` lacks), else None.
    """
    start = (a.initial, b.initial)
    seen = {start: []}
    queue = deque([start])
    while queue:
        x, y = queue.popleft()
        ea = set() if x == ERROR else set(a.trans[x])
        eb = set() if y == ERROR else set(b.trans[y])
        if (not ea <= eb) if include_only else (ea != eb):
            return seen[(x, y)]
        for label in sorted(ea & eb):
            assert len(a.trans[x][label]) == 1 and len(b.trans[y][label]) == 1, "nondeterministic LTS"
            nxt = (a.trans[x][label][0], b.trans[y][label][0])
            if nxt not in seen:
                seen[nxt] = seen[(x, y)] + [label]
                queue.append(nxt)
    return None


def _cases():
    for exp_file in sorted(VECTORS.glob("*.expected.json")):
        exp = json.loads(exp_file.read_text())
        vec = exp_file.name[: -len(".expected.json")]
        if exp["outcome"] == "error":
            yield pytest.param(vec, None, exp, id=f"{vec}-error")
        else:
            for name in exp["composites"]:
                yield pytest.param(vec, name, exp, id=f"{vec}-{name}")


# Where the 2014 jar (lts.* layout) is known to differ from the vectors, which follow
# the current MTSA source. Each entry says why and how the difference must look.
KNOWN_2014_DIFFERENCES = {
    ("t9", "MC"): ("2014 jar initial-state bug (docs/mtsa-semantics.md §3.6): `minimal controller` "
                   "offers l|r initially instead of l", "superset"),
    ("t3", "CK"): ("2014 jar treats a `constraint` in safety as a property (no removeErrors); the "
                   "vector's verdict_2014_binary records this", "verdict_2014"),
}


def _is_2014_layout(run) -> bool:
    return run.mtsa_classes.get("compiler_class") == "lts.LTSCompiler"


def _normalise(msg: str) -> str:
    for prefix in ('Exception in thread "main" ', "ERROR "):
        if msg.startswith(prefix):
            msg = msg[len(prefix):]
    return msg.strip()


# --------------------------------------------------------------------------- real MTSA


@needs_jar
@pytest.mark.parametrize("vector, composite, exp", list(_cases()))
def test_conformance_vector(vector, composite, exp):
    spec = VECTORS / f"{vector}.lts"
    if composite is None:
        with pytest.raises(MtsaBackendError) as e:
            for name in list_composites(spec):
                run_mtsa(spec, name)
        err = e.value
        said = " ".join(filter(None, [str(err), err.mtsa_message, err.exception]))
        assert _normalise(exp["mtsa_message"]) in said
        return
    comp = exp["composites"][composite]
    run = run_mtsa(spec, composite)
    known = KNOWN_2014_DIFFERENCES.get((vector, composite)) if _is_2014_layout(run) else None
    verdict = comp["verdict"]
    if run.verdict != verdict:
        if known and known[1] == "verdict_2014" and run.verdict == comp.get("verdict_2014_binary"):
            pytest.xfail(known[0])
        pytest.fail(f"{vector} {composite}: MTSA says {run.verdict}, vector says {verdict}")
    if "transitions" not in comp:
        assert run.lts is None
        return
    assert run.lts is not None and run.lts.is_deterministic()
    expected = _expected_lts(composite, comp)
    diff = _walk(run.lts, expected)
    if diff is not None:
        if known and known[1] == "superset" and _walk(expected, run.lts, include_only=True) is None:
            pytest.xfail(f"{known[0]} (first difference after {diff})")
        pytest.fail(f"{vector} {composite}: controllers differ after trace {diff}")


@needs_jar
def test_synthesis_result_shape():
    res = synthesise_with_mtsa(VECTORS / "t2.lts", "C")
    assert res.verdict == "realizable" and res.backend == "mtsa"
    assert res.controller is not None and res.controller.is_deterministic()
    assert res.stats["plant_states"] == 2 and res.stats["game_states"] >= 2
    assert res.stats["seconds"] > 0
    assert {"go", "back"} <= set(res.controllable)
    assert any("Solving the LTS control problem" in m for m in res.messages)
    unreal = synthesise_with_mtsa(VECTORS / "t1.lts", "C")
    assert unreal.verdict == "unrealizable" and unreal.controller is None


@needs_jar
def test_minimised_controller_matches_min_composite():
    exp = json.loads((VECTORS / "firepatrol.expected.json").read_text())["composites"]["MinC"]
    via_min = compose_with_mtsa(VECTORS / "firepatrol.lts", "C", minimise=True)
    assert via_min.lts.n_states == exp["states"]
    assert _walk(via_min.lts, _expected_lts("MinC", exp)) is None
    plain = compose_with_mtsa(VECTORS / "firepatrol.lts", "MinC")
    assert plain.kind == "process" and plain.verdict == "process"


@needs_jar
def test_unknown_composite_is_refused():
    # continueCompilation would silently pick some other composite.
    with pytest.raises(MtsaBackendError, match=r"no composite named NOPE.*\[C, M, MC, MM\]"):
        run_mtsa(VECTORS / "t9.lts", "NOPE")


@needs_jar
def test_plain_composite_is_not_a_controller():
    with pytest.raises(MtsaBackendError, match="compose_with_mtsa"):
        synthesise_with_mtsa(VECTORS / "t9.lts", "MM")


@needs_jar
def test_parse_error_is_located():
    with pytest.raises(MtsaBackendError) as e:
        run_mtsa(VECTORS / "t15.lts", "C")
    assert e.value.line == 4 and "expected to end LTL expression" in e.value.mtsa_message
