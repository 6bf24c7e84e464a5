"""Pre-flight checks of an ArduPlane against a plan, before anything is armed.

Each check reads the autopilot's parameters (as fetched over MAVLink) and the
plan, and says what is wrong and how to fix it. ``iterplan fly`` refuses to fly
when any check fails, unless ``--force``.

ArduPlane specifics the checks rely on:

* link loss: the *long* failsafe's action ``FS_LONG_ACTN`` must be 1 (RTL).
  Beware: 0 means "continue" in AUTO, i.e. a plane that lost its onboard
  computer would circle its last guided target until the battery dies. The
  GCS failsafe (``FS_GCS_ENABL``) must be on for the loss of *our* heartbeats
  to count at all, and it watches ``MAV_GCS_SYSID`` (``SYSID_MYGCS`` before 4.7).
* landing: ``RTL_AUTOLAND`` != 0 when the mission has a DO_LAND_START (automatic landing).
* battery: ``BATT_FS_LOW_ACT`` != 0 and a threshold that can trigger it.
* geofence: the ``FENCE_*`` parameters exist (the firmware has a fence to upload to).
* speed: the plan's speed within ``AIRSPEED_MIN``..``AIRSPEED_MAX``
  (``ARSPD_FBW_MIN``/``MAX`` before 4.5).
* turning: the plan's minimum turn radius not tighter than a coordinated turn
  at the roll limit, V^2 / (g tan(roll)) (``ROLL_LIMIT_DEG``, or ``LIM_ROLL_CD``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import InputError
from .plan import Plan

G = 9.80665
ALTITUDE_BAND = (30.0, 150.0)   # metres above home: terrain clearance .. a typical legal ceiling
DEFAULT_ROLL_LIMIT = 45.0       # ArduPlane's default roll limit, degrees
GCS_SYSID = ("MAV_GCS_SYSID", "SYSID_MYGCS")   # newest name first (4.7 renamed it)


@dataclass
class Check:
    """One check's result: ``ok``, what was found and, when not ok, how to fix it."""

    name: str
    ok: bool
    message: str
    fix: str = ""
    warning: bool = False   # passed, but worth telling the operator

    def __str__(self) -> str:
        mark = "FAIL" if not self.ok else ("warn" if self.warning else "ok  ")
        return f"[{mark}] {self.name}: {self.message}" + (
            f" -- fix: {self.fix}" if (not self.ok or self.warning) and self.fix else "")


class PreflightError(InputError):
    """One or more checks failed (the message lists them all; exit 2: nothing flew)."""

    def __init__(self, failed: list[Check]):
        super().__init__("pre-flight checks failed (use --force to fly anyway):\n  "
                         + "\n  ".join(str(c) for c in failed))
        self.failed = failed


def _first(params: dict, *names):
    for n in names:
        if n in params:
            return n, float(params[n])
    return None, None


def cruise_speed(params: dict) -> float | None:
    """Cruise airspeed in m/s: AIRSPEED_CRUISE (>= 4.5) or TRIM_ARSPD_CM / 100 (older)."""
    if "AIRSPEED_CRUISE" in params:
        return float(params["AIRSPEED_CRUISE"])
    if "TRIM_ARSPD_CM" in params:
        return float(params["TRIM_ARSPD_CM"]) / 100.0
    return None


def airspeed_limits(params: dict) -> tuple[float | None, float | None]:
    """(min, max) airspeed, m/s, whichever parameter names the firmware has."""
    _, lo = _first(params, "AIRSPEED_MIN", "ARSPD_FBW_MIN")
    _, hi = _first(params, "AIRSPEED_MAX", "ARSPD_FBW_MAX")
    return lo, hi


def roll_limit(params: dict) -> tuple[float, str]:
    """(degrees, where it came from)."""
    if "ROLL_LIMIT_DEG" in params:
        return float(params["ROLL_LIMIT_DEG"]), "ROLL_LIMIT_DEG"
    if "LIM_ROLL_CD" in params:
        return float(params["LIM_ROLL_CD"]) / 100.0, "LIM_ROLL_CD"
    return DEFAULT_ROLL_LIMIT, "ArduPlane default"


