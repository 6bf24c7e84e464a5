"""Hooks run arbitrary code: loading, validating, compiling and synthesising never import them;
`sim` imports them only with --allow-hooks and says which module from which file; a hook that
raises is a clean error naming it, with the UAV in its safe state."""

from __future__ import annotations

import json
import sys
import traceback

import pytest
from click.testing import CliRunner

from iterplan.cli import main

from conftest import TASKS

FIRE = (TASKS / "fire_patrol.yaml").read_text()
HOOKED = FIRE.replace("    scenario: {cells: [[5, 1]]}   # fire at B2", "    hook: 'evil_hook:fire'")
HOOK_CODE = ("import os\n"
             "open(os.path.join(os.path.dirname(__file__), 'IMPORTED'), 'w').write('yes')\n"
             "def fire(location):\n"
             "    return location['row'] == 5 and location['col'] == 1\n"
             "def broken(location):\n"
             "    raise RuntimeError('camera offline')\n")


def cli(*args):
    result = CliRunner().invoke(main, [str(a) for a in args])
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        pytest.fail("".join(traceback.format_exception(result.exception)))
    return result.exit_code, result.output


@pytest.fixture
def hooked(tmp_path, monkeypatch):
    """A task whose fire sensor is a hook in evil_hook.py beside it; a fresh sys.path and module table."""
    assert "hook: 'evil_hook:fire'" in HOOKED
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", list(sys.path))
    monkeypatch.delitem(sys.modules, "evil_hook", raising=False)
    (tmp_path / "t.yaml").write_text(HOOKED)
    (tmp_path / "evil_hook.py").write_text(HOOK_CODE)
    yield tmp_path
    sys.modules.pop("evil_hook", None)


def test_validate_compile_and_synth_never_import_hook_code(hooked):
    assert cli("validate", "t.yaml")[0] == 0
    assert cli("compile", "t.yaml", "-o", "o")[0] == 0
    assert cli("synth", "t.yaml", "-o", "o")[0] == 0
    assert cli("check", "o/fire_patrol.lts", "--with", "o/fire_patrol.controller.json")[0] == 0
    assert not (hooked / "IMPORTED").exists()


def test_sim_refuses_hooks_without_permission(hooked):
    code, out = cli("sim", "t.yaml", "--until", "60", "-o", "r")
    assert code == 2, out
    assert "the plan calls hook code ('evil_hook:fire' (sensors.fire.hook))" in out and "--allow-hooks" in out
    assert not (hooked / "IMPORTED").exists()
    code, out = cli("fly", "t.yaml", "--connect", "udp:127.0.0.1:9", "-o", "r2")
    assert code == 2 and "--allow-hooks" in out, out
    assert not (hooked / "IMPORTED").exists()


def test_sim_with_permission_says_which_module_from_which_file(hooked):
    code, out = cli("sim", "t.yaml", "--until", "300", "-o", "r", "--allow-hooks")
    assert code == 0, out
    assert f"hook 'evil_hook:fire' (sensors.fire.hook): imported module evil_hook from {hooked / 'evil_hook.py'}" in out
    assert (hooked / "IMPORTED").exists()
    assert json.loads((hooked / "r" / "summary.json").read_text())["photos"] >= 1


def test_a_hook_that_raises_is_a_clean_error_naming_it(hooked):
    (hooked / "t.yaml").write_text(HOOKED.replace("evil_hook:fire", "evil_hook:broken"))
    code, out = cli("sim", "t.yaml", "--until", "300", "-o", "r", "--allow-hooks")
    assert code in (1, 2), out
    assert "sensor hook 'evil_hook:broken' raised RuntimeError: camera offline" in out
    events = [json.loads(line) for line in (hooked / "r" / "events.jsonl").read_text().splitlines()]
    assert any("evil_hook:broken" in str(e.get("error", "")) for e in events), "the error is logged"
    summary = json.loads((hooked / "r" / "summary.json").read_text())
    assert summary["outcome"] == "error"


def test_a_hook_that_cannot_be_imported_names_it(hooked):
    (hooked / "t.yaml").write_text(HOOKED.replace("evil_hook:fire", "evil_hook:nothere"))
    code, out = cli("sim", "t.yaml", "--until", "60", "-o", "r", "--allow-hooks")
    assert code == 2, out
    assert "sensor hook 'evil_hook:nothere': module 'evil_hook' has no attribute 'nothere'" in out
