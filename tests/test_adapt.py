"""``iterplan adapt``: the mission changed in flight (runtime/adapt.py, iterplan/adaptation.py).

In-process runs drive the whole path (compile, synthesis, the update check, the request,
the switch in the running interpreter) on the kinematic simulator, placing the request
at a mission time from the progress callback; the process tests run ``iterplan sim``
and ``iterplan fly --sim`` (the built-in MAVLink simulator on 127.0.0.1) and call
``iterplan adapt`` on their run folder while they fly.
"""

from __future__ import annotations

import json
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from iterplan.adaptation import check_transition, request, switch_states
from iterplan.commands.adapt import adapt
from runtime import journal as journal_mod
from runtime.adapt import Adapter, entry_state, pending_requests, resumed_mission_dir
from runtime.mission import run_mission

from conftest import TASKS, iterplan_exe
from runtime_helpers import prepared, sim_vehicle

FIRE = TASKS / "fire_patrol.yaml"
MISSING = TASKS / "adapt" / "missing_person.yaml"
PERSON = (2, 4)
ROI = {(r, c) for r in range(1, 4) for c in range(3, 6)}
ITERPLAN = [iterplan_exe()]   # the installed script: `python -c` from the checkout would import the source tree


def _variant(tmp_path: Path, name: str, **replace) -> Path:
    text = MISSING.read_text()
    for old, new in replace.items():
        old = old.replace("__", " ")
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return path


def _events(rundir: Path) -> list[dict]:
    return [json.loads(line) for line in (rundir / "events.jsonl").read_text().splitlines()]


def _cell(e: dict):
    loc = e.get("loc")
    return (loc["row"], loc["col"]) if loc else None


def _switch_index(events) -> int:
    return next(i for i, e in enumerate(events) if "switched" in e)


def _run(tmp_path, task, at: float, until: float = 1800.0, carry_probe=None):
    """fire_patrol on the kinematic simulator, adapted to ``task`` at mission time ``at``."""
    rundir = tmp_path / "run"
    plan, controller = prepared(FIRE, rundir)
    adapter = Adapter(rundir, poll_every=0.0)
    if carry_probe is not None:
        adapter.on_switch.append(carry_probe)
    answer = {}

    def progress(interp):
        if not answer and interp.vehicle.now() >= at:
            answer.update(request(rundir, task))

    result = run_mission(plan, controller, sim_vehicle(plan), rundir, until=until, progress=progress,
                         adapter=adapter)
    return rundir, result, answer


# ------------------------------------------------------------------- the transition
def test_patrol_to_search_is_assured_for_every_when(tmp_path):
    old = prepared(FIRE, tmp_path / "a")
    new = prepared(MISSING, tmp_path / "b")
    for when in ("asap", "after_location", "after_round"):
        result = check_transition(*old, *new, when)
        assert result.realizable, (when, result.failing_goal)
        assert "beginUpdate" in result.controller.alphabet
    # without "every round ends" the world answers yes_next for ever and the round never ends
    bare = check_transition(*old, *new, "after_round", round_ends=False)
    assert not bare.realizable and "yes_next" in [s.label for s in bare.counterplay.cycle]
    # asap may switch where after_location may not (before remove_next, after the photo)
    assert switch_states(*old, "after_location") < switch_states(*old, "asap")


def test_leaving_a_stay_is_not_assured(tmp_path):
    """From the search, Nemo may stay in sight forever (the stay-while-in-sight loop):
    MTSA's update assumes nothing but the request, so no switch point is assured."""
    old = prepared(MISSING, tmp_path / "a")
    new = prepared(FIRE, tmp_path / "b")
    for when in ("asap", "after_location"):
        result = check_transition(*old, *new, when)
        assert not result.realizable
        cycle = [step.label for step in result.counterplay.cycle]
        assert "yes_nemo" in cycle and "take_photo" in cycle


def test_leaving_a_stay_is_not_assured_cli(tmp_path):
    rundir = tmp_path / "run"
    plan, _ = prepared(MISSING, rundir)
    Adapter(rundir).start(plan)    # this process stands for the running runtime
    res = CliRunner().invoke(adapt, [str(rundir), str(FIRE)])
    assert res.exit_code == 1, res.output
    assert "cannot be assured" in res.output and "yes_nemo" in res.output
    assert pending_requests(rundir) == []
    assert not (rundir / "adapt" / "1").exists()