def min_turn_radius(speed: float, roll_deg: float) -> float:
    """Radius of a level coordinated turn at ``speed`` m/s banked ``roll_deg``."""
    return speed * speed / (G * math.tan(math.radians(max(1.0, min(roll_deg, 85.0)))))


def run_checks(params: dict, plan: Plan, *, gcs_sysid: int = 255, fence=None,
               altitude_band: tuple[float, float] = ALTITUDE_BAND) -> list[Check]:
    """Every check, passed or failed, in a fixed order."""
    from runtime.workspace import home_pose

    v = plan.vehicle
    speed, rho, alt = float(v.speed), float(v.min_turn_radius), float(v.altitude)
    home = home_pose(plan)[:2]
    landing = plan.vehicle.landing.value == "automatic"
    return (_link_checks(params, gcs_sysid) + _battery_checks(params) + _landing_checks(params, landing)
            + _fence_checks(params, fence, home, alt) + _speed_checks(params, speed)
            + _altitude_checks(alt, altitude_band) + _turn_checks(params, speed, rho))


def _link_checks(params: dict, gcs_sysid: int) -> list[Check]:
    """The link-loss and GCS failsafes."""
    out: list[Check] = []
    act = params.get("FS_LONG_ACTN")
    if act is None:
        out.append(Check("link-loss failsafe", False, "the autopilot has no FS_LONG_ACTN parameter",
                         "use ArduPlane firmware, whose long failsafe returns home"))
    elif int(act) != 1:
        meaning = {0: "continue (in AUTO/GUIDED the plane keeps circling its target)", 2: "glide",
                   3: "deploy parachute"}.get(int(act), "unknown")
        out.append(Check("link-loss failsafe", False, f"FS_LONG_ACTN = {int(act)} ({meaning})",
                         "set FS_LONG_ACTN = 1 (RTL)"))
    else:
        out.append(Check("link-loss failsafe", True, "FS_LONG_ACTN = 1 (RTL)"))
    gcs = params.get("FS_GCS_ENABL")
    if gcs is None:
        out.append(Check("GCS failsafe", False, "the autopilot has no FS_GCS_ENABL parameter",
                         "use ArduPlane firmware with the GCS failsafe"))
    elif int(gcs) == 0:
        out.append(Check("GCS failsafe", False, "FS_GCS_ENABL = 0: losing this computer's link triggers nothing",
                         "set FS_GCS_ENABL = 1 (heartbeat loss)"))
    else:
        # renamed MAV_GCS_SYSID in 4.7: read whichever this firmware has, and never pass on neither
        name, my = _first(params, *GCS_SYSID)
        if name is None:
            out.append(Check("GCS failsafe", False, "the autopilot has neither MAV_GCS_SYSID nor SYSID_MYGCS: "
                             "whose heartbeats its failsafe watches is unknown",
                             "check the firmware (ArduPlane 4.x has one of them)"))
        elif int(my) != int(gcs_sysid):
            out.append(Check("GCS failsafe", False,
                             f"{name} = {int(my)} but iterplan speaks as system {gcs_sysid}",
                             f"set {name} = {gcs_sysid} (or --source-system {int(my)})"))
        else:
            out.append(Check("GCS failsafe", True, f"FS_GCS_ENABL = {int(gcs)}, {name} = {int(my)}"))
    return out


def _battery_checks(params: dict) -> list[Check]:
    """The battery failsafe."""
    out: list[Check] = []
    bact = params.get("BATT_FS_LOW_ACT")
    if bact is None:
        out.append(Check("battery failsafe", False, "no BATT_FS_LOW_ACT parameter", "configure a battery monitor"))
    elif int(bact) == 0:
        out.append(Check("battery failsafe", False, "BATT_FS_LOW_ACT = 0 (no action on low battery)",
                         "set BATT_FS_LOW_ACT = 1 (RTL) or 2 (land), and BATT_LOW_VOLT or BATT_LOW_MAH"))
    elif float(params.get("BATT_LOW_VOLT", 0.0) or 0.0) <= 0 and float(params.get("BATT_LOW_MAH", 0.0) or 0.0) <= 0:
        out.append(Check("battery failsafe", False,
                         f"BATT_FS_LOW_ACT = {int(bact)} but BATT_LOW_VOLT and BATT_LOW_MAH are 0 (it can never trigger)",
                         "set BATT_LOW_VOLT (e.g. 3.5 V per cell) or BATT_LOW_MAH"))
    else:
        out.append(Check("battery failsafe", True, f"BATT_FS_LOW_ACT = {int(bact)}"))
    return out


