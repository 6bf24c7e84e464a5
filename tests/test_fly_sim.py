"""``iterplan fly`` against the built-in ArduPlane simulator over real MAVLink sockets on 127.0.0.1.

Every wait is bounded. Faults are injected with a UDP relay between the runtime
and the simulator (link cut, ACKs dropped) or through the simulator's API (the
pilot's mode switch, a low battery). Nothing here asserts how fast anything is.
"""

from __future__ import annotations

import json
import select
import signal
import socket
import subprocess
import sys
import threading

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from conftest import TASKS
from fly_sim_helpers import (  # noqa: F401 (the other fly tests take them from here too)
    SPEEDUP,
    Relay,
    cells,
    common_checks,
    events,
    fly_on_new_sim,
    labels,
    replay,
    run_fly,
    start_sim,
    stay_checks,
    stays,
    tlog_summary,
    until,
    vehicle_seconds,
    when,
    write_task,
)
from small_tasks import ORDERED

LOITER, GUIDED, RTL = 12, 15, 11

FIRE_PATROL = """
pattern: fire_patrol
name: fire_patrol
workspace:
  grid: {origin: {lat: -35.3650, lon: 149.1630}, cell_size: 50, rows: 7, cols: 7, heading: 90}
regions:
  patrol_area:
    cells: [[2, 2], [5, 0], [5, 1], [4, 4], [4, 5], [3, 5]]
sensors:
  patrol: {about: next, region: patrol_area}
  fire:
    about: current
    scenario: {cells: [[5, 1]]}
actions:
  take_photo: {camera: mavlink}
vehicle:
  speed: 17
  min_turn_radius: 50
  altitude: 100
  home: {lat: -35.3650, lon: 149.1630, heading: 90}
iterator: {sorter: distance, arrival: free}
"""
FIRE_CELLS = {(5, 1)}
PATROL_CELLS = {(2, 2), (5, 0), (5, 1), (4, 4), (4, 5), (3, 5)}

COVER = """
pattern: cover
name: cover_small
workspace:
  grid: {origin: {lat: -35.3650, lon: 149.1630}, cell_size: 50, rows: 6, cols: 8, heading: 90}
regions:
  field:
    cells: [[2, 3], [2, 4], [2, 5], [3, 4]]
sensors:
  cover: {about: next, region: field}
actions:
  take_photo: {camera: mavlink}
vehicle:
  speed: 17
  min_turn_radius: 50
  altitude: 100
  home: {lat: -35.3650, lon: 149.1630, heading: 90}
iterator: {sorter: distance, arrival: free}
parameters:
  end: land
"""
COVER_CELLS = {(2, 3), (2, 4), (2, 5), (3, 4)}


FIND_NEMO = """
pattern: find_nemo
name: nemo_small
workspace:
  grid: {origin: {lat: -35.3650, lon: 149.1630}, cell_size: 50, rows: 8, cols: 8, heading: 90}
regions:
  island: {rect: {rows: [3, 4], cols: [3, 4]}}
sensors:
  interest: {about: next, region: island}
  nemo:
    about: current
    scenario:
      cells: [[3, 3], [3, 4], [4, 3], [4, 4]]
      initially_present: true
      disappear_rate: 0.05
      appear_rate: 0.0001
      seed: 3
actions:
  take_photo: {camera: mavlink}
vehicle:
  speed: 17
  min_turn_radius: 50
  altitude: 100
  home: {lat: -35.3650, lon: 149.1630, heading: 90}
iterator: {sorter: distance, arrival: rows}
"""


# ---- complete missions ---------------------------------------------------------------------------------


