"""Run the builtin engine on MTSA's test corpus and compare with current MTSA's verdicts.

    .venv/bin/python bench/mtsa_corpus.py CORPUS_ROOT VERDICTS_JSON [--timeout S] [--json OUT]

CORPUS_ROOT is the extracted ``maven-root/mtsa/src/test`` of ``iTaku3/mtsa_waseda``
(docs/mtsa-corpus.md says how to get it). Prints one line per composite that is not
``same`` and the Markdown table of docs/mtsa-corpus.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from iterplan_compiler.synthesis.corpus import compare  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("root")
    ap.add_argument("verdicts")
    ap.add_argument("--timeout", type=float, default=60.0)
    ap.add_argument("--json", help="write every row here")
    ap.add_argument("--match", help="only files containing this text")
    args = ap.parse_args()

    def progress(row):
        if row.outcome != "same":
            msg = row.message.strip().splitlines()[-1][:200] if row.message else ""
            print(f"{row.outcome:9} {row.prefix:18} {row.file} {row.composite}: "
                  f"mtsa {row.mtsa}, builtin {row.builtin} {msg}", flush=True)

    only = (lambda e: args.match in e["file"]) if args.match else None
    report = compare(args.verdicts, args.root, args.timeout, only=only, progress=progress)
    if args.json:
        Path(args.json).write_text(json.dumps([dataclasses.asdict(r) for r in report.rows], indent=1))
    print()
    print(report.table())


if __name__ == "__main__":
    main()
