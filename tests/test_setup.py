"""``iterplan setup`` against the built-in ArduPlane simulator (real MAVLink over UDP on 127.0.0.1),
and the parameter logic of runtime.vehicle_setup on parameter lists of other firmware versions."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from iterplan.commands.fly import fly
from iterplan.commands.setup import setup
from iterplan.simulators.arduplane import ArduPlaneSimulator
from runtime import vehicle_setup as vs

from plan_helpers import make_plan
from small_tasks import ORDERED

HOME = (-35.365, 149.163, 584.0, 90.0)



@pytest.fixture
def task(tmp_path) -> Path:
    path = tmp_path / "ordered_small.yaml"
    path.write_text(ORDERED)
    return path


@pytest.fixture
def sim():
    """The built-in simulator with its stock (ArduPlane default) parameters."""
    s = ArduPlaneSimulator("udp:127.0.0.1:0", speedup=20.0, home=HOME).start()
    yield s
    s.stop()
    assert s.error is None


def run(cmd, args):
    result = CliRunner().invoke(cmd, [str(a) for a in args], catch_exceptions=False)
    return result.exit_code, result.stdout, result.stderr if hasattr(result, "stderr") else ""


def url(sim) -> str:
    return f"udpout:127.0.0.1:{sim.port}"


def rows(out: str) -> dict[str, str]:
    """name -> status of each table row."""
    found = {}
    for line in out.splitlines():
        line = line.strip()
        if line.startswith("["):
            status, rest = line[1:].split("]", 1)
            found[rest.split()[0]] = status.strip()
    return found


def test_stock_parameters_are_listed_and_nothing_is_written(sim, task):
    code, out, err = run(setup, [task, "--connect", url(sim), "--camera", "keep"])
    assert code == 1, out + err
    table = rows(out)
    for name in ("FS_LONG_ACTN", "FS_GCS_ENABL", "BATT_FS_LOW_ACT", "BATT_LOW_VOLT", "RTL_AUTOLAND", "CAM1_TYPE"):
        assert table[name] == "SET", name
    assert table["SYSID_MYGCS"] == "ok"       # this firmware's name for the GCS id, found in its own list
    assert "FS_LONG_ACTN              0 -> 1" in out
    assert "--write" in err
    assert sim.call(lambda ap: ap.params["FS_LONG_ACTN"]) == 0


def test_write_reads_back_saves_and_fly_then_passes_preflight(sim, task, tmp_path):
    saved = tmp_path / "plane.param"
    code, out, err = run(setup, [task, "--connect", url(sim), "--camera", "keep", "--write", "--save", saved])
    assert code == 0, out + err
    assert "wrote RTL_AUTOLAND = 1 (read back)" in out
    values = sim.call(lambda ap: {n: ap.params[n] for n in ("FS_LONG_ACTN", "FS_GCS_ENABL", "BATT_FS_LOW_ACT",
                                                              "RTL_AUTOLAND", "CAM1_TYPE", "BATT_LOW_VOLT")})
    assert values == {"FS_LONG_ACTN": 1, "FS_GCS_ENABL": 1, "BATT_FS_LOW_ACT": 1, "RTL_AUTOLAND": 1,
                      "CAM1_TYPE": 1, "BATT_LOW_VOLT": 10.5}   # 12.6 V: three cells at 3.5 V
    # the file: NAME,VALUE lines that MAVProxy's loader (pymavlink.mavparm) reads back the same
    from pymavlink.mavparm import MAVParmDict

    loaded = MAVParmDict()
    loaded.load(str(saved))
    assert {k: float(loaded[k]) for k in values} == {k: float(v) for k, v in values.items()}
    assert vs.read_param_file(saved)["SYSID_MYGCS"] == 255
    assert all("," in line for line in saved.read_text().splitlines() if not line.startswith("#"))
    # now set up: nothing more to change ...
    code, out, err = run(setup, [task, "--connect", url(sim), "--camera", "keep"])
    assert code == 0 and "every parameter the plan needs" in out, out + err
    # ... and the stock simulator flies the plan without fly's pre-flight complaining
    code, out, err = run(fly, [task, "--connect", url(sim), "-o", tmp_path / "run", "--quiet"])
    assert code == 0, out + err


def test_a_parameter_the_vehicle_lacks_never_passes(sim, task):
    # the built-in simulator has no SERVOn_FUNCTION: a servo camera cannot be wired up on it
    code, out, err = run(setup, [task, "--connect", url(sim), "--write"])
    assert code == 2, out + err
    assert rows(out)["SERVOn_FUNCTION"] == "MISSING"
    assert "SERVOn_FUNCTION: the vehicle has no such parameter" in err


def test_gcs_id_follows_the_source_system(sim, task):
    code, out, err = run(setup, [task, "--connect", url(sim), "--camera", "none", "--write",
                                 "--source-system", "7"])
    assert code == 0, out + err
    assert sim.call(lambda ap: ap.params["SYSID_MYGCS"]) == 7


def test_no_heartbeat_is_exit_2(task):
    import socket

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    try:
        code, _out, err = run(setup, [task, "--connect", f"udpout:127.0.0.1:{s.getsockname()[1]}",
                                      "--heartbeat-timeout", "1"])
    finally:
        s.close()
    assert code == 2 and "no heartbeat" in err


def test_bad_task_is_exit_2(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("pattern: nope\n")
    code, _out, err = run(setup, [bad, "--connect", "udpout:127.0.0.1:9"])
    assert code == 2 and "bad.yaml" in err


# ---- the parameter logic on other firmware versions --------------------------------------------------


PLAN = make_plan(name="p", vehicle={"speed": 17.0, "altitude": 100.0, "min_turn_radius": 50.0},
                 actions={"take_photo": {"camera": "mavlink"}})


def needs_by_name(params, plan=None, **kw):
    plan = plan or PLAN
    out = vs.failsafe_needs(params, kw.get("gcs", 255)) + vs.battery_needs(params, kw.get("voltage", 12.6)) \
        + vs.landing_needs(params) + vs.camera_needs(params, plan, kw.get("camera", "servo"))
    return {n.name or "/".join(n.candidates): n for n in out}


def test_renamed_parameters_are_resolved_from_the_vehicles_list():
    new = {"MAV_GCS_SYSID": 255, "AIRSPEED_CRUISE": 22, "ROLL_LIMIT_DEG": 65}
    old = {"SYSID_MYGCS": 200, "TRIM_ARSPD_CM": 2200, "LIM_ROLL_CD": 4500}
    assert vs.resolve(new, vs.GCS_ID) == "MAV_GCS_SYSID" and vs.resolve(old, vs.GCS_ID) == "SYSID_MYGCS"
    assert vs.resolve(old, vs.CRUISE) == "TRIM_ARSPD_CM" and vs.resolve(old, vs.ROLL_LIMIT) == "LIM_ROLL_CD"
    gcs = needs_by_name(old)["SYSID_MYGCS"]
    assert gcs.status == "set" and gcs.new == 255 and gcs.current == 200


def test_missing_parameters_are_missing_not_ok():
    got = needs_by_name({})
    for key in ("FS_LONG_ACTN", "FS_GCS_ENABL", "MAV_GCS_SYSID/SYSID_MYGCS", "BATT_FS_LOW_ACT", "RTL_AUTOLAND",
                "CAM1_TYPE", "SERVOn_FUNCTION"):
        assert got[key].status == "missing", key
        assert got[key].status not in vs.changes(list(got.values()))


def test_fence_needs(task):
    from iterplan_compiler.compile import compile_task_file

    plan = compile_task_file(task).plan
    fence = {n.name: n for n in vs.fence_needs({"FENCE_TYPE": 3, "FENCE_ACTION": 0, "FENCE_ALT_MAX": 100,
                                                 "FENCE_RADIUS": 300, "FENCE_ENABLE": 0}, plan)}
    assert fence["FENCE_TYPE"].new == 7                      # the polygon bit added, the others kept
    assert fence["FENCE_ACTION"].new == 1
    assert fence["FENCE_ALT_MAX"].new > 100                  # the ceiling clears the plan's 100 m
    assert fence["FENCE_RADIUS"].status == "set" and fence["FENCE_RADIUS"].new > 300   # holds the workspace
    assert fence["FENCE_ENABLE"].status == "info"            # fly enables it once the fence is uploaded
    assert all(n.status == "missing" for n in vs.fence_needs({}, plan) if n.name is None)


def test_camera_output_choice():
    params = {"CAM1_TYPE": 0, "SERVO1_FUNCTION": 4, "SERVO9_FUNCTION": 0, "SERVO10_FUNCTION": 0,
              "RELAY1_FUNCTION": 1, "RELAY2_FUNCTION": 0}
    servo = needs_by_name(params)
    assert servo["CAM1_TYPE"].new == 1 and servo["CAM1_TYPE"].reboot
    assert servo["SERVO9_FUNCTION"].new == 10                  # the first free AUX output
    wired = needs_by_name({**params, "SERVO10_FUNCTION": 10, "CAM1_TYPE": 1})
    assert wired["SERVO10_FUNCTION"].status == "ok" and wired["CAM1_TYPE"].status == "ok"
    relay = needs_by_name(params, camera="relay")
    assert relay["CAM1_TYPE"].new == 2 and relay["RELAY2_FUNCTION"].new == 4   # RELAY1 is a plain relay
    busy = needs_by_name({"CAM1_TYPE": 0, "SERVO9_FUNCTION": 33}, camera="servo")
    assert busy["SERVOn_FUNCTION"].status == "fail"
    hook_only = make_plan(name="p", actions={"take_photo": {"camera": "hook", "hook": "m:f"}})
    assert vs.camera_needs(params, hook_only) == []


def test_battery_threshold_from_the_measured_voltage():
    four_cells = needs_by_name({"BATT_FS_LOW_ACT": 0, "BATT_LOW_VOLT": 0, "BATT_LOW_MAH": 0}, voltage=16.4)
    assert four_cells["BATT_LOW_VOLT"].new == 14.0
    unknown = needs_by_name({"BATT_FS_LOW_ACT": 1, "BATT_LOW_VOLT": 0, "BATT_LOW_MAH": 0}, voltage=None)
    assert unknown["BATT_LOW_VOLT"].status == "fail"
    by_mah = needs_by_name({"BATT_FS_LOW_ACT": 1, "BATT_LOW_VOLT": 0, "BATT_LOW_MAH": 600})
    assert by_mah["BATT_LOW_MAH"].status == "ok"


def test_param_file_round_trip(tmp_path):
    path = vs.write_param_file(tmp_path / "a.param", {"FS_LONG_ACTN": 1.0, "BATT_LOW_VOLT": 10.5}, "header")
    assert path.read_text().splitlines() == ["# header", "FS_LONG_ACTN,1", "BATT_LOW_VOLT,10.5"]
    (tmp_path / "b.param").write_text("# MAVProxy style\nFS_LONG_ACTN      1.000000\nRTL_AUTOLAND\t1 # comment\n")
    assert vs.read_param_file(tmp_path / "b.param") == {"FS_LONG_ACTN": 1.0, "RTL_AUTOLAND": 1.0}


def test_setup_against_the_sim_vehicle_command(tmp_path, task, run_cli):
    """The installed commands, as a user runs them: `iterplan sim-vehicle` with its defaults, then setup."""
    import re
    import signal
    import subprocess

    from conftest import iterplan_exe

    proc = subprocess.Popen([iterplan_exe(), "sim-vehicle", "--listen", "udp:127.0.0.1:0", "--speedup", "20"],
                            stdout=subprocess.PIPE, text=True)
    try:
        port = re.search(r"udp:127\.0\.0\.1:(\d+)", proc.stdout.readline()).group(1)
        code, out, err = run_cli("setup", task, "--connect", f"udpout:127.0.0.1:{port}", "--camera", "keep",
                                 "--write", "--save", tmp_path / "sim.param")
        assert code == 0, out + err
        code, out, err = run_cli("setup", task, "--connect", f"udpout:127.0.0.1:{port}", "--camera", "keep")
        assert code == 0 and "every parameter the plan needs" in out, out + err
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(10)
    assert vs.read_param_file(tmp_path / "sim.param")["RTL_AUTOLAND"] == 1


def test_setup_reads_a_compiled_directory(sim, task, tmp_path):
    from iterplan_compiler.compile import compile_task_file

    compile_task_file(task).write(tmp_path / "compiled")
    code, out, err = run(setup, [tmp_path / "compiled", "--connect", url(sim), "--camera", "none"])
    assert code == 1 and out.startswith("ordered_small:"), out + err