def test_fire_patrol_flies_to_completion(tmp_path):
    task = write_task(tmp_path, FIRE_PATROL, "fire_patrol")
    rundir = tmp_path / "run"
    code, out, err = run_fly([str(task), "--sim", "--speedup", str(SPEEDUP), "-o", str(rundir), "--quiet"])
    assert code == 0, out + err
    assert "done" in out and "aircraft: landed" in out
    monitor, taken = common_checks(rundir, "fire_patrol")
    assert "no_next" in taken
    assert set(cells(labels(rundir, "take_photo"))) == FIRE_CELLS
    assert len(labels(rundir, "take_photo")) == 1
    arrived = cells(labels(rundir, "arrived"))
    assert sorted(arrived) == sorted(PATROL_CELLS)            # every patrol cell once
    assert len(labels(rundir, "go_next")) == len(arrived)
    summary = json.loads((rundir / "summary.json").read_text())
    assert summary["outcome"] == "done" and summary["photos"] == 1 and summary["locations_processed"] == 49
    tl = tlog_summary(rundir / "flight.tlog")
    assert tl.get((1, "GLOBAL_POSITION_INT"), 0) > 10 and tl.get((1, "COMMAND_ACK"), 0) > 3
    assert tl.get((255, "COMMAND_INT"), 0) > 3 and tl.get((255, "HEARTBEAT"), 0) > 3   # what we sent too
    assert tl.get((255, "MISSION_ITEM_INT"), 0) >= 8                                   # fence + mission
    journal = json.loads((rundir / "journal.json").read_text())
    assert journal["final"] == "done" and journal["state"] == monitor.state
    assert journal["arrays"].endswith(".npz") and (rundir / journal["arrays"]).exists()
    # nothing left to resume: refused before any link is opened
    code, _out, err = run_fly([str(task), "--sim", "--resume", str(rundir)])
    assert code == 2 and "already ended" in err


def test_cover_lands_by_the_plan(tmp_path):
    task = write_task(tmp_path, COVER, "cover_small")
    rundir = tmp_path / "run"
    code, out, err = run_fly([str(task), "--sim", "--speedup", str(SPEEDUP), "-o", str(rundir), "--quiet"])
    assert code == 0, out + err
    _, taken = common_checks(rundir, "cover_small")
    assert taken[-2:] == ["landed", "end_mission"] or "landed" in taken
    assert set(cells(labels(rundir, "take_photo"))) == COVER_CELLS
    assert len(labels(rundir, "take_photo")) == len(COVER_CELLS)
    assert "aircraft: landed" in out


def test_ordered_patrol_visits_in_order(tmp_path):
    task = write_task(tmp_path, ORDERED, "ordered_small")
    rundir = tmp_path / "run"
    code, out, err = run_fly([str(task), "--sim", "--speedup", str(SPEEDUP), "-o", str(rundir), "--quiet"])
    assert code == 0, out + err
    common_checks(rundir, "ordered_small")
    arrived = cells(labels(rundir, "arrived"))
    assert arrived == [(2, 2), (7, 4), (4, 8), (2, 2)]
    assert cells(labels(rundir, "take_photo")) == arrived[:3]   # the run ends on the 4th arrival


def test_a_second_flight_on_the_same_aircraft_arms_and_finishes(tmp_path):
    """After a landing the autopilot's current item is in the landing sequence (ArduPlane then refuses
    to arm); the next ``fly`` moves it to the take-off and flies again."""
    task = write_task(tmp_path, ORDERED, "ordered_small")
    sim = start_sim()
    try:
        for n in (1, 2):
            code, out, err = run_fly([str(task), "--connect", f"udpout:127.0.0.1:{sim.port}", "-o",
                                      str(tmp_path / f"run{n}"), "--quiet"])
            assert code == 0, f"flight {n}: {out}{err}"
            assert sim.autopilot.in_landing_sequence   # it landed through DO_LAND_START
    finally:
        sim.stop()
    assert json.loads((tmp_path / "run2" / "summary.json").read_text())["outcome"] == "done"


def test_search_and_map_flies_to_completion(tmp_path):
    rundir = tmp_path / "run"
    code, out, err = run_fly([str(TASKS / "search_and_map.yaml"), "--sim", "--speedup", str(SPEEDUP), "-o", str(rundir),
                              "--quiet"])
    assert code == 0, out + err
    assert "done" in out and "aircraft: landed" in out
    common_checks(rundir, "search_and_map")
    # Whether it asks twice at one cell depends on where the aircraft is when the map phase starts
    # (test_mavlink_vehicle.py flies circle and wait deterministically); when it does, it stays.
    for a, b in stays(rundir, "red_target"):
        assert b["t"] - a["t"] >= 1.5, (a, b)


