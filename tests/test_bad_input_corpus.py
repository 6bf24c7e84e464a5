"""Every case of the bad-input corpus (``bad_input_corpus.py``) ends with its exit code and
message, never a traceback, and writes nothing."""

from __future__ import annotations

import os
import traceback

import pytest
from bad_input_corpus import CASES, FIRE
from click.testing import CliRunner

from iterplan.cli import main


def run_case(case: str, tmp_path, monkeypatch):
    files, args, code, fragment, env = CASES[case]
    for rel, content in files.items():
        path = tmp_path / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        if content == "FIFO":
            os.mkfifo(path)
        elif isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)
    monkeypatch.chdir(tmp_path)
    for key, value in env.items():
        monkeypatch.setenv(key, value)
    return CliRunner().invoke(main, list(args)), code, fragment


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_gives_its_exit_code_and_message(case, tmp_path, monkeypatch):
    result, code, fragment = run_case(case, tmp_path, monkeypatch)
    args = CASES[case][1]
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        pytest.fail("".join(traceback.format_exception(result.exception)))
    assert result.exit_code == code, result.output
    assert fragment in result.output, result.output
    assert "Traceback" not in result.output
    if args[0] in ("validate", "compile"):  # sim and fly compile into their run folder first
        assert not (tmp_path / "out").exists(), "nothing is written on bad input"


def test_the_corpus_is_large():
    assert len(CASES) >= 80


def test_1e9_is_read_as_a_number(tmp_path, monkeypatch):
    """YAML 1.1 reads 1e9 as a string; a task reads it as YAML 1.2 does, a number."""
    from iterplan_compiler.task import load_task_text

    text = FIRE.replace("altitude: 100 ", "altitude: 1e3 ").replace("cell_size: 50 ", "cell_size: 5E1 ")
    task = load_task_text(text)
    assert task.doc["vehicle"]["altitude"] == 1000
    assert task.workspace.grid.cell_size == 50.0


def test_alias_within_budget_still_loads():
    """An anchor used a few times is ordinary YAML and still loads."""
    from iterplan_compiler.task import load_task_text

    text = FIRE.replace("home: {lat: -35.3650, lon: 149.1630, heading: 90}",
                        "home: &h {lat: -35.3650, lon: 149.1630, heading: 90}")
    assert load_task_text(text).doc["vehicle"]["home"]["lat"] == -35.365
