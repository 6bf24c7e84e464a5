"""The builtin engine against current MTSA's verdicts on MTSA's own test tree.

Set ``ITERPLAN_MTSA_CORPUS`` to the extracted ``maven-root/mtsa/src/test`` directory of
``iTaku3/mtsa_waseda`` (docs/mtsa-corpus.md says how); ``ITERPLAN_MTSA_CORPUS_MATCH``
optionally limits the run to files whose path contains that text. The whole corpus
takes about ten minutes on one core. verdicts.json is a copy of the shared MTSA corpus verdicts.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from iterplan_compiler.synthesis.corpus import compare

ROOT = os.environ.get("ITERPLAN_MTSA_CORPUS")
MATCH = os.environ.get("ITERPLAN_MTSA_CORPUS_MATCH")
VERDICTS = Path(__file__).resolve().parent / "vectors" / "mtsa-corpus" / "verdicts.json"

pytestmark = pytest.mark.skipif(
    not ROOT or not Path(ROOT).is_dir(),
    reason="set ITERPLAN_MTSA_CORPUS=/path/to/mtsa_waseda/maven-root/mtsa/src/test "
           "(see docs/mtsa-corpus.md) to compare with MTSA's verdicts")


def test_builtin_never_gives_another_verdict_than_mtsa():
    only = (lambda e: MATCH in e["file"]) if MATCH else None
    report = compare(VERDICTS, ROOT, timeout=120.0, only=only)
    different = [r for r in report.rows if r.outcome == "different"]
    crashed = [r for r in report.rows if r.outcome in ("crash", "timeout")]
    assert not different, "\n".join(f"{r.file} {r.composite}: MTSA {r.mtsa}, builtin {r.builtin}"
                                    for r in different)
    assert not crashed, "\n".join(f"{r.file} {r.composite}: {r.outcome} {r.message}" for r in crashed)
    for r in report.rows:
        if r.outcome == "refused":
            assert r.message, f"{r.file} {r.composite}: refused without a message"
    if not MATCH:
        # The figure docs/mtsa-corpus.md reports; it may only go up.
        assert report.count("same") >= 367, report.table()


def test_the_comparison_can_tell_a_wrong_verdict(tmp_path):
    # A listing that claims MTSA's other verdict for one composite must come out "different".
    import json
    entries = [e for e in json.loads(VERDICTS.read_text())
               if e["file"].endswith("Bicileta.lts")][:1]
    assert entries
    flipped = dict(entries[0], mtsa_verdict={"realizable": "unrealizable",
                                             "unrealizable": "realizable"}[entries[0]["mtsa_verdict"]])
    listing = tmp_path / "verdicts.json"
    listing.write_text(json.dumps([flipped]))
    report = compare(listing, ROOT, timeout=120.0)
    assert [r.outcome for r in report.rows] == ["different"]