def test_find_nemo_stays_while_nemo_is_in_sight(tmp_path):
    task = write_task(tmp_path, FIND_NEMO, "nemo_small")
    rundir = tmp_path / "run"
    code, out, err = run_fly([str(task), "--sim", "--speedup", str(SPEEDUP), "-o", str(rundir), "--quiet"])
    assert code == 0, out + err
    common_checks(rundir, "nemo_small")
    pairs = stay_checks(rundir, "nemo")
    seen = labels(rundir, "yes_nemo")
    assert len(seen) >= 2 and len(labels(rundir, "take_photo")) == len(seen)
    # while it stays the aircraft circles its cell (the seeded Nemo is in sight there for about 10 s):
    # the heading turns steadily, where a plane flying on would hold it
    first, last = pairs[0][0], pairs[-1][1]
    assert first["loc"] == last["loc"] and last["t"] - first["t"] >= 6.0
    stay = [e for e in events(rundir) if first["t"] <= e.get("t", -1) <= last["t"] and "pose" in e]
    bearings = [e["pose"][3] for e in stay]
    turned = sum(abs((b - a + 180.0) % 360.0 - 180.0) for a, b in zip(bearings, bearings[1:]))
    assert turned >= 90.0, bearings
    assert sorted(set(cells(labels(rundir, "arrived")))) == [(3, 3), (3, 4), (4, 3), (4, 4)]


# ---- faults ---------------------------------------------------------------------------------------------


def test_link_loss_pauses_then_resumes(tmp_path):
    task = write_task(tmp_path, FIRE_PATROL, "fire_patrol")
    rundir = tmp_path / "run"
    sim = start_sim()
    relay = Relay(sim.port)
    state = {}

    def cut():
        relay.cut = True
        state["arrived_at_cut"] = len(labels(rundir, "arrived"))
        vehicle_seconds(sim, 40.0)  # the autopilot's failsafe (FS_LONG_TIMEOUT 5 s) fires
        state["mode_during_cut"] = sim.autopilot.mode
        state["arrived_after_cut"] = len(labels(rundir, "arrived"))
        relay.cut = False

    watcher = when(lambda: len(labels(rundir, "arrived")) >= 2, cut)
    try:
        code, out, err = run_fly([str(task), "--connect", f"udpout:127.0.0.1:{relay.port}", "-o", str(rundir),
                                  "--quiet", "--link-timeout", "0.3"])
    finally:
        watcher.join(5)
        relay.close()
        sim.stop()
    assert code == 0, out + err
    assert "link lost" in err and "link restored" in err
    assert state["mode_during_cut"] == RTL                      # the autopilot's own failsafe took over
    assert state["arrived_after_cut"] == state["arrived_at_cut"]   # no vehicle event while the link was down
    common_checks(rundir, "fire_patrol")
    arrived = cells(labels(rundir, "arrived"))
    assert sorted(arrived) == sorted(PATROL_CELLS)              # nothing lost, nothing repeated
    assert len(labels(rundir, "go_next")) == len(arrived)
    assert set(cells(labels(rundir, "take_photo"))) == FIRE_CELLS


def test_uplink_loss_waits_for_the_failsafe_to_end(tmp_path):
    task = write_task(tmp_path, FIRE_PATROL, "fire_patrol")
    rundir = tmp_path / "run"
    sim = start_sim()
    relay = Relay(sim.port)
    state = {}

    def cut():  # the vehicle still talks to us, but hears nothing: only its failsafe tells
        relay.cut_up = True
        vehicle_seconds(sim, 25.0)
        state["mode"] = sim.autopilot.mode
        relay.cut_up = False

    watcher = when(lambda: len(labels(rundir, "arrived")) >= 2, cut)
    try:
        code, out, err = run_fly([str(task), "--connect", f"udpout:127.0.0.1:{relay.port}", "-o", str(rundir),
                                  "--quiet"])
    finally:
        watcher.join(5)
        relay.close()
        sim.stop()
    assert code == 0, out + err
    assert state["mode"] == RTL and "failsafe is over" in err
    common_checks(rundir, "fire_patrol")
    assert sorted(cells(labels(rundir, "arrived"))) == sorted(PATROL_CELLS)
    assert set(cells(labels(rundir, "take_photo"))) == FIRE_CELLS