# ------------------------------------------------------------------ refusals: exit 2
def test_bad_new_task_exit_2_located_and_nothing_requested(tmp_path):
    rundir = tmp_path / "run"
    plan, _ = prepared(FIRE, rundir)
    Adapter(rundir).start(plan)
    bad = _variant(tmp_path, "bad", **{"when: after_location": "when: sometimes"})
    res = CliRunner().invoke(adapt, [str(rundir), str(bad)])
    assert res.exit_code == 2, res.output
    assert f"{bad}:" in res.output and "sometimes" in res.output
    assert pending_requests(rundir) == []


def test_other_frame_exit_2(tmp_path):
    rundir = tmp_path / "run"
    plan, _ = prepared(FIRE, rundir)
    Adapter(rundir).start(plan)
    moved = _variant(tmp_path, "moved", **{"origin: {lat: -35.3650,": "origin: {lat: -35.3700,"})
    res = CliRunner().invoke(adapt, [str(rundir), str(moved)])
    assert res.exit_code == 2 and "same local frame" in res.output
    assert pending_requests(rundir) == []


JACKET = """
SEEN = [0]


def seen(location):
    # the red-jacket detector: the person stands at E5 (row 2, column 4), in sight for three looks
    with open(__file__ + ".calls", "a") as fh:
        fh.write(f"{location['row']},{location['col']}\\n")
    if (location["row"], location["col"]) != (2, 4):
        return False
    SEEN[0] += 1
    return SEEN[0] <= 3
"""
NEMO_SCENARIO = """    scenario:
      cells: [[2, 4]]             # the person, at E5
      initially_present: true
      disappear_rate: 0.01        # in sight for 100 s on average (walks under the trees)
      appear_rate: 0.5            # back in sight after 2 s on average
      seed: 3
"""


def _hooked_task(tmp_path: Path) -> Path:
    folder = tmp_path / "hooked"
    folder.mkdir()
    (folder / "jacket.py").write_text(JACKET)
    text = MISSING.read_text()
    assert NEMO_SCENARIO in text
    path = folder / "missing_person.yaml"
    path.write_text(text.replace(NEMO_SCENARIO, "    hook: 'jacket:seen'\n"))
    return path


def test_new_task_with_hooks_needs_allow_hooks_exit_2(tmp_path):
    rundir = tmp_path / "run"
    plan, _ = prepared(FIRE, rundir)
    Adapter(rundir).start(plan)
    res = CliRunner().invoke(adapt, [str(rundir), str(_hooked_task(tmp_path))])
    assert res.exit_code == 2 and "jacket:seen" in res.output and "--allow-hooks" in res.output, res.output
    assert pending_requests(rundir) == [] and not (rundir / "adapt" / "1").exists()


def test_a_hook_of_the_new_task_that_does_not_import_is_exit_2(tmp_path):
    rundir = tmp_path / "run"
    plan, _ = prepared(FIRE, rundir)
    Adapter(rundir).start(plan)
    task = _hooked_task(tmp_path)
    (task.parent / "jacket.py").write_text("raise ImportError('no camera driver')\n")
    res = CliRunner().invoke(adapt, [str(rundir), str(task), "--allow-hooks"])
    assert res.exit_code == 2 and "no camera driver" in res.output, res.output
    assert pending_requests(rundir) == []


def test_a_new_sensor_hook_is_loaded_at_the_switch_and_answers_the_new_mission(tmp_path):
    task = _hooked_task(tmp_path)
    rundir = tmp_path / "run"
    plan, controller = prepared(FIRE, rundir)
    adapter = Adapter(rundir, poll_every=0.0)
    answer = {}

    def progress(interp):
        if not answer and interp.vehicle.now() >= 150.0:
            answer.update(request(rundir, task, allow_hooks=True))

    result = run_mission(plan, controller, sim_vehicle(plan), rundir, until=1800.0, progress=progress,
                         adapter=adapter)
    assert answer["hook_path"] == str(task.parent.resolve())
    assert result.outcome.reason == "done" and result.summary["task"] == "missing_person"
    after = _events(rundir)[_switch_index(_events(rundir)) + 1:]
    calls = [tuple(map(int, line.split(","))) for line in
             (task.parent / "jacket.py.calls").read_text().splitlines()]
    assert set(calls) == ROI                  # the detector was asked at every reported cell
    assert calls.count(PERSON) == 4           # three looks in sight, the fourth not
    photos = [e for e in after if e.get("label") == "take_photo"]
    assert photos and all(_cell(e) == PERSON for e in photos)


