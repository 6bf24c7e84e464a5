"""`sim` and `fly` run only a controller that passes the independent check against its spec, say
which file they run, and survive a task recompiled into the same folder."""

from __future__ import annotations

import json
import traceback

import pytest
from click.testing import CliRunner

from iterplan.cli import main

from conftest import TASKS

FIRE = (TASKS / "fire_patrol.yaml").read_text()


def cli(*args, cwd=None):
    """Run the command line in process; a traceback fails the test."""
    result = CliRunner().invoke(main, [str(a) for a in args])
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        pytest.fail("".join(traceback.format_exception(result.exception)))
    return result.exit_code, result.output


@pytest.fixture
def folder(tmp_path, monkeypatch):
    """The fire patrol task compiled and synthesised into tmp/o; cwd is tmp."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "fp.yaml").write_text(FIRE)
    assert cli("compile", "fp.yaml", "-o", "o")[0] == 0
    assert cli("synth", "fp.yaml", "-o", "o")[0] == 0
    return tmp_path / "o"


def skip_photos(path):
    """Tamper with a controller: it never takes a photo (the transitions of take_photo go)."""
    doc = json.loads(path.read_text())
    c = doc["controller"]
    c["transitions"] = [t for t in c["transitions"] if t[1] != "take_photo"]
    path.write_text(json.dumps(doc))


def test_a_tampered_controller_in_the_folder_is_refused(folder):
    skip_photos(folder / "fire_patrol.controller.json")
    code, out = cli("sim", "o", "--until", "60", "-o", "r")
    assert code == 2, out
    assert "fire_patrol.controller.json: the controller fails its check against o/fire_patrol.lts" in out
    assert not (folder.parent / "r" / "events.jsonl").exists(), "nothing ran"


def test_controller_option_runs_a_minimised_controller_and_refuses_a_tampered_one(folder):
    assert cli("synth", "o/fire_patrol.lts", "--minimise", "-o", "m")[0] == 0
    code, out = cli("sim", "o", "--controller", "m/C.controller.json", "--until", "60", "-o", "r")
    assert code == 0, out
    assert "running controller m/C.controller.json (checked against o/fire_patrol.lts)" in out
    skip_photos(folder.parent / "m" / "C.controller.json")
    code, out = cli("sim", "o", "--controller", "m/C.controller.json", "--until", "60", "-o", "r2")
    assert code == 2 and "fails its check" in out, out
    code, out = cli("sim", "fp.yaml", "--controller", "m/C.controller.json", "--until", "60", "-o", "r3")
    assert code == 2 and "fails its check" in out, out


def test_sim_dir_says_which_controller_it_runs(folder):
    code, out = cli("sim", "o", "--until", "60", "-o", "r")
    assert code == 0, out
    assert "running controller o/fire_patrol.controller.json (checked against o/fire_patrol.lts)" in out


def test_sim_dir_finds_what_synth_of_the_spec_wrote(folder):
    (folder / "fire_patrol.controller.json").unlink()
    assert cli("synth", "o/fire_patrol.lts", "-o", "o")[0] == 0  # writes C.controller.json
    code, out = cli("sim", "o", "--until", "60", "-o", "r")
    assert code == 0, out
    assert "running controller o/C.controller.json" in out and "synthesised" not in out


def test_a_task_edited_and_recompiled_into_the_folder_still_runs(folder):
    edited = FIRE.replace("  fire:\n", "  fire:\n    label: smoke\n")
    (folder.parent / "fp.yaml").write_text(edited)
    assert cli("compile", "fp.yaml", "-o", "o")[0] == 0
    code, out = cli("sim", "o", "--until", "60", "-o", "r")
    assert code == 0, out
    assert "ignoring o/fire_patrol.controller.json: it was synthesised from another spec" in out
    assert "running controller r/fire_patrol.controller.json" in out


def test_a_spec_from_another_compilation_is_refused(folder):
    other = folder.parent / "other"
    (folder.parent / "fp2.yaml").write_text(FIRE.replace("  fire:\n", "  fire:\n    label: smoke\n"))
    assert cli("compile", "fp2.yaml", "-o", "other")[0] == 0
    (folder / "fire_patrol.lts").write_text((other / "fire_patrol.lts").read_text())
    code, out = cli("sim", "o", "--until", "60", "-o", "r")
    assert code == 2 and "come from different compilations" in out, out


def test_a_folder_without_its_spec_is_refused(folder):
    (folder / "fire_patrol.lts").unlink()
    code, out = cli("sim", "o", "--until", "60", "-o", "r")
    assert code == 2 and "no fire_patrol.lts, the spec to check the controller against" in out, out


def test_fly_refuses_a_tampered_controller_before_connecting(folder):
    skip_photos(folder / "fire_patrol.controller.json")
    code, out = cli("fly", "o", "--connect", "udp:127.0.0.1:9", "-o", "r")
    assert code == 2 and "fails its check" in out, out
