"""The autopilot's home against the plan's, the climb-out, and a fence breach reported as one (issue 10, item 4).

On the built-in simulator, started away from the plan's home as SITL is at its default home.
"""

from __future__ import annotations

from test_fly_sim import FIRE_PATROL, SPEEDUP, events, run_fly, until, write_task

from iterplan.commands.fly import SIM_PARAMS
from iterplan.simulators.arduplane import ArduPlaneSimulator

PLAN_HOME = (-35.365, 149.163)


def sim_at(lat: float, lon: float, heading: float, **params) -> ArduPlaneSimulator:
    return ArduPlaneSimulator(listen="udp:127.0.0.1:0", speedup=SPEEDUP, home=(lat, lon, 584.0, heading),
                              params={**SIM_PARAMS, **params}).start()


def fly(sim, task, rundir, *extra):
    return run_fly([str(task), "--connect", f"udpout:127.0.0.1:{sim.port}", "-o", str(rundir), "--quiet", *extra])


def test_a_distant_vehicle_home_is_refused_naming_both_and_the_fix(tmp_path):
    task = write_task(tmp_path, FIRE_PATROL, "fire_patrol")
    sim = sim_at(PLAN_HOME[0] + 0.0027, PLAN_HOME[1], 90.0)   # 300 m north
    try:
        code, out, err = fly(sim, task, tmp_path / "run")
        armed = sim.call(lambda ap: ap.armed)
    finally:
        sim.stop()
    assert code == 2, out + err
    assert "the autopilot's home (-35.362300, 149.163000) is 300 m from the plan's (-35.365000, 149.163000)" in err
    assert "--use-vehicle-home" in err and "vehicle.home" in err
    assert not armed


def test_use_vehicle_home_takes_off_there_and_climbs_out_inside_the_fence(tmp_path):
    """300 m north of the plan's home, facing north (the plan says east): the climb-out runs north."""
    task = write_task(tmp_path, FIRE_PATROL, "fire_patrol")
    rundir = tmp_path / "run"
    sim = sim_at(PLAN_HOME[0] + 0.0027, PLAN_HOME[1], 0.0)
    try:
        code, out, err = fly(sim, task, rundir, "--use-vehicle-home")
        breaches = sim.call(lambda ap: ap.fence_breach_count)
        east, north = sim.call(lambda ap: ap.east_north)   # from the autopilot's home
    finally:
        sim.stop()
    assert code == 0, out + err
    assert "taking off and landing from the autopilot's home (--use-vehicle-home)" in err
    assert breaches == 0 and "fence breached" not in err
    assert "aircraft: landed" in out and abs(east) < 150 and abs(north) < 150   # landed at the autopilot's home


def test_a_fence_breach_is_reported_as_a_breach_not_as_the_pilot(tmp_path):
    task = write_task(tmp_path, FIRE_PATROL, "fire_patrol")
    rundir = tmp_path / "run"
    sim = sim_at(*PLAN_HOME, 90.0, FENCE_TYPE=5, FENCE_ALT_MAX=200)   # a ceiling, and the polygon

    def lower_the_ceiling():
        # once the plan flies, a ceiling below it: the autopilot's FENCE_ACTION takes RTL
        if until(lambda: any(e.get("label") == "arrived" for e in events(rundir)), 120):
            sim.call(lambda ap: ap.params.set("FENCE_ALT_MAX", 60))
    import threading
    t = threading.Thread(target=lower_the_ceiling, daemon=True)
    t.start()
    try:
        code, out, err = fly(sim, task, rundir)
    finally:
        sim.stop()
        t.join(5)
    assert code == 1, out + err
    assert "breached the geofence" in err
    assert "the pilot switched" not in err