def test_no_mission_running_exit_2(tmp_path):
    rundir = tmp_path / "run"
    prepared(FIRE, rundir)     # compiled, never run
    res = CliRunner().invoke(adapt, [str(rundir), str(MISSING)])
    assert res.exit_code == 2 and "no mission is running" in res.output


# ------------------------------------------------------------------- in-process runs
def test_switch_between_locations_and_the_search_is_done(tmp_path):
    rundir, result, answer = _run(tmp_path, MISSING, at=150.0)
    assert answer["when"] == "after_location"
    assert result.outcome.reason == "done" and result.summary["task"] == "missing_person"
    [switch] = result.summary["adaptations"]
    assert switch["from_plan"] == "fire_patrol" and switch["t"] >= 150.0
    events = _events(rundir)
    k = _switch_index(events)
    before, after = events[:k], events[k + 1:]
    # where: airborne, every go_next arrived, the old controller at its loop head
    labels = [e["label"] for e in before if "label" in e]
    assert labels.count("go_next") == labels.count("arrived") and "airborne" in labels
    fire_plan, fire_ctrl = prepared(FIRE, tmp_path / "f")
    assert "has_next" in fire_ctrl.out[switch["old_state"]]
    mp_plan, mp_ctrl = prepared(MISSING, tmp_path / "m")
    assert switch["new_state"] == entry_state(mp_plan, mp_ctrl)
    # the old mission's labels stop at the switch, the new mission's start there
    new_labels = [e["label"] for e in after if "label" in e]
    assert "fire" not in new_labels and "takeoff" not in new_labels and "nemo" in new_labels
    assert "is_next_in_p" in labels and "is_next_in_roi" not in labels
    # the new goals: every reported cell visited, the person photographed
    arrived = {_cell(e) for e in after if e.get("label") == "arrived"}
    assert ROI <= arrived
    asked = [e for e in after if e.get("label") in ("yes_nemo", "no_nemo")]
    assert {_cell(e) for e in asked} == ROI
    assert {_cell(e) for e in asked if e["label"] == "yes_nemo"} == {PERSON}
    photos = [e for e in after if e.get("label") == "take_photo"]
    assert all(_cell(e) == PERSON for e in photos)
    assert len(photos) == sum(e["label"] == "yes_nemo" for e in asked)


def test_after_round_waits_for_the_end_of_the_round(tmp_path):
    task = _variant(tmp_path, "round", **{"when: after_location": "when: after_round"})
    rundir, result, _ = _run(tmp_path, task, at=60.0)
    [switch] = result.summary["adaptations"]
    events = _events(rundir)
    k = _switch_index(events)
    last_answer = [e for e in events[:k] if e.get("label") in ("yes_next", "no_next") or "skip" in e][-1]
    assert last_answer.get("label") == "no_next"
    assert any(e.get("label") == "no_next" and e["t"] >= 60.0 for e in events[:k])
    assert switch["distance_since_request"] > 0


def test_carry_over_done_keeps_the_patrols_done_set(tmp_path):
    carried = {}

    def probe(interp, plan, record):
        carried["done"] = interp.layer.iterator.done.copy()
        carried["locations"] = interp.layer.locations

    task = _variant(tmp_path, "carry", **{"carry_over: []": "carry_over: [done]"})
    rundir, result, _ = _run(tmp_path, task, at=70.0, carry_probe=probe)
    [switch] = result.summary["adaptations"]
    assert switch["carry_over"] == ["done"]
    done = carried["done"]
    events = _events(rundir)
    after = events[_switch_index(events) + 1:]
    loc = carried["locations"]
    done_cells = {tuple(int(v) for v in loc.row_col(int(i))) for i in np.flatnonzero(done)}
    assert ROI & done_cells and ROI - done_cells    # the switch came mid-round
    arrived = {_cell(e) for e in after if e.get("label") == "arrived"}
    assert arrived == ROI - done_cells


