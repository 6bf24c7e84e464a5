"""Compare the builtin engine with current MTSA's verdicts on MTSA's own test tree.

``verdicts.json`` (see docs/mtsa-corpus.md) lists controller composites of the
``maven-root/mtsa/src/test/`` tree of the MTSA source with the verdict current
MTSA gives each. ``builtin_verdict`` answers one of them with the builtin front
end and engine, in a child process so that a timeout or a crash is contained;
``compare`` runs them all and classifies every composite:

* ``same``      the builtin gives MTSA's verdict;
* ``different`` the builtin gives the other verdict (a silent wrong answer: must be 0);
* ``refused``   the builtin refuses the spec (exit 2, a located message);
* ``timeout`` / ``crash``  the builtin did not answer in time / raised something else.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

# MTSA's verdict words, per composite prefix, mapped to the builtin's.
_BUILTIN_WORDS = {"realizable": "realizable", "unrealizable": "unrealizable",
                  "compatible": "realizable", "incompatible": "unrealizable",
                  "process": "realizable"}   # starenv/plant/controlled_det: MTSA built it


@dataclass
class CorpusRow:
    """The outcome of one listed composite."""

    file: str
    composite: str
    prefix: str
    mtsa: str
    builtin: str              # realizable / unrealizable / refused / timeout / crash
    message: str = ""
    seconds: float = 0.0
    game_states: int | None = None
    mtsa_game_states: int | None = None

    @property
    def outcome(self) -> str:
        if self.builtin in ("realizable", "unrealizable"):
            return "same" if self.builtin == self.mtsa else "different"
        return self.builtin


@dataclass
class CorpusReport:
    """All rows, with the counts the docs table shows."""

    rows: list[CorpusRow] = field(default_factory=list)

    def count(self, outcome: str, prefix: str | None = None) -> int:
        return sum(1 for r in self.rows if r.outcome == outcome
                   and (prefix is None or r.prefix == prefix))

    def same_game(self, prefix: str | None = None) -> tuple[int, int]:
        """(same game size as MTSA, both sizes known) over the rows with the same verdict."""
        rows = [r for r in self.rows if r.outcome == "same" and r.game_states is not None
                and r.mtsa_game_states is not None and (prefix is None or r.prefix == prefix)]
        return sum(1 for r in rows if r.game_states == r.mtsa_game_states), len(rows)

    def table(self) -> str:
        """A Markdown table: one line per prefix and a total line."""
        prefixes = sorted({r.prefix for r in self.rows})
        lines = ["| prefix | listed | same | different | refused | timeout | crash | "
                 "same game size / both known |",
                 "|---|---|---|---|---|---|---|---|"]
        for p in prefixes + [None]:
            listed = sum(1 for r in self.rows if p is None or r.prefix == p)
            cells = [self.count(o, p) for o in ("same", "different", "refused", "timeout", "crash")]
            name = p if p is not None else "**all**"
            equal, known = self.same_game(p)
            lines.append(f"| {name} | {listed} | " + " | ".join(map(str, cells))
                         + f" | {equal} / {known} |")
        return "\n".join(lines)


def _solve_one(path: str, composite: str) -> dict:
    """Run the builtin on one composite (in the child process)."""
    from runtime.errors import IterplanError

    from ..fsp import load_spec_file
    from .api import solve_composite
    from .errors import SynthesisError

    started = time.perf_counter()
    try:
        spec = load_spec_file(path)
        if composite not in spec.composites:
            return {"builtin": "refused", "message": f"no composite {composite}"}
        result = solve_composite(spec, composite)
    except (IterplanError, SynthesisError) as exc:
        return {"builtin": "refused", "message": str(exc),
                "seconds": time.perf_counter() - started}
    except RecursionError:
        return {"builtin": "crash", "message": "RecursionError"}
    except Exception:  # noqa: BLE001 - a crash is an outcome to report, not to hide
        return {"builtin": "crash", "message": traceback.format_exc(limit=3)}
    verdict = _BUILTIN_WORDS.get(result.verdict, result.verdict)
    game = (result.stats or {}).get("game_states") if result.verdict != "process" else None
    return {"builtin": verdict, "seconds": time.perf_counter() - started, "game_states": game}


def _child(conn, path, composite):
    import sys
    sys.setrecursionlimit(20000)
    conn.send(_solve_one(path, composite))
    conn.close()


def builtin_verdict(path: str, composite: str, timeout: float = 60.0) -> dict:
    """The builtin's answer for one composite, in a child process with a timeout."""
    ctx = mp.get_context("fork")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(child, path, composite))
    proc.start()
    child.close()
    if parent.poll(timeout):
        try:
            out = parent.recv()
        except EOFError:
            out = {"builtin": "crash", "message": "the child process died"}
    else:
        out = {"builtin": "timeout", "message": f"no answer in {timeout:g} s"}
    proc.kill()
    proc.join()
    return out


def load_listing(verdicts_json) -> list[dict]:
    """The entries of verdicts.json."""
    return json.loads(Path(verdicts_json).read_text())


def compare(verdicts_json, root, timeout: float = 60.0, only=None, progress=None) -> CorpusReport:
    """Answer every listed composite under ``root`` (the extracted ``src/test``)."""
    report = CorpusReport()
    for entry in load_listing(verdicts_json):
        if only is not None and not only(entry):
            continue
        path = Path(root) / entry["file"]
        if not path.is_file():
            out = {"builtin": "refused", "message": f"{path}: no such file"}
        else:
            out = builtin_verdict(str(path), entry["composite"], timeout)
        row = CorpusRow(entry["file"], entry["composite"], entry["prefix"],
                        entry["mtsa_verdict"], out["builtin"], out.get("message", ""),
                        out.get("seconds", 0.0), out.get("game_states"),
                        entry.get("mtsa_game_states"))
        report.rows.append(row)
        if progress is not None:
            progress(row)
    return report
