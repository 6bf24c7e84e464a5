"""One flight on a MAVLink vehicle, from a connected aircraft to a landed one.

The steps every flight takes, whoever starts it (``iterplan fly`` or the
MAVProxy module): write ``fence.plan`` and upload the geofence, fetch the
parameters and run the pre-flight checks, upload the take-off and landing
mission, fly the plan with a journal (``run_flight``), bring the aircraft home
as the plan says. Failures before take-off are ``SetupFailed`` (nothing flew);
failures in flight end the run with the aircraft in its safe state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

from .errors import InputError
from .geofence import Geofence, GeofenceError
from .journal import run_flight
from .mavlink import FlightError, VehicleSetupError
from .plan import Plan
from .preflight import PreflightError, check_or_raise, flyable_turn_radius
from .vehicle import FlightVehicle


class SetupFailed(InputError):
    """The flight could not start: nothing flew (exit code 2)."""


def home_threshold(plan: Plan) -> float:
    """How far the autopilot's home may lie from the plan's: 2 cells, at least 100 m."""
    return max(2.0 * float(plan.workspace.grid.cell_size), 100.0)


def check_home(plan: Plan, vehicle, *, use_vehicle_home: bool = False, fence_margin=None,
               status=lambda text: None) -> None:
    """Compare the autopilot's home with the plan's; refuse (SetupFailed) beyond ``home_threshold``.

    With ``use_vehicle_home`` the flight takes off and lands from the autopilot's home instead, if
    that lies inside the plan's fence. The autopilot takes off and RTLs to its own home whatever
    the plan says: a plan flown from elsewhere crosses its fence on the climb-out.
    """
    if vehicle.home_latlon is None:
        raise SetupFailed("the autopilot reported no home position (HOME_POSITION)")
    lat, lon = vehicle.home_latlon
    x, y = vehicle.local(lat, lon)
    hx, hy = vehicle.home_xy
    d = math.hypot(x - hx, y - hy)
    plat, plon = vehicle.latlon(hx, hy)
    if d <= home_threshold(plan):
        status(f"the autopilot's home is {d:.0f} m from the plan's")
        return
    both = (f"the autopilot's home ({lat:.6f}, {lon:.6f}) is {d:.0f} m from the plan's "
            f"({plat:.6f}, {plon:.6f})")
    if not use_vehicle_home:
        raise SetupFailed(f"{both}: move the aircraft (SITL: start --home {plat:.6f},{plon:.6f},ALT,HDG), "
                          "set vehicle.home in the task to the autopilot's, or fly with --use-vehicle-home")
    if not Geofence.from_plan(plan, margin=fence_margin).contains_xy(x, y):
        raise SetupFailed(f"{both} and outside the plan's fence: --use-vehicle-home needs a home inside it")
    vehicle.home_xy = (x, y)
    status(f"{both}: taking off and landing from the autopilot's home (--use-vehicle-home)")


def _flyable(plan: Plan, params: dict, vehicle) -> Plan:
    """The plan with the turn radius the aircraft flies, when the task asked for a tighter one
    (the pre-flight warned: "turn radius (L1)"); the vehicle's guidance is told too."""
    v = plan.vehicle
    rho = flyable_turn_radius(params, float(v.speed), float(v.min_turn_radius))
    if rho <= float(v.min_turn_radius) or not hasattr(vehicle, "set_turn_radius"):
        return plan
    vehicle.set_turn_radius(rho)
    return replace(plan, vehicle=replace(v, min_turn_radius=rho))


@dataclass
class Flight:
    """What a flight produced."""

    result: object   # runtime.mission.RunResult
    landing: str     # how the aircraft ended ("landed", "RTL", ...)


def fly_plan(plan: Plan, controller, vehicle: FlightVehicle, rundir: Path, *, force: bool = False, fence_margin=None,
             gcs_sysid: int = 255, snapshot=None, seed=None, progress=None, locations=None,
             status=lambda text: None, use_vehicle_home: bool = False) -> Flight:
    """Set up the connected ``vehicle`` and fly ``plan``; raise SetupFailed if it cannot start."""
    # a resumed flight armed where it armed: its home is the autopilot's, whatever this run was told
    check_home(plan, vehicle, use_vehicle_home=use_vehicle_home or snapshot is not None, fence_margin=fence_margin,
               status=status)
    try:
        if snapshot is None and vehicle.armed:
            # just landed: ArduPlane disarms by itself; wait, since the take-off's climb-out (and so
            # the fence that must hold it) is planned along the heading the aircraft has once disarmed
            vehicle.wait_disarmed()
        keep = vehicle.landing_points() + vehicle.climb_out_points()
        fence = Geofence.from_plan(plan, margin=fence_margin, keep_inside=keep)
        fence.write_qgc(rundir / "fence.plan", home=(*vehicle.latlon(*vehicle.home_xy), 0.0),
                        cruise_speed=float(plan.vehicle.speed))
        params = vehicle.fetch_params()
        checks = check_or_raise(params, plan, force=force, fence=fence, gcs_sysid=gcs_sysid)
        forced = [c for c in checks if not c.ok]
        for c in checks:
            if c.ok and c.warning:
                status(f"pre-flight warning: {c}")
        for c in forced:
            status(f"pre-flight (forced): {c}")
        plan = _flyable(plan, params, vehicle)
        vehicle.upload_fence(fence)
        if not vehicle.armed:
            vehicle.prepare_mission()
        elif snapshot is None:
            raise SetupFailed("the vehicle is already armed: start a new mission on the ground, "
                              "or --resume a journalled one")
    except (PreflightError, GeofenceError, VehicleSetupError) as err:
        raise SetupFailed(str(err)) from None
    except FlightError as err:
        raise SetupFailed(f"setting up the vehicle failed: {err}") from None
    verdict = (f"pre-flight forced past {len(forced)} failed check{'s' if len(forced) != 1 else ''}" if forced
               else "pre-flight checks passed")
    status(f"{verdict}; fence ({len(fence.exclusions)} exclusions) uploaded; flying {plan.name} into {rundir}")

    def on_done(outcome):
        if outcome.reason == "done":
            vehicle.return_home()

    try:
        result = run_flight(plan, controller, vehicle, rundir, seed=seed, progress=progress, locations=locations,
                            geofence=fence, resume=snapshot, on_done=on_done)
    except VehicleSetupError as err:  # a refused arm: nothing flew
        raise SetupFailed(str(err)) from None
    except BaseException as err:  # a bug or ^C must not leave the aircraft circling its last target
        vehicle.safe_state(f"runtime stopped: {type(err).__name__}: {err}")
        raise
    return Flight(result, vehicle.wait_landed())