def test_aircraft_landed_while_the_pilot_has_it_ends_the_mission(tmp_path):
    # The pilot (or a GCS failsafe's RTL with RTL_AUTOLAND) lands the aircraft while the plan waits for
    # GUIDED: fly must say so and stop, not wait for a GUIDED that can never come (it did, until its timeout).
    task = write_task(tmp_path, FIRE_PATROL, "fire_patrol")
    rundir = tmp_path / "run"
    sim = start_sim()
    done = threading.Event()

    def pilot_lands():
        sim.call(lambda ap: ap.set_mode(LOITER))
        vehicle_seconds(sim, 5.0)
        sim.call(lambda ap: ap._touchdown())   # on the ground; ArduPlane disarms LAND_DISARMDELAY later
        # a fly that waits on regardless would wait for ever: end its link, so that the test fails, not hangs
        if not until(done.is_set, timeout=60.0):
            sim.stop()

    watcher = when(lambda: len(labels(rundir, "arrived")) >= 2 and sim.autopilot.mode == GUIDED, pilot_lands)
    try:
        code, out, err = run_fly([str(task), "--connect", f"udpout:127.0.0.1:{sim.port}", "-o", str(rundir),
                                  "--quiet"])
        done.set()
        landed_armed = sim.autopilot.armed
    finally:
        watcher.join(5)
        sim.stop()
    assert code == 1, out + err
    assert "the pilot switched to LOITER" in err
    assert "landed and disarmed while the pilot had the aircraft" in err, err
    assert not landed_armed
    summary = json.loads((rundir / "summary.json").read_text())
    assert summary["outcome"] == "error" and "landed and disarmed" in summary["message"]


def test_pilot_leaves_guided_pauses_until_guided_is_back(tmp_path):
    task = write_task(tmp_path, FIRE_PATROL, "fire_patrol")
    rundir = tmp_path / "run"
    sim = start_sim()
    state = {}

    def pilot():
        sim.call(lambda ap: ap.set_mode(LOITER))
        vehicle_seconds(sim, 7.5)
        state["a"] = len(events(rundir))
        vehicle_seconds(sim, 17.5)
        state["b"] = len(events(rundir))
        state["mode"] = sim.autopilot.mode
        sim.call(lambda ap: ap.set_mode(GUIDED))

    watcher = when(lambda: len(labels(rundir, "arrived")) >= 2 and sim.autopilot.mode == GUIDED, pilot)
    try:
        code, out, err = run_fly([str(task), "--connect", f"udpout:127.0.0.1:{sim.port}", "-o", str(rundir),
                                  "--quiet"])
    finally:
        watcher.join(5)
        sim.stop()
    assert code == 0, out + err
    assert "the pilot switched to LOITER" in err and "GUIDED is back" in err
    assert state["mode"] == LOITER                # the runtime never took control back itself
    assert state["a"] == state["b"]              # nothing happened while paused
    common_checks(rundir, "fire_patrol")
    assert sorted(cells(labels(rundir, "arrived"))) == sorted(PATROL_CELLS)
    assert set(cells(labels(rundir, "take_photo"))) == FIRE_CELLS


def test_unacknowledged_command_is_retried_then_rtl(tmp_path):
    task = write_task(tmp_path, FIRE_PATROL, "fire_patrol")
    rundir = tmp_path / "run"
    sim = start_sim()
    relay = Relay(sim.port)
    relay.drop = lambda m: m.get_type() == "COMMAND_ACK" and m.command == mavlink.MAV_CMD_DO_DIGICAM_CONTROL
    try:
        code, out, err = run_fly([str(task), "--connect", f"udpout:127.0.0.1:{relay.port}", "-o", str(rundir),
                                  "--quiet"])
        mode = sim.autopilot.mode
    finally:
        relay.close()
        sim.stop()
    assert code == 1, out + err
    assert relay.dropped >= 3                              # the first try and the retries
    assert "retry 2/3" in err and "did not acknowledge MAV_CMD_DO_DIGICAM_CONTROL after 3 tries" in err
    assert mode == RTL
    errors = [e for e in events(rundir) if "error" in e]
    assert errors and "DIGICAM" in errors[0]["error"]
    summary = json.loads((rundir / "summary.json").read_text())
    assert summary["outcome"] == "error"


