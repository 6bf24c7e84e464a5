"""Real ArduPlane SITL (ArduPilot's own flight code): every shipped task through the CLI as a user
runs it (``iterplan setup ... --write`` then ``iterplan fly ... --connect tcp:127.0.0.1:PORT``), and
the faults the built-in simulator tests cover (runtime killed and resumed, pilot override, link
loss, low battery). Each test starts its own SITL (tests/sitl.py: own instance, own work directory,
own network namespace where possible, loopback only) and kills it afterwards.

Skipped without $ITERPLAN_SITL (.ci/run sets it when the shared SITL folder exists beside the repository).
Every shipped task tracks as ``fly --sim`` predicts (issue 10, item 6; figures in docs/flying.md,
"Where the next path starts"). Nothing here asserts how fast anything is.
"""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from iterplan_compiler.compile import compile_task_file

import sitl as sitl_mod
from conftest import TASKS, iterplan_exe
from fly_sim_helpers import events
from lossy_link import Mangler
from small_tasks import ORDERED

pytestmark = pytest.mark.skipif(sitl_mod.skip_reason() is not None, reason=sitl_mod.skip_reason() or "")

SPEEDUP = 20.0
FBWA, RTL, GUIDED = 5, 11, 15
FLIGHT_TIMEOUT = 600.0   # wall seconds: a bound, never a measurement
CI_PARAMS = Path(__file__).with_name("sitl_ci.parm")   # FS_LONG_TIMEOUT for a loaded machine (see the file)

NEMO_SMALL = """pattern: find_nemo
name: nemo_small
description: Nine cells next to home; Nemo is in sight at the first one reached, so the plane stays.
workspace:
  grid: {origin: {lat: -35.3650, lon: 149.1630}, cell_size: 50, rows: 8, cols: 8, heading: 90}
regions:
  island: {rect: {rows: [3, 5], cols: [3, 5]}}
sensors:
  interest: {about: next, region: island}
  nemo:
    about: current
    scenario:
      cells: [[3, 3], [3, 4], [3, 5], [4, 3], [4, 4], [4, 5], [5, 3], [5, 4], [5, 5]]
      initially_present: true
      disappear_rate: 0.01
      appear_rate: 0.0001
      seed: 329      # with it Nemo stays in sight at the cells reached first for their first 120 s, and goes
actions:
  take_photo: {camera: mavlink}
vehicle:
  speed: 17
  min_turn_radius: 50
  altitude: 100
  home: {lat: -35.3650, lon: 149.1630, heading: 90}
iterator: {sorter: distance, arrival: rows}
"""


def task_path(name: str) -> Path:
    return TASKS / f"{name}.yaml"


def task_home(task: Path) -> tuple[float, float, float, float]:
    doc = yaml.safe_load(task.read_text())
    home = (doc.get("vehicle") or {}).get("home") or {}
    origin = doc["workspace"]["grid"]["origin"]
    return (float(home.get("lat", origin["lat"])), float(home.get("lon", origin["lon"])), 584.0,
            float(home.get("heading", 90.0)) % 360)


def iterplan(s: sitl_mod.Sitl, *args, timeout: float = FLIGHT_TIMEOUT) -> subprocess.CompletedProcess:
    """The installed ``iterplan`` run in SITL's network."""
    return s.run([iterplan_exe(), *args], timeout=timeout)


