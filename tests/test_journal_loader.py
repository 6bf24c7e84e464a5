"""The journal reader checks every key and bound: a corrupt journal is exit 2 naming the file and
the key, never a traceback."""

from __future__ import annotations

import json
import shutil

import pytest

from runtime import journal
from runtime.journal import JournalError

from conftest import TASKS
from runtime_helpers import prepared, sim_vehicle


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A fire patrol flown to its end on the kinematic vehicle, with its journal."""
    tmp = tmp_path_factory.mktemp("journal")
    plan, controller = prepared(TASKS / "fire_patrol.yaml", tmp / "w")
    journal.run_flight(plan, controller, sim_vehicle(plan), tmp / "run")
    return plan, controller, tmp / "run"


@pytest.fixture
def rundir(run, tmp_path):
    """A fresh copy of the run folder to corrupt."""
    dst = tmp_path / "run"
    shutil.copytree(run[2], dst)
    return dst


def edit(rundir, change):
    path = rundir / "journal.json"
    doc = json.loads(path.read_text())
    change(doc)
    path.write_text(json.dumps(doc))


def test_the_journal_written_loads(run):
    plan, _, rundir = run
    snap = journal.load(rundir, plan)
    assert snap.done.shape == (plan.workspace.locations,)


CORRUPTIONS = {
    "missing_key": (lambda d: d.pop("state"), "missing key 'state'"),
    "extra_key": (lambda d: d.update(evil=1), "unknown key 'evil'"),
    "state_negative": (lambda d: d.update(state=-1), "expected an integer >= 0, got -1 (at state)"),
    "state_string": (lambda d: d.update(state="3"), "expected an integer, got '3' (at state)"),
    "next_outside": (lambda d: d.update(next=10**9), "expected an integer 0..48, got 1000000000 (at next)"),
    "counts_not_a_mapping": (lambda d: d.update(counts=[1]), "expected a mapping, got a list (at counts)"),
    "count_negative": (lambda d: d["counts"].update(go_next=-3), "(at counts.go_next)"),
    "stats_missing": (lambda d: d["stats"].pop("sorts"), "missing key 'sorts' (at stats)"),
    "cpu_nan": (lambda d: d.update(cpu_seconds=float("nan")), "expected a number, got nan (at cpu_seconds)"),
    "pose_short": (lambda d: d.update(iterator_pose=[1, 2]), "expected a pose [x, y, heading], got 2 items"),
    "arrays_escape": (lambda d: d.update(arrays="../../etc/passwd"), "expected the name of a .npz file"),
    "photos_not_a_list": (lambda d: d.update(photos={}), "expected a list, got a mapping (at photos)"),
    "wrong_format": (lambda d: d.update(format="other/1"), "not an iterplan-journal"),
}


@pytest.mark.parametrize("case", sorted(CORRUPTIONS))
def test_a_corrupt_journal_names_the_file_and_the_key(case, run, rundir):
    change, fragment = CORRUPTIONS[case]
    edit(rundir, change)
    with pytest.raises(JournalError) as err:
        journal.load(rundir, run[0])
    assert fragment in str(err.value) and "journal.json" in str(err.value)


def test_journal_that_is_not_json(run, rundir):
    (rundir / "journal.json").write_text("{\"format\": ")
    with pytest.raises(JournalError, match="cannot read the journal"):
        journal.load(rundir, run[0])


def test_journal_arrays_of_another_size(run, rundir):
    import numpy as np

    doc = json.loads((rundir / "journal.json").read_text())
    np.savez_compressed(rundir / doc["arrays"], done=np.zeros(7, dtype=bool))
    with pytest.raises(JournalError, match="masks have 7 locations, the plan 49"):
        journal.load(rundir, run[0])


def test_resume_refuses_a_corrupt_journal_before_connecting(run, rundir, run_cli, tmp_path):
    edit(rundir, lambda d: d.update(state="x"))
    code, out, err = run_cli("fly", TASKS / "fire_patrol.yaml", "--connect", "udp:127.0.0.1:9",
                             "--resume", rundir, cwd=tmp_path)
    assert code == 2 and "Traceback" not in err, err
    assert "journal.json: expected an integer, got 'x' (at state)" in err


def test_a_journal_state_outside_the_controller_is_refused(run):
    from runtime.mission import run_mission
    from runtime.plan import PlanError

    plan, controller, rundir = run
    with pytest.raises(PlanError, match="is not a state of the controller"):
        run_mission(plan, controller, sim_vehicle(plan), rundir / "x", state=len(controller.out))