def _landing_checks(params: dict, automatic: bool) -> list[Check]:
    """RTL_AUTOLAND for the mission's DO_LAND_START (an automatic landing).

    With RTL_AUTOLAND 0 ArduPlane refuses to arm while the mission holds a
    DO_LAND_START ("Arm: DO_LAND_START set and RTL_AUTOLAND disabled", even with
    --force: docs/flying.md).
    """
    if not automatic:
        return []
    value = params.get("RTL_AUTOLAND")
    if value is None:
        return [Check("automatic landing", True, "no RTL_AUTOLAND (older firmware: DO_LAND_START is always allowed)")]
    if int(value) == 0:
        return [Check("automatic landing", False, "RTL_AUTOLAND = 0: the autopilot refuses to arm with the "
                      "mission's DO_LAND_START", "set RTL_AUTOLAND = 1 (fly home, then land via DO_LAND_START)")]
    return [Check("automatic landing", True, f"RTL_AUTOLAND = {int(value)}")]


def _fence_checks(params: dict, fence, home: tuple[float, float], alt: float) -> list[Check]:
    """The fence parameters against the plan's fence and altitude."""
    out: list[Check] = []
    fence_params = [n for n in params if n.startswith("FENCE_")]
    if not fence_params or "FENCE_ENABLE" not in params:
        out.append(Check("geofence", False, "the autopilot has no FENCE_ENABLE parameter: no fence can be uploaded",
                         "use firmware built with the fence (AP_FENCE_ENABLED)"))
    else:
        what = f"{len(fence.mission_items())} vertices to upload" if fence is not None else "uploadable"
        out.append(Check("geofence", True, f"FENCE_* present; {what}"))
        amax = params.get("FENCE_ALT_MAX")
        ftype = int(params.get("FENCE_TYPE", 0))
        if "FENCE_TYPE" in params and not ftype & 4:
            out.append(Check("fence type", False, f"FENCE_TYPE = {ftype} does not enforce polygons: the uploaded "
                             "fence would be ignored", f"set FENCE_TYPE = {ftype | 4} (add 4: polygon)"))
        if fence is not None and ftype & 2 and "FENCE_RADIUS" in params:
            hx, hy = home
            reach = max(math.hypot(x - hx, y - hy) for x, y in fence.inclusion)
            if float(params["FENCE_RADIUS"]) < reach:
                out.append(Check("fence circle", False,
                                 f"the circular fence (FENCE_RADIUS = {float(params['FENCE_RADIUS']):g} m round home) "
                                 f"cuts the workspace, which reaches {reach:.0f} m from home",
                                 f"set FENCE_RADIUS >= {math.ceil(reach)} or FENCE_TYPE = {ftype & ~2} "
                                 "(drop the circle)"))
        if amax is not None and ftype & 1 and float(amax) <= alt:
            out.append(Check("fence ceiling", False,
                             f"FENCE_ALT_MAX = {float(amax):g} m is not above the plan's altitude {alt:g} m",
                             f"raise FENCE_ALT_MAX above {alt:g} m or lower vehicle.altitude"))
    return out


def _speed_checks(params: dict, speed: float) -> list[Check]:
    """The plan's speed within the airspeed limits."""
    out: list[Check] = []
    lo, hi = airspeed_limits(params)
    if lo is None or hi is None:
        out.append(Check("speed", False, "no AIRSPEED_MIN/MAX (or ARSPD_FBW_MIN/MAX) parameters",
                         "check this is an ArduPlane"))
    elif not lo <= speed <= hi:
        out.append(Check("speed", False, f"plan speed {speed:g} m/s is outside the autopilot's "
                         f"{lo:g}..{hi:g} m/s", f"set vehicle.speed within {lo:g}..{hi:g}"))
    else:
        cruise = cruise_speed(params)
        extra = f", cruise {cruise:g} m/s" if cruise is not None else ""
        out.append(Check("speed", True, f"{speed:g} m/s within {lo:g}..{hi:g} m/s{extra}"))
    return out


