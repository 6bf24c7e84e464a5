#!/usr/bin/env python3
"""Builtin synthesis time on the largest specs of MTSA's test corpus (a script, not a test).

    .venv/bin/python bench/bench_corpus_speed.py CORPUS_ROOT [--top N] [--repeat R]

CORPUS_ROOT is the extracted ``maven-root/mtsa/src/test`` of ``iTaku3/mtsa_waseda``
(docs/mtsa-corpus.md). Takes the N listed composites with the largest MTSA game
(tests/vectors/mtsa-corpus/verdicts.json) and prints, per composite, the builtin's
verdict, its game size next to MTSA's, and wall-clock seconds (best of R) for the
whole answer: parsing and elaboration, plant composition, game, ranks, controller.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from iterplan_compiler.fsp import load_spec_file  # noqa: E402
from iterplan_compiler.synthesis.api import solve_composite  # noqa: E402
from runtime.errors import IterplanError  # noqa: E402

VERDICTS = REPO / "tests" / "vectors" / "mtsa-corpus" / "verdicts.json"


def time_one(path: Path, composite: str, repeat: int):
    best, result = None, None
    for _ in range(repeat):
        started = time.perf_counter()
        try:
            result = solve_composite(load_spec_file(path), composite)
        except IterplanError as exc:
            return "refused: " + str(exc).split(": ", 1)[-1][:60], None, None
        elapsed = time.perf_counter() - started
        best = elapsed if best is None else min(best, elapsed)
    return result.verdict, (result.stats or {}).get("game_states"), best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("root")
    ap.add_argument("--top", type=int, default=8)
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args()
    entries = [e for e in json.loads(VERDICTS.read_text()) if e.get("mtsa_game_states")]
    entries.sort(key=lambda e: -e["mtsa_game_states"])
    print("| spec | composite | MTSA verdict | builtin verdict | MTSA game | builtin game | builtin s |")
    print("|---|---|---|---|---|---|---|")
    for e in entries[:args.top]:
        verdict, game, secs = time_one(Path(args.root) / e["file"], e["composite"], args.repeat)
        shown = f"{secs:.2f}" if secs is not None else "-"
        print(f"| {e['file'].split('/')[-1]} | {e['composite']} | {e['mtsa_verdict']} | {verdict} | "
              f"{e['mtsa_game_states']} | {game if game is not None else '-'} | {shown} |", flush=True)


if __name__ == "__main__":
    main()