def test_battery_low_returns_and_lands(tmp_path):
    task = write_task(tmp_path, FIRE_PATROL, "fire_patrol")
    rundir = tmp_path / "run"
    sim = start_sim()
    watcher = when(lambda: len(labels(rundir, "arrived")) >= 1, lambda: sim.force_low_battery(True))
    try:
        code, out, err = run_fly([str(task), "--connect", f"udpout:127.0.0.1:{sim.port}", "-o", str(rundir),
                                  "--quiet"])
        on_ground, armed_mode = sim.autopilot.on_ground, sim.autopilot.mode
    finally:
        watcher.join(5)
        sim.stop()
    assert code == 1, out + err
    assert "battery low" in err and "aircraft: landed" in out
    assert on_ground
    errors = [e for e in events(rundir) if "error" in e]
    assert errors and "battery low" in errors[0]["error"]
    del armed_mode


def test_killed_runtime_resumes_from_the_journal(tmp_path):
    task = write_task(tmp_path, FIRE_PATROL, "fire_patrol")
    rundir = tmp_path / "run"
    sim = start_sim(speedup=15.0)
    url = f"udpout:127.0.0.1:{sim.port}"
    try:
        # The installed command, run outside the source tree (it must not import the sources).
        proc = subprocess.Popen([sys.executable, "-m", "iterplan.commands.fly", str(task), "--connect",
                                 url, "-o", str(rundir), "--quiet"], cwd=tmp_path, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE)
        until(lambda: len(labels(rundir, "arrived")) >= 2 or proc.poll() is not None)
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        before = json.loads((rundir / "journal.json").read_text())
        assert before["final"] is None
        vehicle_seconds(sim, 7.5)  # the aircraft flies on by itself meanwhile (its failsafe returns it home)
        code, out, err = run_fly([str(task), "--connect", url, "--resume", str(rundir), "--quiet"])
    finally:
        sim.stop()
    assert code == 0, out + err
    notes = [e for e in events(rundir) if "resumed" in e]
    assert len(notes) == 1 and notes[0]["state"] == before["state"]
    _, _taken = common_checks(rundir, "fire_patrol")
    arrived = cells(labels(rundir, "arrived"))
    assert sorted(arrived) == sorted(PATROL_CELLS)              # nothing lost, nothing repeated
    assert len(labels(rundir, "go_next")) == len(arrived)
    assert set(cells(labels(rundir, "take_photo"))) == FIRE_CELLS
    summary = json.loads((rundir / "summary.json").read_text())
    assert summary["outcome"] == "done" and summary["locations_processed"] == 49


# ---- refusals: exit 2, one message, logs kept ------------------------------------------------------------


def test_bad_connection_string_exits_2(tmp_path):
    task = write_task(tmp_path, FIRE_PATROL, "fire_patrol")
    code, _out, err = run_fly([str(task), "--connect", "bogus:1:2:3", "-o", str(tmp_path / "run")])
    assert code == 2 and "bad connection string" in err


def test_no_heartbeat_exits_2(tmp_path):
    task = write_task(tmp_path, FIRE_PATROL, "fire_patrol")
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))  # a port where nothing answers
    try:
        code, _out, err = run_fly([str(task), "--connect", f"udpout:127.0.0.1:{s.getsockname()[1]}", "-o",
                                  str(tmp_path / "run"), "--heartbeat-timeout", "1"])
    finally:
        s.close()
    assert code == 2 and "no heartbeat" in err
    assert (tmp_path / "run" / "flight.tlog").exists()


