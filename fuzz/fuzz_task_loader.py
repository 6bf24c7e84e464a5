"""Coverage-guided fuzzing (atheris, libFuzzer) of the task loader: YAML -> validated Task.

    .venv/bin/pip install atheris
    .venv/bin/python fuzz/fuzz_task_loader.py -runs=100000 fuzz/corpus_task

Every input must end in a Task or an ``IterplanError`` (the located message a user
gets, exit code 2); anything else (a traceback, a hang past libFuzzer's timeout,
memory past its rss limit) is a crash that libFuzzer reports with the input.
The seed corpus is the shipped tasks; files a fuzzed task names are looked up in
an empty temporary folder.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import atheris

with atheris.instrument_imports():
    from iterplan_compiler.task import load_task_text
    from runtime.errors import IterplanError

BASE = Path(tempfile.mkdtemp(prefix="fuzz-task-"))


def test_one_input(data: bytes) -> None:
    """One fuzzed task file."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        return  # the file reader refuses non-UTF-8 before the loader sees it
    try:
        load_task_text(text, "fuzz.yaml", BASE)
    except IterplanError:
        pass


if __name__ == "__main__":
    atheris.Setup(sys.argv, test_one_input)
    atheris.Fuzz()