def _altitude_checks(alt: float, altitude_band: tuple[float, float]) -> list[Check]:
    """The plan's altitude within the band."""
    out: list[Check] = []
    a0, a1 = altitude_band
    if not a0 <= alt <= a1:
        out.append(Check("altitude", False, f"plan altitude {alt:g} m is outside {a0:g}..{a1:g} m above home",
                         f"set vehicle.altitude within {a0:g}..{a1:g}"))
    else:
        out.append(Check("altitude", True, f"{alt:g} m above home"))
    return out


def l1_turn_radius(params: dict, speed: float) -> tuple[float, float] | None:
    """(L1 distance, the tightest circle the guidance flies: 3/4 L1), or None without NAVL1_PERIOD.

    ArduPlane's L1 controller (Park, Deyst, How 2004) looks L1 = NAVL1_PERIOD x NAVL1_DAMPING x V / pi
    ahead. On SITL it flew every GUIDED circle about L1 / 4 wider than asked (docs/flying.md "Turns"),
    so the guided targets ask for an arc L1 / 4 tighter than planned, but for no less than L1 / 2
    (runtime.mavlink.guidance.tuning): the tightest arc that comes out as planned is 3/4 L1.
    """
    if "NAVL1_PERIOD" not in params:
        return None
    l1 = float(params["NAVL1_PERIOD"]) * float(params.get("NAVL1_DAMPING", 0.75)) * speed / math.pi
    return l1, 0.75 * l1


def flyable_turn_radius(params: dict, speed: float, rho: float) -> float:
    """The turn radius to plan with: the task's ``rho``, or the tightest the aircraft flies if larger
    (roll limit, L1 guidance)."""
    roll, _ = roll_limit(params)
    l1 = l1_turn_radius(params, speed)
    return max(rho, min_turn_radius(speed, roll), l1[1] if l1 else 0.0)


def _turn_checks(params: dict, speed: float, rho: float) -> list[Check]:
    """The plan's turn radius against the roll limit (a failure) and the L1 controller's (a warning)."""
    out: list[Check] = []
    roll, src = roll_limit(params)
    r_min = min_turn_radius(speed, roll)
    l1 = l1_turn_radius(params, speed)
    if rho >= r_min and l1 is not None and rho < l1[1]:
        out.append(Check("turn radius (L1)", True,
                         f"plan min_turn_radius {rho:g} m: at {speed:g} m/s the autopilot's L1 guidance "
                         f"(NAVL1_PERIOD {float(params['NAVL1_PERIOD']):g} s, L1 {l1[0]:.0f} m) flies no circle "
                         f"tighter than about {l1[1]:.0f} m: planning with {l1[1]:.0f} m",
                         "lower NAVL1_PERIOD (ArduPilot's tuning guide: 12-18 s) or the speed, "
                         f"or set vehicle.min_turn_radius >= {math.ceil(l1[1])}", warning=True))
    if rho < r_min:
        out.append(Check("turn radius", False,
                         f"plan min_turn_radius {rho:g} m is tighter than the plane can fly at {speed:g} m/s "
                         f"with a {roll:g} deg roll limit ({src}): {r_min:.0f} m",
                         f"set vehicle.min_turn_radius >= {math.ceil(r_min)} or lower the speed"))
    else:
        loiter = params.get("WP_LOITER_RAD")
        note = f"; guided loiter radius set per go-to (WP_LOITER_RAD {abs(float(loiter)):g} m)" if loiter else ""
        out.append(Check("turn radius", True, f"{rho:g} m >= {r_min:.0f} m at {roll:g} deg roll{note}"))
    return out


def check_or_raise(params: dict, plan: Plan, *, force: bool = False, **kw) -> list[Check]:
    """Run the checks; raise PreflightError listing the failures unless ``force``."""
    checks = run_checks(params, plan, **kw)
    failed = [c for c in checks if not c.ok]
    if failed and not force:
        raise PreflightError(failed)
    return checks
