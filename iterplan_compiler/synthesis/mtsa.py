"""Synthesis with the user's own MTSA jar (``--backend mtsa``).

MTSA is never shipped with iterplan. The user points at a jar (``--mtsa-jar PATH``
or ``MTSA_JAR=...``); on first use we compile our small driver
(``iterplan_compiler/mtsa_driver/IterplanMtsaDriver.java``) with ``javac`` and cache
the classes under ``${XDG_CACHE_HOME:-~/.cache}/iterplan/mtsa-driver/<sha256>/``,
keyed by the jar's bytes and the driver source. The driver calls MTSA's API the way
the IDE does and writes the resulting LTS as JSON (docs/mtsa-backend.md).

Public API:
  synthesise_with_mtsa(spec, name)  controller composite -> SynthesisResult
  compose_with_mtsa(spec, name)     any composite (e.g. ``minimal ||MinC = C.``) -> MtsaRun
  run_mtsa(spec, name)              the raw, classified driver run (never raises for
                                    "unrealizable"; raises MtsaBackendError for errors)
  list_composites(spec)             composite names MTSA sees in the file
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import re
import shlex
import shutil
import subprocess
import tempfile
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from ..lts import ERROR, LTS

DRIVER_CLASS = "IterplanMtsaDriver"
DRIVER_SOURCE = Path(__file__).resolve().parent.parent / "mtsa_driver" / f"{DRIVER_CLASS}.java"
DEFAULT_TIMEOUT = 600.0

HOW_TO_POINT = (
    "point iterplan at an MTSA jar with `iterplan synth SPEC --backend mtsa --mtsa-jar PATH` "
    "or by setting MTSA_JAR=/path/to/mtsa.jar"
)

# CompositionExpression flags that make a composite a synthesis problem (both versions).
_CONTROLLER_FLAGS = frozenset({
    "makeController", "makeSyncController", "makeRTCController", "makeRTCAnalysisController",
    "isHeuristic", "isMonolithicDirector", "isControlledDet",
})
_NO_CONTROLLER = re.compile(r"There is no controller for model (\S+) for the given setting")
_NUM = {
    "plant_states": re.compile(r"^Environment states:\s*(\d+)"),
    "game_states": re.compile(r"^Game states:\s*(\d+)"),
    "analysis_ms": re.compile(r"^Analysis time:\s*(\d+)\s*ms"),
}


class MtsaBackendError(RuntimeError):
    """MTSA could not be run, or MTSA rejected the spec; ``str()`` says what to do.

    ``mtsa_message`` is MTSA's own error text when MTSA produced one; ``messages`` is
    everything MTSA printed; ``line``/``column`` locate parse errors in the spec.
    """

    def __init__(self, message: str, *, mtsa_message: str | None = None,
                 messages: list[str] | None = None, spec: str | None = None,
                 line: int | None = None, column: int | None = None,
                 exception: str | None = None):
        super().__init__(message)
        self.message = message
        self.mtsa_message = mtsa_message
        self.messages = list(messages or [])
        self.spec = spec
        self.line = line
        self.column = column
        self.exception = exception

    def __str__(self) -> str:
        where = ""
        if self.spec:
            where = self.spec + (f":{self.line}" if self.line else "") + \
                (f":{self.column}" if self.line and self.column else "") + ": "
        return where + self.message


@dataclass
class MtsaRun:
    """One classified driver run on one composite.

    ``kind``: "controller", "compatibility", "plant" or "process" (plain composite).
    ``verdict``: "realizable"/"unrealizable" for controller composites,
    "compatible"/"incompatible" for checkCompatibility, "process" for
    plain ones that MTSA built, "unrealizable" for plain ones that use an
    unrealizable controller. ``lts`` is the LTS MTSA built (None when unrealizable).
    """

    spec: str
    composite: str
    kind: str
    verdict: str
    lts: LTS | None
    messages: list[str]
    stats: dict
    controllable: frozenset[str] = frozenset()
    mtsa_classes: dict = field(default_factory=dict)
    raw: dict = field(default_factory=dict, repr=False)


@dataclass
class MtsaSynthesisResult:
    """Fallback result type, used only when ``synthesis.api.SynthesisResult`` is absent."""

    name: str
    verdict: str
    controller: LTS | None
    controllable: frozenset[str]
    stats: dict
    backend: str = "mtsa"
    messages: list[str] = field(default_factory=list)


# --------------------------------------------------------------------------- locating tools


def find_jar(jar: str | os.PathLike | None = None) -> Path:
    """The jar from the argument, else ``MTSA_JAR``; a clear error when neither works."""
    source = "--mtsa-jar"
    if jar is None or str(jar) == "":
        jar = os.environ.get("MTSA_JAR") or None
        source = "MTSA_JAR"
    if jar is None:
        raise MtsaBackendError(f"no MTSA jar given: {HOW_TO_POINT}")
    path = Path(jar).expanduser()
    if not path.is_file():
        raise MtsaBackendError(f"MTSA jar {str(path)!r} (from {source}) does not exist or is not a file; "
                               f"{HOW_TO_POINT}")
    if not zipfile.is_zipfile(path):
        raise MtsaBackendError(f"{str(path)!r} (from {source}) is not a jar file; {HOW_TO_POINT}")
    return path.resolve()


def _find_tool(name: str, explicit: str | os.PathLike | None, sibling_of: str | None = None) -> str:
    """Resolve java/javac: explicit path, else next to ``sibling_of``, JAVA_HOME, PATH."""
    if explicit is not None:
        cand = shutil.which(str(explicit))
        if cand is None:
            raise MtsaBackendError(f"{name} not found at {str(explicit)!r}; the MTSA backend needs a JDK "
                                   f"(java and javac, version 8 or later) on PATH or in JAVA_HOME")
        return cand
    candidates = []
    if sibling_of:
        candidates.append(str(Path(sibling_of).parent / name))
    if os.environ.get("JAVA_HOME"):
        candidates.append(str(Path(os.environ["JAVA_HOME"]) / "bin" / name))
    for c in candidates:
        found = shutil.which(c)
        if found:
            return found
    found = shutil.which(name)
    if found is None:
        raise MtsaBackendError(f"{name} not found on PATH or in JAVA_HOME; the MTSA backend needs a JDK "
                               f"(java and javac, version 8 or later) to run the MTSA jar")
    return found


def _manifest_class_path(jar: Path) -> list[str]:
    """Entries of the jar manifest's ``Class-Path`` (the 2014 jar lists its lib/*.jar there)."""
    try:
        with zipfile.ZipFile(jar) as z:
            text = z.read("META-INF/MANIFEST.MF").decode("utf-8", "replace")
    except (KeyError, zipfile.BadZipFile, OSError):
        return []
    text = re.sub(r"\r?\n ", "", text)  # manifest continuation lines
    m = re.search(r"^Class-Path:\s*(.*)$", text, re.M)
    return m.group(1).split() if m else []


