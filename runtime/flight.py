"""One flight on a MAVLink vehicle, from a connected aircraft to a landed one.

The steps every flight takes, whoever starts it (``iterplan fly`` or the
MAVProxy module): write ``fence.plan`` and upload the geofence, fetch the
parameters and run the pre-flight checks, upload the take-off and landing
mission, fly the plan with a journal (``run_flight``), bring the aircraft home
as the plan says. Failures before take-off are ``SetupFailed`` (nothing flew);
failures in flight end the run with the aircraft in its safe state.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .errors import InputError
from .geofence import Geofence, GeofenceError
from .journal import run_flight
from .mavlink import FlightError, VehicleSetupError
from .plan import Plan
from .preflight import PreflightError, check_or_raise
from .vehicle import FlightVehicle


class SetupFailed(InputError):
    """The flight could not start: nothing flew (exit code 2)."""


@dataclass
class Flight:
    """What a flight produced."""

    result: object   # runtime.mission.RunResult
    landing: str     # how the aircraft ended ("landed", "RTL", ...)


def fly_plan(plan: Plan, controller, vehicle: FlightVehicle, rundir: Path, *, force: bool = False, fence_margin=None,
             gcs_sysid: int = 255, snapshot=None, seed=None, progress=None, locations=None,
             status=lambda text: None) -> Flight:
    """Set up the connected ``vehicle`` and fly ``plan``; raise SetupFailed if it cannot start."""
    try:
        fence = Geofence.from_plan(plan, margin=fence_margin, keep_inside=vehicle.landing_points())
        fence.write_qgc(rundir / "fence.plan", home=(*vehicle.latlon(*vehicle.home_xy), 0.0),
                        cruise_speed=float(plan.vehicle.speed))
        params = vehicle.fetch_params()
        forced = [c for c in check_or_raise(params, plan, force=force, fence=fence, gcs_sysid=gcs_sysid)
                  if not c.ok]
        for c in forced:
            status(f"pre-flight (forced): {c}")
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
    checks = (f"pre-flight forced past {len(forced)} failed check{'s' if len(forced) != 1 else ''}" if forced
              else "pre-flight checks passed")
    status(f"{checks}; fence ({len(fence.exclusions)} exclusions) uploaded; flying {plan.name} into {rundir}")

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