def test_the_journal_commits_the_switch(tmp_path, monkeypatch):
    """The journal is the commit point: killed right after the switch (the request not
    yet marked), a resume finds the new mission and does not apply the request twice."""
    import functools

    # the kinematic simulator flies the rest of the round in less than the runtime's 50 ms
    # between two looks for a request: look at every step, so the switch cannot be missed
    import runtime.adapt

    monkeypatch.setattr(runtime.adapt, "Adapter", functools.partial(Adapter, poll_every=0.0))
    rundir = tmp_path / "run"
    plan, controller = prepared(FIRE, rundir)

    class Killed(Exception):
        pass

    asked = {}

    def progress(interp):   # a journalled run ends the patrol after one round (96 s)
        if not asked and interp.vehicle.now() >= 40.0:
            asked.update(request(rundir, MISSING))

    original = Adapter._mark_switched

    def kill_before_marking(self, path, doc, record):
        if not record.get("resumed"):
            raise Killed()
        original(self, path, doc, record)

    Adapter._mark_switched = kill_before_marking
    try:
        with pytest.raises(Killed):
            journal_mod.run_flight(plan, controller, sim_vehicle(plan), rundir, progress=progress)
    finally:
        Adapter._mark_switched = original
    assert [p.name for p in pending_requests(rundir)] == ["request-1.json"]
    sha = json.loads((rundir / "journal.json").read_text())["spec_sha256"]
    folder = resumed_mission_dir(rundir, sha)
    assert folder == rundir / "adapt" / "1"
    new_plan, new_ctrl = prepared(folder, tmp_path / "w")
    snapshot = journal_mod.load(rundir, new_plan)      # the journal is the new plan's
    assert snapshot.state == entry_state(new_plan, new_ctrl)
    Adapter(rundir).start(new_plan)                     # what a resumed runtime does first
    assert pending_requests(rundir) == []               # marked, not applied a second time
    done = json.loads((rundir / "adapt" / "switched-1.json").read_text())
    assert done["switched"] == {"resumed": True}


# ---------------------------------------------------------------- real processes
def _wait_for(predicate, timeout: float, proc):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        if proc.poll() is not None:
            return predicate()
        time.sleep(0.05)
    return False


def _arrivals(rundir: Path) -> int:
    try:
        return (rundir / "events.jsonl").read_text().count('"label":"arrived"')
    except OSError:
        return 0


def _adapt_while_running(cmd, rundir: Path, timeout: float):
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert _wait_for(lambda: _arrivals(rundir) >= 2, timeout, proc), proc.communicate()
        res = CliRunner().invoke(adapt, [str(rundir), str(MISSING)])
        assert res.exit_code == 0, res.output
        out, err = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, out, err


def _check_adapted(rundir: Path, summary: dict):
    [switch] = summary["adaptations"]
    assert switch["from_plan"] == "fire_patrol" and switch["plan"] == "missing_person"
    events = _events(rundir)
    k = _switch_index(events)
    labels = [e["label"] for e in events[:k] if "label" in e]
    assert labels.count("go_next") == labels.count("arrived") >= 2
    after = events[k + 1:]
    assert ROI <= {_cell(e) for e in after if e.get("label") == "arrived"}
    assert any(e.get("label") in ("yes_nemo", "no_nemo") and _cell(e) == PERSON for e in after)
    assert all(_cell(e) == PERSON for e in after if e.get("label") == "take_photo")
    assert not any(e.get("label") == "fire" for e in after)


def test_sim_process_switches_when_adapted(tmp_path):
    rundir = tmp_path / "run"
    rc, out, err = _adapt_while_running(ITERPLAN + ["sim", str(FIRE), "-o", str(rundir), "--quiet",
                                                    "--until", "1h", "--pace", "60"], rundir, 120)
    assert rc == 0, err
    assert "adapted: fire_patrol -> missing_person" in out
    summary = json.loads((rundir / "summary.json").read_text())
    assert summary["outcome"] == "done"
    _check_adapted(rundir, summary)
    assert not (rundir / "adapt" / "running.json").exists()


