"""Coverage-guided fuzzing (atheris, libFuzzer) of the FSP front end: spec text -> parsed spec.

    .venv/bin/pip install atheris
    .venv/bin/python fuzz/fuzz_fsp_parser.py -runs=100000 fuzz/corpus_fsp

Every input must end in a spec or an ``IterplanError`` (``FspError``: a located
message, exit code 2); anything else is a crash libFuzzer reports with the
input. The seed corpus is the golden specs of the shipped tasks.
"""

from __future__ import annotations

import sys

import atheris

with atheris.instrument_imports():
    from iterplan_compiler.fsp import load_spec
    from runtime.errors import IterplanError


def test_one_input(data: bytes) -> None:
    """One fuzzed spec."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        return
    try:
        load_spec(text, "fuzz.lts")
    except IterplanError:
        pass


if __name__ == "__main__":
    atheris.Setup(sys.argv, test_one_input)
    atheris.Fuzz()
