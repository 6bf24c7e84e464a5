"""The ``iterplan`` group: lazy commands, one error-to-exit-code mapping, a light start-up."""

from __future__ import annotations

import importlib
import json
import subprocess
import sys
from pathlib import Path

import click
import pytest
from click.testing import CliRunner

from iterplan.cli import COMMANDS, QUICK, main
from iterplan.commands import Command
from runtime.errors import InputError, IterplanError, MissionError, UnrealizableError

REPO = Path(__file__).resolve().parents[1]
TASK = REPO / "tasks" / "fire_patrol.yaml"
HEAVY = ("pymavlink", "matplotlib", "iterplan.simulators")
COMMAND_MODULES = sorted({module for module, _, _ in COMMANDS.values()})

# Runs one command line in a fresh interpreter and prints, as JSON, its exit code
# and which of the given packages it loaded.
PROBE = """
import json, sys
from iterplan.cli import main
args, watch = json.loads(sys.argv[1]), json.loads(sys.argv[2])
try:
    main(args, prog_name="iterplan")
    code = 0
except SystemExit as exc:
    code = exc.code or 0
loaded = sorted({w for w in watch for m in sys.modules if m == w or m.startswith(w + ".")})
print("PROBE " + json.dumps({"code": code, "loaded": loaded}))
"""


def probe(args: list[str], watch, cwd: Path) -> dict:
    """Exit code and the watched packages a whole ``iterplan ARGS`` process loaded."""
    proc = subprocess.run([sys.executable, "-c", PROBE, json.dumps(args), json.dumps(list(watch))],
                          cwd=cwd, capture_output=True, text=True, timeout=120)
    lines = [line for line in proc.stdout.splitlines() if line.startswith("PROBE ")]
    assert lines, proc.stdout + proc.stderr
    return json.loads(lines[-1][len("PROBE "):])


@pytest.mark.parametrize("args", [
    ["validate", str(TASK)],
    ["compile", str(TASK), "-o", "out"],
    ["synth", str(TASK), "-o", "out"],
])
def test_compiler_commands_load_no_mavlink_plotting_or_simulators(tmp_path, args):
    result = probe(args, HEAVY, tmp_path)
    assert result["code"] == 0
    assert result["loaded"] == []


def test_synth_of_a_spec_parsed_before_does_not_load_the_parser(tmp_path, monkeypatch):
    # the parse tree comes from the disk cache, built of iterplan's own tree classes: lark (most of
    # the front end's import time) is loaded only by a parse
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.delenv("ITERPLAN_NO_CACHE", raising=False)
    first = probe(["synth", str(TASK), "-o", "out"], ["lark"], tmp_path)
    again = probe(["synth", str(TASK), "-o", "out"], ["lark"], tmp_path)
    assert first == {"code": 0, "loaded": ["lark"]}
    assert again == {"code": 0, "loaded": []}


def test_the_probe_sees_a_command_that_loads_the_simulators(tmp_path):
    # sim-vehicle is the simulator: if the probe missed it, the test above could not fail
    result = probe(["sim-vehicle", "--listen", "nonsense"], HEAVY, tmp_path)
    assert result["code"] == 2
    assert "iterplan.simulators" in result["loaded"] and "pymavlink" in result["loaded"]


def test_help_lists_every_command_and_imports_none(tmp_path):
    result = probe(["--help"], COMMAND_MODULES, tmp_path)
    assert result == {"code": 0, "loaded": []}
    out = CliRunner().invoke(main, ["--help"]).output
    for name in COMMANDS:
        assert f"  {name} " in out


def test_a_command_help_imports_only_its_own_module(tmp_path):
    result = probe(["validate", "--help"], COMMAND_MODULES, tmp_path)
    assert result == {"code": 0, "loaded": ["iterplan.commands.compile"]}


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_the_table_matches_each_command(name):
    module, attr, summary = COMMANDS[name]
    cmd = getattr(importlib.import_module(module), attr)
    assert isinstance(cmd, click.Command) and cmd.name == name
    # the short help --help shows from the table is the command's own
    for width in (40, 60, 200):
        assert click.Command(name, help=summary).get_short_help_str(width) == cmd.get_short_help_str(width)


def test_help_is_the_same_as_with_every_command_loaded():
    lazy = CliRunner().invoke(main, ["--help"], prog_name="iterplan").output
    eager = click.Group("iterplan", help=main.help, params=main.params,
                        context_settings=main.context_settings)
    for name, (module, attr, _) in COMMANDS.items():
        eager.add_command(getattr(importlib.import_module(module), attr), name)
    assert lazy == CliRunner().invoke(eager, ["--help"], prog_name="iterplan").output


def test_only_short_commands_pause_the_collector():
    assert QUICK <= set(COMMANDS)
    assert not QUICK & {"sim", "fly", "sim-vehicle", "experiment"}


def _failing(err: Exception) -> click.Group:
    group = type(main)(lazy={}, name="iterplan")

    @group.command("boom")
    def boom():
        raise err

    return group


@pytest.mark.parametrize("err, code", [
    (InputError("task.yaml:3:4: expected a number"), 2),
    (UnrealizableError("no controller"), 1),
    (MissionError("battery low"), 1),
    (IterplanError("something"), 2),
])
def test_the_group_maps_an_error_to_its_exit_code_and_message(err, code):
    res = CliRunner().invoke(_failing(err), ["boom"])
    assert res.exit_code == code
    assert res.output == f"error: {err}\n"
    assert not isinstance(res.exception, IterplanError)


def test_a_command_alone_maps_errors_the_same_way():
    @click.command("alone", cls=Command)
    def alone():
        raise InputError("bad.json: not a controller")

    res = CliRunner().invoke(alone, [])
    assert (res.exit_code, res.output) == (2, "error: bad.json: not a controller\n")


def test_other_exceptions_are_not_swallowed():
    res = CliRunner().invoke(_failing(ZeroDivisionError("bug")), ["boom"])
    assert isinstance(res.exception, ZeroDivisionError)


def test_bad_task_is_one_located_line_and_exit_2(tmp_path):
    bad = tmp_path / "task.yaml"
    bad.write_text("pattern: fire_patrol\nname: [\n")
    res = CliRunner().invoke(main, ["validate", str(bad)])
    assert res.exit_code == 2
    assert res.output.startswith(f"error: {bad}:") and res.output.count("\n") == 1
    assert "Traceback" not in res.output


def test_unknown_pattern_is_exit_2():
    res = CliRunner().invoke(main, ["patterns", "nope"])
    assert res.exit_code == 2 and "unknown pattern 'nope'" in res.output