def test_fly_sim_switches_when_adapted(tmp_path):
    rundir = tmp_path / "run"
    rc, out, err = _adapt_while_running(ITERPLAN + ["fly", str(FIRE), "--sim", "--speedup", "25",
                                                    "-o", str(rundir), "--quiet"], rundir, 240)
    assert rc == 0, err
    summary = json.loads((rundir / "summary.json").read_text())
    assert summary["task"] == "missing_person" and summary["outcome"] == "done"
    _check_adapted(rundir, summary)
    journal = json.loads((rundir / "journal.json").read_text())
    assert journal["plan"] == "missing_person" and journal["final"] == "done"
    [switch] = summary["adaptations"]
    assert switch["command_t"] <= switch["t"] and switch["distance_since_command"] >= 0


def test_fly_killed_after_the_switch_resumes_in_the_new_mission(tmp_path):
    """fly on the built-in simulator, adapted, killed (SIGKILL) after the switch, then
    ``fly --resume`` with the *original* task: it resumes the adapted mission."""
    from test_fly_sim import run_fly, start_sim, vehicle_seconds

    rundir = tmp_path / "run"
    sim = start_sim(speedup=15.0)
    url = f"udpout:127.0.0.1:{sim.port}"
    try:
        proc = subprocess.Popen(ITERPLAN + ["fly", str(FIRE), "--connect", url, "-o", str(rundir),
                                            "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        try:
            assert _wait_for(lambda: _arrivals(rundir) >= 2, 120, proc), proc.communicate()
            res = CliRunner().invoke(adapt, [str(rundir), str(MISSING)])
            assert res.exit_code == 0, res.output
            assert _wait_for(lambda: (rundir / "adapt" / "switched-1.json").exists(), 120, proc)
            assert _wait_for(lambda: _arrivals(rundir) >= 4, 120, proc)
            proc.send_signal(signal.SIGKILL)
            proc.wait(10)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        before = json.loads((rundir / "journal.json").read_text())
        assert before["plan"] == "missing_person" and before["final"] is None
        vehicle_seconds(sim, 5.0)
        code, out, err = run_fly([str(FIRE), "--connect", url, "--resume", str(rundir), "--quiet"])
    finally:
        sim.stop()
    assert code == 0, out + err
    assert "resuming the adapted mission" in err
    notes = [e for e in _events(rundir) if "resumed" in e]
    assert len(notes) == 1 and notes[0]["resumed"] == "missing_person"
    summary = json.loads((rundir / "summary.json").read_text())
    assert summary["task"] == "missing_person" and summary["outcome"] == "done"
    after = _events(rundir)[_switch_index(_events(rundir)) + 1:]
    arrived = [_cell(e) for e in after if e.get("label") == "arrived"]
    assert set(arrived) >= ROI and len(arrived) == len(set(arrived))   # nothing lost, nothing twice


def test_mavproxy_adapt_command(tmp_path):
    """``iterplan adapt NEW_TASK.yaml`` inside a real MAVProxy (tests/mavproxy_env.py; skipped without it)."""
    from test_fly_sim import start_sim

    from mavproxy_env import mavproxy

    argv, env = mavproxy()
    sim = start_sim(speedup=10.0)
    rundir = tmp_path / "run"
    proc = subprocess.Popen([*argv, f"--master=udpout:127.0.0.1:{sim.port}", f"--state-basedir={tmp_path}",
                             f"--cmd=module load iterplan; iterplan start {FIRE} {rundir}"],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            cwd=tmp_path, env=env)
    try:
        assert _wait_for(lambda: _arrivals(rundir) >= 2, 180, proc)
        proc.stdin.write(f"iterplan adapt {MISSING}\n")
        proc.stdin.flush()
        assert _wait_for(lambda: (rundir / "summary.json").exists(), 300, proc)
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
        sim.stop()
    _check_adapted(rundir, json.loads((rundir / "summary.json").read_text()))