def driver_classpath(jar: Path) -> list[str]:
    """The jar, plus its sibling lib/*.jar unless the manifest already names them all.

    The JVM follows a manifest Class-Path for jars on -cp too, so when every entry
    exists we add nothing: that is exactly the classpath ``java -jar`` would use, and
    it keeps stray duplicates (the 2014 lib/ltsa.jar holds an older lts.* copy) out.
    """
    entries = [str(jar)]
    listed = _manifest_class_path(jar)
    all_present = bool(listed) and all((jar.parent / e).exists() for e in listed)
    lib = jar.parent / "lib"
    if not all_present and lib.is_dir():
        entries += sorted(str(p) for p in lib.glob("*.jar"))
    return entries


def cache_root() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "iterplan" / "mtsa-driver"


def _driver_key(jar: Path) -> str:
    h = hashlib.sha256()
    with open(jar, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    h.update(b"\0iterplan-driver\0")
    h.update(DRIVER_SOURCE.read_bytes())
    return h.hexdigest()


def ensure_driver(jar: Path, javac: str, timeout: float = 120.0) -> Path:
    """Compile the driver against ``jar`` once; return the cached class directory."""
    if not DRIVER_SOURCE.is_file():
        raise MtsaBackendError(f"iterplan's MTSA driver source is missing ({DRIVER_SOURCE}); "
                               "reinstall iterplan")
    target = cache_root() / _driver_key(jar)
    if (target / f"{DRIVER_CLASS}.class").is_file():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    # Compile into a private directory, then rename: concurrent first uses stay safe.
    tmp = Path(tempfile.mkdtemp(prefix=".build-", dir=target.parent))
    try:
        cp = os.pathsep.join(driver_classpath(jar))
        base = [javac, "-nowarn", "-encoding", "UTF-8", "-cp", cp, "-d", str(tmp), str(DRIVER_SOURCE)]
        # --release 8 keeps the classes loadable by an older `java` than this `javac`.
        attempts = [base[:1] + ["--release", "8", "-Xlint:-options"] + base[1:], base]
        last = None
        for cmd in attempts:
            try:
                last = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
            except FileNotFoundError as e:
                raise MtsaBackendError(f"cannot run javac ({javac}): {e}; "
                                       "the MTSA backend needs a JDK") from e
            except subprocess.TimeoutExpired as e:
                raise MtsaBackendError(f"javac timed out after {timeout:.0f}s "
                                       "compiling the MTSA driver") from e
            if last.returncode == 0:
                break
        if last is None or last.returncode != 0:
            raise MtsaBackendError("javac failed to compile iterplan's MTSA driver:\n"
                                   + (last.stderr or last.stdout if last else "").strip())
        try:
            tmp.rename(target)
        except OSError:
            if not (target / f"{DRIVER_CLASS}.class").is_file():
                raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return target


# --------------------------------------------------------------------------- running


def _lts_from_json(d: dict) -> LTS:
    n = int(d["states"])
    trans: list[dict[str, list[int]]] = [dict() for _ in range(n)]
    used = set()
    for s, label, t in d["transitions"]:
        t = ERROR if t < 0 else t
        targets = trans[s].setdefault(label, [])
        if t not in targets:
            targets.append(t)
        used.add(label)
    # MTSA keeps "tau" (and "tau?") at the front of every alphabet; drop them unless used.
    alphabet = {a for a in d.get("alphabet", []) if a not in ("tau", "tau?") or a in used}
    return LTS(name=d.get("name") or "", alphabet=frozenset(alphabet | used), trans=trans,
               initial=int(d.get("initial", 0)))


def _stats(messages: list[str], seconds: float) -> dict:
    stats: dict = {"plant_states": None, "game_states": None, "seconds": seconds}
    for line in messages:
        for key, rx in _NUM.items():
            m = rx.match(line.strip())
            if m:
                stats[key] = int(m.group(1))  # last one wins: the requested composite comes last
    if stats.get("analysis_ms") is not None:
        stats["mtsa_analysis_seconds"] = stats.pop("analysis_ms") / 1000.0
    else:
        stats.pop("analysis_ms", None)
    return stats


def _kind(flags: list[str]) -> str:
    fs = set(flags)
    if fs & _CONTROLLER_FLAGS:
        return "controller"
    if "checkCompatible" in fs:
        return "compatibility"
    if "isPlant" in fs:
        return "plant"
    return "process"


def _error_from(raw: dict, spec: str, messages: list[str]) -> MtsaBackendError:
    err = raw.get("error") or {}
    msg = err.get("message")
    exc = err.get("exception")
    if err.get("type") == "mtsa":
        text = f"MTSA rejected the spec: {msg}"
    elif err.get("type") in ("unknown_composite", "driver"):
        text = msg or "MTSA driver error"
    else:
        short = (exc or "exception").rsplit(".", 1)[-1]
        text = f"MTSA failed with {exc}" + (f": {msg}" if msg else "")
        if short == "UnsupportedOperationException":
            text += " (MTSA throws this e.g. for a temporal operator inside a liveness/assumption assert)"
    return MtsaBackendError(text, mtsa_message=msg if msg is not None else exc, messages=messages,
                            spec=spec, line=err.get("line"), column=err.get("column"), exception=exc)


def _invoke_driver(spec: Path, composite: str | None, jar: Path, java: str, classes: Path,
                   timeout: float, minimise: bool, list_only: bool = False) -> tuple[dict, list[str], float]:
    cp = os.pathsep.join([str(classes)] + driver_classpath(jar))
    with tempfile.TemporaryDirectory(prefix="iterplan-mtsa-") as td:
        out = Path(td) / "result.json"
        # MTSA_JAVA_OPTS: extra JVM options, e.g. "-Xmx4g" for big games.
        opts = shlex.split(os.environ.get("MTSA_JAVA_OPTS", ""))
        cmd = [java, "-Djava.awt.headless=true", *opts, "-cp", cp, DRIVER_CLASS,
               "--spec", str(spec), "--out", str(out)]
        cmd += ["--list"] if list_only else ["--composite", composite]
        if minimise:
            cmd.append("--minimise")
        t0 = time.monotonic()
        try:
            # cwd=td: the 2014 jar writes log files into the working directory.
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=td)
        except FileNotFoundError as e:
            raise MtsaBackendError(f"cannot run java ({java}): {e}; the MTSA backend needs a JDK") from e
        except subprocess.TimeoutExpired as e:
            raise MtsaBackendError(f"MTSA did not finish within {timeout:.0f}s on {composite} "
                                   f"({spec}); raise the timeout or simplify the spec") from e
        seconds = time.monotonic() - t0
        printed = [line for line in (proc.stdout + proc.stderr).splitlines() if line.strip()]
        if not out.is_file():
            tail = "\n".join(printed[-20:])
            raise MtsaBackendError(f"the MTSA driver exited with code {proc.returncode} without a result "
                                   f"(is {jar} an MTSA jar?):\n{tail}", messages=printed)
        raw = json.loads(out.read_text(encoding="utf-8"))
    # MTSA's LTSOutput text first, then whatever it printed straight to stdout/stderr.
    return raw, list(raw.get("messages") or []) + printed, seconds