def setup_vehicle(s: sitl_mod.Sitl, task: Path) -> subprocess.CompletedProcess:
    r = iterplan(s, "setup", task, "--connect", s.url, "--write", "--reboot", timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    return r


def fly_args(s: sitl_mod.Sitl, task: Path, rundir: Path, url: str | None = None) -> list:
    return ["fly", task, "--connect", url or s.url, "--speedup", SPEEDUP, "-o", rundir, "--quiet"]


def arrived(rundir: Path) -> list[tuple[int, int]]:
    return [(e["loc"]["row"], e["loc"]["col"]) for e in events(rundir) if e.get("label") == "arrived"]


def summary(rundir: Path) -> dict:
    return json.loads((rundir / "summary.json").read_text())


def missed(stderr: str) -> int:
    return len(re.findall(r"missed the target", stderr))


@pytest.fixture
def start_sitl(tmp_path):
    """start_sitl(task=None, params=()) -> a started Sitl at the task's home; killed afterwards."""
    made = []

    def factory(task: Path | None = None, **kw):
        home = task_home(task) if task is not None else (-35.3650, 149.1630, 584.0, 90.0)
        kw["params"] = [CI_PARAMS, *kw.get("params", ())]
        s = sitl_mod.Sitl(tmp_path / f"sitl{len(made)}", home=home, speedup=SPEEDUP, **kw)
        made.append(s)
        return s.start()
    yield factory
    for s in made:
        s.stop()


@pytest.fixture
def companion():
    """companion(sitl) -> a silent safety pilot (tests/sitl.py Companion.attach) on SERIAL1; closed afterwards.

    Attach it once ``iterplan fly`` runs: fly boots SITL and waits until the autopilot is ready itself.
    """
    made = []

    def factory(s):
        c = sitl_mod.Companion(s)
        made.append(c)
        return c.attach()
    yield factory
    for c in made:
        c.close()


# ---- one flight per shipped task, shared by the tests that look at it ------------------------------------


class Flights:
    """Each shipped task flown once on SITL (setup, then fly at once) and once on ``fly --sim``,
    cached for the module."""

    def __init__(self, base: Path):
        self.base = base
        self.sitl_runs: dict[str, dict] = {}
        self.sim_runs: dict[str, dict] = {}

    def sitl(self, name: str) -> dict:
        if name not in self.sitl_runs:
            task, out = task_path(name), self.base / name
            s = sitl_mod.Sitl(out / "sitl", home=task_home(task), speedup=SPEEDUP, params=[CI_PARAMS])
            try:
                s.start()
                setup_vehicle(s, task)
                # fly right after setup, as a user would: no other ground station helps it arm
                r = iterplan(s, *fly_args(s, task, out / "run"))
                self.sitl_runs[name] = {"code": r.returncode, "out": r.stdout, "err": r.stderr, "rundir": out / "run"}
            finally:
                s.stop()
        return self.sitl_runs[name]

    def sim(self, name: str) -> dict:
        if name not in self.sim_runs:
            rundir = self.base / name / "sim"
            r = subprocess.run([iterplan_exe(), "fly", str(task_path(name)), "--sim", "--speedup", "25", "-o",
                                str(rundir), "--quiet"], capture_output=True, text=True, timeout=FLIGHT_TIMEOUT)
            self.sim_runs[name] = {"code": r.returncode, "out": r.stdout, "err": r.stderr, "rundir": rundir}
        return self.sim_runs[name]


@pytest.fixture(scope="module")
def flights(tmp_path_factory):
    return Flights(tmp_path_factory.mktemp("sitl_flights"))


ALL = ["cover", "find_nemo", "fire_patrol", "ordered_patrol", "search_and_map"]
assert sorted(p.stem for p in TASKS.glob("*.yaml")) == ALL, "a new shipped task needs its SITL entries here"


@pytest.mark.parametrize("name", ALL)
def test_task_flies_to_its_end(flights, name):
    run = flights.sitl(name)
    assert run["code"] == 0, run["out"] + run["err"][-3000:]
    s = summary(run["rundir"])
    assert s["outcome"] == "done"
    assert "aircraft: landed" in run["out"]
    if name != "ordered_patrol":   # which ends on its 4th arrival, wherever the iterator is
        assert s["locations_processed"] == s["locations"]
    assert s["arrivals"] == len(arrived(run["rundir"])) and s["arrivals"] > 0
    assert s["photos"] > 0


@pytest.mark.parametrize("name", ALL)
def test_task_tracks_as_the_simulator_predicts(flights, name):
    """At most 1 missed approach per 50 arrivals; distance and mission time within 15 % of fly --sim.

    Every path after an arrival starts from the location reached, on its arrival heading
    (``HybridLayer._start_pose``), not from where each aircraft happened to be when it declared
    the arrival: search and map's mapping turn-backs (rows 2 rho apart) and the order of
    find_nemo's search after a stay no longer depend on a few metres of tracking or on timing.
    """
    run, sim = flights.sitl(name), flights.sim(name)
    assert run["code"] == 0 and sim["code"] == 0, run["err"][-2000:] + sim["err"][-2000:]
    s, p = summary(run["rundir"]), summary(sim["rundir"])
    assert missed(run["err"]) <= s["arrivals"] / 50
    assert abs(s["distance"] - p["distance"]) <= 0.15 * p["distance"]
    assert abs(s["mission_time"] - p["mission_time"]) <= 0.15 * p["mission_time"]


def test_stay_over_a_location(start_sitl, tmp_path):
    """Nemo is in sight at the first cell reached: the plane must circle it (GUIDED loiter) until it is gone."""
    task = tmp_path / "nemo_small.yaml"
    task.write_text(NEMO_SMALL)
    s = start_sitl(task)
    setup_vehicle(s, task)
    rundir = tmp_path / "run"
    r = iterplan(s, *fly_args(s, task, rundir))
    assert r.returncode == 0, r.stderr[-3000:]
    photos = [e for e in events(rundir) if e.get("label") == "take_photo"]
    assert photos and summary(rundir)["locations_processed"] == 64


# ---- as a user would: setup, then fly at once -------------------------------------------------------------


@pytest.mark.parametrize("name", ALL)
def test_task_arms_right_after_setup(flights, name):
    """No ground station helps: ``iterplan fly`` itself waits until the autopilot can arm, and arms."""
    run = flights.sitl(name)
    assert "autopilot ready: 3D fix, EKF origin" in run["err"], run["err"][-2000:]
    assert "never became armable" not in run["err"] and "refused" not in run["err"], run["err"][-2000:]
    assert any(e.get("label") == "airborne" for e in events(run["rundir"])), run["err"][-2000:]


def test_stock_parameters_are_refused_before_anything_flies(start_sitl, tmp_path):
    task = task_path("fire_patrol")
    s = start_sitl(task)
    r = iterplan(s, *fly_args(s, task, tmp_path / "run"), timeout=120)
    assert r.returncode == 2, r.stderr
    assert "FS_LONG_ACTN = 0" in r.stderr and "BATT_FS_LOW_ACT = 0" in r.stderr
    assert "RTL_AUTOLAND = 0" in r.stderr   # the firmware would refuse to arm with our DO_LAND_START
    # forced past them, the autopilot itself refuses: fly says so, with its reason, and never claims a pass
    r = iterplan(s, *fly_args(s, task, tmp_path / "forced"), "--force", timeout=300)
    assert r.returncode == 2, r.stderr
    assert "pre-flight forced past" in r.stderr and "pre-flight checks passed" not in r.stderr
    assert "never became armable" in r.stderr and "RTL_AUTOLAND" in r.stderr.splitlines()[-1], r.stderr[-2000:]


# ---- setup on the real firmware -----------------------------------------------------------------------


def test_setup_from_stock_writes_reads_back_and_the_file_loads_in_arduplane(start_sitl, tmp_path):
    task = task_path("fire_patrol")
    s = start_sitl(task)
    r = iterplan(s, "setup", task, "--connect", s.url, timeout=120)
    assert r.returncode == 1, r.stdout + r.stderr            # changes needed, none written
    assert re.search(r"\[SET\s*\] FS_LONG_ACTN\s+0 -> 1", r.stdout)
    assert re.search(r"\[SET\s*\] RTL_AUTOLAND\s+0 -> 1", r.stdout)
    assert re.search(r"\[ok\s*\] MAV_GCS_SYSID\s+255", r.stdout)   # this firmware's name, not SYSID_MYGCS
    assert "SYSID_MYGCS" not in r.stdout
    saved = tmp_path / "plane.param"
    r = iterplan(s, "setup", task, "--connect", s.url, "--write", "--reboot", "--save", saved, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "reboot accepted" in r.stdout
    sitl_mod.Companion(s).ready().close()                      # boots again (and could arm)
    r = iterplan(s, "setup", task, "--connect", s.url, timeout=120)
    assert r.returncode == 0 and "every parameter the plan needs" in r.stdout, r.stdout + r.stderr
    # the saved file, given to a fresh SITL as a defaults file, sets it up as well
    fresh = start_sitl(task, params=[saved])
    r = iterplan(fresh, "setup", task, "--connect", fresh.url, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr


# ---- faults, on fire patrol --------------------------------------------------------------------------------


def flying(s, task, rundir, companion=None, url=None):
    """Set up, start ``iterplan fly`` (it boots SITL and waits until it can arm), attach a safety pilot."""
    setup_vehicle(s, task)
    proc = s.popen([iterplan_exe(), *fly_args(s, task, rundir, url=url)], stdout=subprocess.PIPE,
                   stderr=subprocess.PIPE, text=True)
    return proc, (companion(s) if companion is not None else None)


def wait_for(cond, timeout=300.0, what="condition", proc=None):
    deadline = time.monotonic() + timeout
    while not cond():
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"fly ended before {what}: {proc.communicate()}")
        if time.monotonic() > deadline:
            raise TimeoutError(f"no {what} within {timeout} s")
        time.sleep(0.01)


def test_killed_runtime_resumes_from_the_journal(start_sitl, tmp_path):
    task = task_path("fire_patrol")
    s = start_sitl(task)
    rundir = tmp_path / "run"
    proc, _ = flying(s, task, rundir)
    try:
        wait_for(lambda: len(arrived(rundir)) >= 2, what="two arrivals", proc=proc)
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert json.loads((rundir / "journal.json").read_text())["final"] is None
    r = iterplan(s, "fly", task, "--connect", s.url, "--resume", rundir, "--quiet")
    assert r.returncode == 0, r.stderr[-3000:]
    assert len([e for e in events(rundir) if "resumed" in e]) == 1
    assert summary(rundir)["locations_processed"] == 49
    assert sorted(set(arrived(rundir))) == sorted(arrived(rundir))   # nothing repeated


def test_pilot_takes_over_and_hands_back(start_sitl, companion, tmp_path):
    task = task_path("fire_patrol")
    s = start_sitl(task)
    rundir = tmp_path / "run"
    proc, pilot = flying(s, task, rundir, companion)
    try:
        wait_for(lambda: len(arrived(rundir)) >= 2 and pilot.mode == GUIDED, what="two arrivals", proc=proc)
        pilot.set_mode(FBWA)
        wait_for(lambda: pilot.mode == FBWA, 30, "FBWA")
        before = len(events(rundir))
        # 5 s of vehicle time with the pilot in control: FBWA flies straight on (20 s could leave the fence)
        time.sleep(5.0 / SPEEDUP)
        assert len(events(rundir)) == before         # the plan waits while the pilot flies
        assert pilot.mode == FBWA                    # and never takes control back itself
        pilot.set_mode(GUIDED)
        out, err = proc.communicate(timeout=FLIGHT_TIMEOUT)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err[-3000:]
    assert "the pilot switched to FBWA" in err and "GUIDED is back" in err
    assert summary(rundir)["locations_processed"] == 49


def test_link_loss_is_survived(start_sitl, companion, tmp_path):
    task = task_path("fire_patrol")
    s = start_sitl(task)
    relay = sitl_mod.TcpRelay(s)
    modes = []
    rundir = tmp_path / "run"
    proc, pilot = flying(s, task, rundir, companion, url=f"tcp:127.0.0.1:{relay.port}")
    try:
        wait_for(lambda: len(arrived(rundir)) >= 2, what="two arrivals", proc=proc)
        relay.cut = True
        cut_until = time.monotonic() + 30.0 / SPEEDUP   # 30 s of vehicle time without a link:
        while time.monotonic() < cut_until:             # beyond FS_LONG_TIMEOUT (20 s here)
            modes.append(pilot.mode)
            time.sleep(0.01)
        relay.cut = False
        out, err = proc.communicate(timeout=FLIGHT_TIMEOUT)
    finally:
        if proc.poll() is None:
            proc.kill()
        relay.close()
    assert proc.returncode == 0, err[-3000:]
    assert "link lost" in err and "link restored" in err
    assert RTL in modes                              # the autopilot's own failsafe took over meanwhile
    assert summary(rundir)["locations_processed"] == 49


def test_a_second_flight_after_landing_takes_off_on_the_landing_heading(start_sitl, tmp_path):
    """Fly, land, fly again on the same aircraft: it now faces the way it landed (west here, away from
    the task), its mission's current item is in the landing sequence, and the second take-off must
    still arm, stay inside the fence and finish."""
    task = tmp_path / "ordered_small.yaml"
    task.write_text(ORDERED)
    s = start_sitl(task)
    setup_vehicle(s, task)
    for n in (1, 2):
        rundir = tmp_path / f"run{n}"
        r = iterplan(s, *fly_args(s, task, rundir))
        assert r.returncode == 0, f"flight {n}: " + r.stderr[-3000:]
        assert summary(rundir)["outcome"] == "done"
        assert "fence" not in summary(rundir).get("landing", ""), summary(rundir)
        assert "breach" not in r.stderr, r.stderr[-3000:]
        west = climb_out_westward(rundir)
        assert west > 150.0 if n == 2 else west < -150.0, west   # flight 1 took off east, flight 2 west


def climb_out_westward(rundir: Path) -> float:
    """Metres the take-off ran west of its start by its 12th track point (negative: east)."""
    doc = json.loads((rundir / "track.geojson").read_text())
    line = next(f for f in doc["features"] if f["geometry"]["type"] == "LineString")["geometry"]["coordinates"]
    return (line[0][0] - line[11][0]) * 111_320.0 * 0.8147   # cos(35.365 deg)


PROBE = Path(__file__).with_name("transfer_probe.py")


def test_mission_protocol_survives_drops_and_duplicates(start_sitl, tmp_path):
    """The fence and the mission, uploaded and read back through a link that drops every 4th and
    repeats every 3rd mission-protocol message each way (tests/lossy_link.py)."""
    task = task_path("fire_patrol")
    s = start_sitl(task)
    _, plan = compile_task_file(task).write(tmp_path)
    mangler = Mangler()
    relay = sitl_mod.TcpRelay(s, mangler)
    try:
        r = s.run([sys.executable, PROBE, f"tcp:127.0.0.1:{relay.port}", plan, tmp_path / "run"], timeout=300)
    finally:
        relay.close()
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout.splitlines()[-1])
    assert out["fence"] == out["uploaded"]
    assert out["mission"][1:] == [22, 178, 17, 189, 16, 16, 21]   # TAKEOFF, CHANGE_SPEED, LOITER_UNLIM, ...
    for direction in ("up", "down"):
        assert mangler.total(mangler.dropped, direction) > 0, mangler.dropped
        assert mangler.total(mangler.duplicated, direction) > 0, mangler.duplicated


def test_low_battery_returns_and_lands(start_sitl, companion, tmp_path):
    task = task_path("fire_patrol")
    s = start_sitl(task)
    rundir = tmp_path / "run"
    proc, pilot = flying(s, task, rundir, companion)
    try:
        wait_for(lambda: len(arrived(rundir)) >= 1, what="an arrival", proc=proc)
        pilot.set_param("SIM_BATT_VOLTAGE", 10.0)   # below BATT_LOW_VOLT 10.5 that setup wrote
        out, err = proc.communicate(timeout=FLIGHT_TIMEOUT)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1, err[-3000:]
    assert "battery low" in err and "aircraft: landed" in out
    assert any("battery low" in e.get("error", "") for e in events(rundir))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(pytest.main([__file__, "-v"]))