def test_not_a_plane_exits_2(tmp_path):
    task = write_task(tmp_path, FIRE_PATROL, "fire_patrol")
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    packer = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    stop = threading.Event()

    def copter():  # answers every datagram with a quadcopter's heartbeat
        while not stop.is_set():
            ready, _, _ = select.select([sock], [], [], 0.05)
            if ready:
                _, addr = sock.recvfrom(65535)
                hb = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                       0, 0, 3, 3)
                sock.sendto(hb.pack(packer), addr)
    t = threading.Thread(target=copter, daemon=True)
    t.start()
    try:
        code, _out, err = run_fly([str(task), "--connect", f"udpout:127.0.0.1:{sock.getsockname()[1]}", "-o",
                                  str(tmp_path / "run"), "--heartbeat-timeout", "5"])
    finally:
        stop.set()
        t.join(2)
        sock.close()
    assert code == 2 and "multicopter" in err


def test_refused_arm_exits_2_and_keeps_the_logs(tmp_path):
    task = write_task(tmp_path, FIRE_PATROL, "fire_patrol")
    rundir = tmp_path / "run"
    code, _out, err = fly_on_new_sim(task, rundir, "--quiet", refuse_arming=True)
    # retried with back-off until the deadline, then the autopilot's own reason
    assert code == 2 and "never became armable" in err and "PreArm: simulator set to refuse arming" in err
    assert "arming refused" in err and "try 2" in err
    assert (rundir / "flight.tlog").stat().st_size > 0
    assert any(e.get("label") == "takeoff" for e in events(rundir))


def test_failed_preflight_exits_2_unless_forced(tmp_path):
    task = write_task(tmp_path, FIRE_PATROL, "fire_patrol")
    code, _out, err = fly_on_new_sim(task, tmp_path / "run", params={"FS_LONG_ACTN": 0})
    assert code == 2 and "FS_LONG_ACTN = 0" in err and "FS_LONG_ACTN = 1" in err and "--force" in err


def test_forced_preflight_says_what_was_forced(tmp_path):
    task = write_task(tmp_path, FIRE_PATROL, "fire_patrol")
    # refused arming ends the run early: the pre-flight line is what this test reads
    code, _out, err = fly_on_new_sim(task, tmp_path / "run", "--force", "--quiet", refuse_arming=True,
                                     params={"FS_LONG_ACTN": 0, "RTL_AUTOLAND": 0})
    assert "pre-flight (forced): [FAIL] link-loss failsafe" in err
    assert "pre-flight forced past 2 failed checks" in err and "pre-flight checks passed" not in err


@pytest.mark.parametrize("legacy", [True])
def test_legacy_firmware_parameter_names(tmp_path, legacy):
    task = write_task(tmp_path, ORDERED, "ordered_small")
    rundir = tmp_path / "run"
    code, out, err = fly_on_new_sim(task, rundir, "--quiet", legacy_firmware=legacy)
    assert code == 0, out + err
    assert cells(labels(rundir, "arrived")) == [(2, 2), (7, 4), (4, 8), (2, 2)]


# ---- variants: manual take-off and landing, camera hook, TCP, no-fly zones ---------------------------------


def test_manual_takeoff_and_landing(tmp_path):
    text = FIRE_PATROL.replace("  altitude: 100\n", "  altitude: 100\n  takeoff: manual\n  landing: manual\n")
    task = write_task(tmp_path, text, "fire_patrol")
    rundir = tmp_path / "run"
    sim = start_sim()
    state = {}

    def pilot():  # arm, TAKEOFF mode, then hand over in GUIDED once up
        sim.call(lambda ap: (ap.arm(), ap.set_mode(13)))
        until(lambda: sim.autopilot.rel_alt >= 40, timeout=20)
        state["airborne_before_handover"] = len(labels(rundir, "airborne"))
        sim.call(lambda ap: ap.set_mode(GUIDED))

    watcher = when(lambda: len(labels(rundir, "takeoff")) >= 1, pilot)
    try:
        code, out, err = run_fly([str(task), "--connect", f"udpout:127.0.0.1:{sim.port}", "-o", str(rundir),
                                  "--quiet"])
        mode = sim.autopilot.mode
    finally:
        watcher.join(5)
        sim.stop()
    assert code == 0, out + err
    assert "manual take-off" in err and "returning (RTL)" in out and mode == RTL
    assert state["airborne_before_handover"] == 0      # airborne is the pilot's switch to GUIDED
    common_checks(rundir, "fire_patrol")
    assert sorted(cells(labels(rundir, "arrived"))) == sorted(PATROL_CELLS)