def _setup(jar, java, javac) -> tuple[Path, str, Path]:
    jar_path = find_jar(jar)
    java_exe = _find_tool("java", java)
    javac_exe = _find_tool("javac", javac, sibling_of=java_exe)
    classes = ensure_driver(jar_path, javac_exe)
    return jar_path, java_exe, classes


def list_composites(spec_path, jar=None, *, timeout: float = DEFAULT_TIMEOUT,
                    java=None, javac=None) -> list[str]:
    """Names of the composites MTSA finds in ``spec_path``."""
    spec = _spec(spec_path)
    jar_path, java_exe, classes = _setup(jar, java, javac)
    raw, messages, _ = _invoke_driver(spec, None, jar_path, java_exe, classes, timeout, False, True)
    if raw.get("status") != "ok":
        raise _error_from(raw, str(spec), messages)
    return list(raw.get("composites") or [])


def _spec(spec_path) -> Path:
    spec = Path(spec_path).expanduser()
    if not spec.is_file():
        raise MtsaBackendError(f"spec file {str(spec)!r} does not exist")
    return spec.resolve()


def run_mtsa(spec_path, composite: str, jar=None, *, timeout: float = DEFAULT_TIMEOUT,
             minimise: bool = False, java=None, javac=None) -> MtsaRun:
    """Build one composite with MTSA and classify the outcome.

    ``minimise=True`` also applies MTSA's own minimisation to the built LTS (what the
    IDE's "Minimise" does). Unrealizable is a verdict, not an error; parse errors,
    crashes and unknown composite names raise ``MtsaBackendError``.
    """
    spec = _spec(spec_path)
    jar_path, java_exe, classes = _setup(jar, java, javac)
    raw, messages, seconds = _invoke_driver(spec, composite, jar_path, java_exe, classes, timeout, minimise)
    kind = _kind(raw.get("flags") or [])
    status = raw.get("status")
    stats = _stats(messages, seconds)
    mtsa_classes = {k: raw[k] for k in ("compiler_class", "dispatcher_class") if k in raw}
    text = "\n".join(messages)

    def run(verdict: str, lts: LTS | None) -> MtsaRun:
        return MtsaRun(spec=str(spec), composite=composite, kind=kind, verdict=verdict, lts=lts,
                       messages=messages, stats=stats,
                       controllable=frozenset(raw.get("controllable") or ()),
                       mtsa_classes=mtsa_classes, raw=raw)

    err = raw.get("error") or {}
    if err.get("type") in ("unknown_composite", "driver") or status not in ("ok", "error", "no_composition"):
        raise _error_from(raw, str(spec), messages)
    # "There is no controller ..." is MTSA's unrealizable verdict: GR(1) throws after it,
    # DCS just leaves the composition empty; a composite that uses an unrealizable
    # controller fails with "Composition not controllable."
    if _NO_CONTROLLER.search(text) or "Composition not controllable" in text:
        return run("unrealizable", None)
    if re.search(r"No implementation of \S+ can be controlled", text):
        return run("unrealizable", None)
    if status == "error":
        raise _error_from(raw, str(spec), messages)
    # MTS control (a label contains '?'): "All" and "Some implementations ... can be
    # controlled" both come with a controller, so both are realizable, as the builtin
    # reports them (docs/mtsa-dialect.md); the messages keep MTSA's three-way answer.
    if kind == "compatibility":
        # checkCompatibility only reports; "NOT" marks assumptions the controller can violate.
        m = re.search(r"The assumptions are (NOT )?compatible", text)
        if m:
            lts = _lts_from_json(raw["lts"]) if raw.get("lts") else None
            return run("incompatible" if m.group(1) else "compatible", lts)
    if status == "no_composition" or raw.get("lts") is None:
        # e.g. DCS input errors are only printed messages (docs/mtsa-fsp-dialect.md §7).
        tail = "; ".join(messages[-5:])
        raise MtsaBackendError(f"MTSA built nothing for {composite}: {tail}", messages=messages,
                               spec=str(spec), mtsa_message=tail)
    lts = _lts_from_json(raw["lts"])
    return run("realizable" if kind == "controller" else "process", lts)


def compose_with_mtsa(spec_path, composite: str, jar=None, *, timeout: float = DEFAULT_TIMEOUT,
                      minimise: bool = False, java=None, javac=None) -> MtsaRun:
    """Fetch any composite, e.g. ``minimal ||MinC = C.`` to compare minimised controllers."""
    return run_mtsa(spec_path, composite, jar, timeout=timeout, minimise=minimise, java=java, javac=javac)


def _result_class():
    try:
        from .api import SynthesisResult  # written alongside; optional at import time
    except ImportError:
        return MtsaSynthesisResult
    return SynthesisResult


def _make_result(run: MtsaRun):
    cls = _result_class()
    values = {"name": run.composite, "verdict": run.verdict, "controller": run.lts,
              "controllable": run.controllable, "stats": run.stats, "backend": "mtsa",
              "messages": run.messages}
    if dataclasses.is_dataclass(cls):
        names = {f.name for f in dataclasses.fields(cls)}
        res = cls(**{k: v for k, v in values.items() if k in names})
        for k, v in values.items():
            if k not in names:
                try:
                    setattr(res, k, v)  # keep backend/messages reachable even if not fields
                except (AttributeError, dataclasses.FrozenInstanceError):
                    pass
        return res
    return cls(**values)


def synthesise_with_mtsa(spec_path, controller_name: str, jar=None, timeout: float = DEFAULT_TIMEOUT,
                         *, minimise: bool = False, java=None, javac=None):
    """Synthesise the ``controller ||NAME`` composite of ``spec_path`` with MTSA.

    Returns a SynthesisResult (verdict "realizable"/"unrealizable", controller LTS as
    MTSA stores it: not minimal unless ``minimise=True``, stats with plant_states,
    game_states, seconds). Raises MtsaBackendError for a missing jar/JDK, MTSA errors
    and for composites that are not controllers (use compose_with_mtsa for those).
    """
    run = run_mtsa(spec_path, controller_name, jar, timeout=timeout, minimise=minimise,
                   java=java, javac=javac)
    if run.kind != "controller":
        raise MtsaBackendError(f"{controller_name} is declared as a {run.kind} composite, not a "
                               f"`controller ||{controller_name}`; use compose_with_mtsa to fetch it",
                               messages=run.messages, spec=run.spec)
    return _make_result(run)