def test_camera_hook_and_mavlink_camera(tmp_path, monkeypatch):
    monkeypatch.setattr(sys, "path", list(sys.path))  # fly puts the task's directory on it
    (tmp_path / "camhook_fly.py").write_text(
        "import json, os\n"
        "def shoot(record):\n"
        "    with open(os.environ['CAMHOOK_OUT'], 'a') as fh:\n"
        "        fh.write(json.dumps(record) + '\\n')\n")  # beside the task: found as for `iterplan sim`
    monkeypatch.setenv("CAMHOOK_OUT", str(tmp_path / "shots.jsonl"))
    text = FIRE_PATROL.replace("take_photo: {camera: mavlink}", "take_photo: {camera: both, hook: 'camhook_fly:shoot'}")
    task = write_task(tmp_path, text, "fire_patrol")
    rundir = tmp_path / "run"
    code, out, err = run_fly([str(task), "--sim", "--speedup", str(SPEEDUP), "-o", str(rundir), "--quiet",
                              "--allow-hooks"])
    assert code == 0, out + err
    shots = [json.loads(line) for line in (tmp_path / "shots.jsonl").read_text().splitlines()]
    assert [(s["row"], s["col"]) for s in shots] == [(5, 1)]
    tl = tlog_summary(rundir / "flight.tlog")
    assert tl.get((255, "COMMAND_LONG"), 0) > 0


def test_tcp_link(tmp_path):
    task = write_task(tmp_path, ORDERED, "ordered_small")
    rundir = tmp_path / "run"
    code, out, err = fly_on_new_sim(task, rundir, "--quiet", scheme="tcp", listen="tcp:127.0.0.1:0")
    assert code == 0, out + err
    assert cells(labels(rundir, "arrived")) == [(2, 2), (7, 4), (4, 8), (2, 2)]


def test_no_fly_region_becomes_a_fence_exclusion(tmp_path):
    text = FIRE_PATROL.replace("regions:\n", "regions:\n  no_go:\n    rect: {rows: [6, 6], cols: [6, 6]}\n") \
        .replace("sensors:\n", "no_fly: [no_go]\nsensors:\n", 1)
    task = write_task(tmp_path, text, "fire_patrol")
    rundir = tmp_path / "run"
    sim = start_sim()
    try:
        code, out, err = run_fly([str(task), "--connect", f"udpout:127.0.0.1:{sim.port}", "-o", str(rundir),
                                  "--quiet"])
        fence_items = sim.call(lambda ap: list(ap.mission.items(1)))
    finally:
        sim.stop()
    assert code == 0, out + err
    kinds = [it.command for it in fence_items]
    assert kinds.count(mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION) == 4
    polys = json.loads((rundir / "fence.plan").read_text())["geoFence"]["polygons"]
    assert [p["inclusion"] for p in polys] == [True, False]
    assert sorted(cells(labels(rundir, "arrived"))) == sorted(PATROL_CELLS)


def test_a_fault_during_the_landing_is_reported_not_dropped(tmp_path):
    # The landing is the safe state, so a battery failsafe that starts while landing cannot abort
    # anything; the operator must still hear of it.
    task = write_task(tmp_path, FIRE_PATROL, "fire_patrol")
    rundir = tmp_path / "run"
    sim = start_sim()
    # the plan has ended ("end" in the log) and the aircraft is on its way down
    watcher = when(lambda: any("end" in e for e in events(rundir)) and not sim.autopilot.on_ground,
                   lambda: sim.force_low_battery(True), timeout=300.0)
    try:
        code, out, err = run_fly([str(task), "--connect", f"udpout:127.0.0.1:{sim.port}", "-o", str(rundir),
                                  "--quiet"])
        on_ground = sim.autopilot.on_ground
    finally:
        watcher.join(5)
        sim.stop()
    assert code == 0, out + err
    assert on_ground
    assert "aircraft: landed (during the landing: " in out and "battery" in out, out + err
