"""Set up an ArduPlane from its stock parameters for a plan: what it needs, written and read back.

``iterplan setup`` lists, for one plan, every parameter the flight relies on, with the
vehicle's current value and the value it needs; with ``--write`` it sets them
(PARAM_SET, retried, each read back with PARAM_REQUEST_READ) and it can save them as a
``.param`` file (``NAME,VALUE`` lines: MAVProxy's ``param load``, Mission Planner and
ArduPilot SITL's ``--defaults`` all read it).

Parameter names differ between firmware versions (``SYSID_MYGCS`` became ``MAV_GCS_SYSID``,
``TRIM_ARSPD_CM`` became ``AIRSPEED_CRUISE``, ``LIM_ROLL_CD`` became ``ROLL_LIMIT_DEG``): every
requirement names its candidates and is resolved against the vehicle's own parameter list.
A requirement whose parameter the vehicle does not have is *missing*, never satisfied.

What the plan needs (the ArduPlane facts behind it are in docs/flying.md):

* link loss: ``FS_LONG_ACTN`` 1 (RTL), ``FS_GCS_ENABL`` 1 (our heartbeats count), and the GCS
  id (``MAV_GCS_SYSID`` / ``SYSID_MYGCS``) equal to the runtime's MAVLink system id;
* battery: ``BATT_FS_LOW_ACT`` 1 (RTL) and a threshold that can fire (``BATT_LOW_VOLT`` at
  3.5 V a cell when neither it nor ``BATT_LOW_MAH`` is set);
* landing: ``RTL_AUTOLAND`` 1, without which ArduPlane refuses to arm with the mission's
  ``DO_LAND_START`` ("Arm: DO_LAND_START set and RTL_AUTOLAND disabled");
* camera (when the plan photographs over MAVLink): ``CAM1_TYPE`` 1 (servo) and a servo output
  whose ``SERVOn_FUNCTION`` is 10 (camera trigger), or ``CAM1_TYPE`` 2 (relay) and a
  ``RELAYn_FUNCTION`` 4 (camera); ``CAM1_TYPE`` takes effect after a reboot;
* fence: ``FENCE_TYPE`` with the polygon bit (4), ``FENCE_ACTION`` not 0, a ceiling above the
  plan's altitude and a circle around the workspace when those bits are set;
  ``FENCE_ENABLE`` stays as it is: ``iterplan fly`` enables it once the fence is uploaded;
* speed and turns: the plan's speed within the airspeed limits (read only).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from pymavlink import mavutil

from .mavlink.link import use_mavlink2
from .plan import Plan

if TYPE_CHECKING:
    from .plan import Plan

mavlink = mavutil.mavlink

# Candidates, newest name first.
GCS_ID = ("MAV_GCS_SYSID", "SYSID_MYGCS")
CRUISE = ("AIRSPEED_CRUISE", "TRIM_ARSPD_CM")
AIRSPEED_MIN = ("AIRSPEED_MIN", "ARSPD_FBW_MIN")
AIRSPEED_MAX = ("AIRSPEED_MAX", "ARSPD_FBW_MAX")
ROLL_LIMIT = ("ROLL_LIMIT_DEG", "LIM_ROLL_CD")
CAMERA_SERVO_FUNCTION = 10   # SERVOn_FUNCTION "CameraTrigger"
CAMERA_RELAY_FUNCTION = 4    # RELAYn_FUNCTION "Camera"
VOLTS_PER_CELL_MID, VOLTS_PER_CELL_LOW = 3.9, 3.5
CAMERA_CHOICES = ("servo", "relay", "none", "keep")


class SetupError(Exception):
    """The vehicle could not be reached, or refused or lost a parameter (exit code 2 at the CLI)."""


@dataclass
class Need:
    """One parameter the plan needs: where it stands on the vehicle and what it should be.

    ``status``: ``ok`` (the vehicle already has what the plan needs), ``set`` (it will be, or
    was, changed to ``new``), ``missing`` (the vehicle has none of ``candidates``: a failure),
    ``fail`` (present but wrong in a way only a person can fix: ``why`` says how), ``info``
    (shown for reference, e.g. the turn-radius parameters), ``absent`` (a reference-only parameter
    this vehicle does not have: nothing relies on it).
    """

    what: str
    candidates: tuple[str, ...]
    name: str | None
    current: float | None
    new: float | None
    status: str
    why: str = ""
    reboot: bool = False

    def row(self) -> str:
        """One line of the table ``iterplan setup`` prints."""
        name = self.name or "/".join(self.candidates)
        cur = "-" if self.current is None else _fmt(self.current)
        new = _fmt(self.new) if self.new is not None and self.status == "set" else ""
        mark = {"ok": "ok", "set": "SET", "missing": "MISSING", "fail": "FAIL", "info": "info",
                "absent": "absent"}[self.status]
        text = f"[{mark:<7}] {name:<16} {cur:>10} {('-> ' + new) if new else '':<14} {self.what}"
        return text + (f": {self.why}" if self.why else "")


def _fmt(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else f"{value:.7g}"


def resolve(params: dict, candidates: tuple[str, ...]) -> str | None:
    """The first of ``candidates`` the vehicle has, or None."""
    return next((n for n in candidates if n in params), None)


# ---- what the plan needs ------------------------------------------------------------------------------


def _want(what, params, candidates, wanted, why="", reboot=False, ok=None) -> Need:
    """A Need for ``wanted`` on the first candidate present; ``ok(current)`` overrides equality."""
    name = resolve(params, candidates)
    if name is None:
        return Need(what, candidates, None, None, wanted, "missing",
                    "the vehicle has no such parameter (firmware without it, or named otherwise)")
    cur = float(params[name])
    good = ok(cur) if ok is not None else abs(cur - wanted) < 1e-6
    return Need(what, candidates, name, cur, None if good else float(wanted), "ok" if good else "set",
                "" if good else why, reboot and not good)


def _info(what, params, candidates, check=None, required=True) -> Need:
    name = resolve(params, candidates)
    if name is None:
        if not required:  # shown for reference only: nothing relies on it
            return Need(what, candidates, None, None, None, "absent", "not on this vehicle")
        return Need(what, candidates, None, None, None, "missing", "the vehicle has no such parameter")
    cur = float(params[name])
    why = check(name, cur) if check is not None else ""
    return Need(what, candidates, name, cur, None, "fail" if why else "info", why or "")


def failsafe_needs(params: dict, gcs_sysid: int) -> list[Need]:
    """Link loss: the long failsafe returns home, our heartbeats count, from our system id."""
    return [
        _want("link-loss failsafe: RTL", params, ("FS_LONG_ACTN",), 1),
        _want("GCS failsafe on heartbeat loss", params, ("FS_GCS_ENABL",), 1, ok=lambda v: v != 0),
        _want(f"the GCS id is iterplan's system id {gcs_sysid}", params, GCS_ID, gcs_sysid),
    ]


def battery_needs(params: dict, voltage: float | None) -> list[Need]:
    """Battery failsafe: RTL at a threshold that can fire."""
    out = [_info("battery monitor", params, ("BATT_MONITOR",),
                 lambda n, v: "" if v != 0 else "no battery monitor: configure BATT_MONITOR for the sensor fitted"),
           _want("low-battery action: RTL", params, ("BATT_FS_LOW_ACT",), 1, ok=lambda v: v != 0)]
    volt, mah = params.get("BATT_LOW_VOLT"), params.get("BATT_LOW_MAH")
    if volt is None and mah is None:
        out.append(Need("low-battery threshold", ("BATT_LOW_VOLT", "BATT_LOW_MAH"), None, None, None, "missing",
                        "the vehicle has no such parameter"))
    elif float(volt or 0) > 0 or float(mah or 0) > 0:
        name = "BATT_LOW_VOLT" if float(volt or 0) > 0 else "BATT_LOW_MAH"
        out.append(Need("low-battery threshold", (name,), name, float(params[name]), None, "ok"))
    elif voltage is None or voltage <= 0 or "BATT_LOW_VOLT" not in params:
        out.append(Need("low-battery threshold", ("BATT_LOW_VOLT", "BATT_LOW_MAH"), "BATT_LOW_VOLT",
                        float(volt or 0), None, "fail",
                        "BATT_LOW_VOLT and BATT_LOW_MAH are 0 and the battery voltage is unknown: set one"))
    else:
        # a LiPo reads 3.5..4.2 V a cell: the nearest count at 3.9 V a cell is right over that range
        cells = max(1, round(voltage / VOLTS_PER_CELL_MID))
        low = round(cells * VOLTS_PER_CELL_LOW, 2)
        out.append(Need("low-battery threshold", ("BATT_LOW_VOLT",), "BATT_LOW_VOLT", float(volt), low, "set",
                        f"{cells} cells at {voltage:.1f} V: {VOLTS_PER_CELL_LOW} V a cell"))
    return out


def landing_needs(params: dict) -> list[Need]:
    """RTL_AUTOLAND: the mission's DO_LAND_START is refused at arming without it."""
    return [_want("RTL lands through the mission's DO_LAND_START", params, ("RTL_AUTOLAND",), 1,
                  ok=lambda v: v in (1, 2))]


def _free_output(params: dict, prefix: str, function: int, first: int, last: int):
    """(name, already set) of the output wired to ``function``, else the first unused one."""
    names = [f"{prefix}{i}_FUNCTION" for i in range(first, last + 1) if f"{prefix}{i}_FUNCTION" in params]
    for n in names:
        if int(params[n]) == function:
            return n, True
    free = next((n for n in names if int(params[n]) == 0), None)
    return free, False


def camera_needs(params: dict, plan: Plan, camera: str = "servo") -> list[Need]:
    """CAM1_TYPE and its trigger output, when the plan photographs over MAVLink."""
    spec = plan.actions.get("take_photo")
    kind_of = None if spec is None else ("mavlink" if spec.camera is None else spec.camera.value)
    if spec is None or kind_of not in ("mavlink", "both") or camera == "none":
        return []
    if camera == "keep":
        return [_want("camera configured", params, ("CAM1_TYPE", "CAM_TRIGG_TYPE"), 1, ok=lambda v: v != 0)]
    kind = 1 if camera == "servo" else 2
    out = [_want(f"camera: {camera} trigger", params, ("CAM1_TYPE",), kind, reboot=True,
                 why="takes effect after a reboot (--reboot)")]
    if camera == "servo":
        prefix, function, first, last, label = "SERVO", CAMERA_SERVO_FUNCTION, 1, 32, "SERVOn_FUNCTION"
    else:
        prefix, function, first, last, label = "RELAY", CAMERA_RELAY_FUNCTION, 1, 16, "RELAYn_FUNCTION"
    if camera == "servo":
        first = 9  # outputs 1-8 fly the aircraft on a stock plane; the trigger goes on an AUX output
    name, already = _free_output(params, prefix, function, first, last)
    if name is None:
        present = any(n.startswith(prefix) and n.endswith("_FUNCTION") for n in params)
        out.append(Need(f"camera trigger output ({label} = {function})", (label,), None, None, function,
                        "fail" if present else "missing",
                        f"no unused {prefix} output: free one for the camera" if present
                        else "the vehicle has no such parameter"))
    else:
        out.append(Need(f"camera trigger output ({label} = {function})", (name,), name, float(params[name]),
                        None if already else float(function), "ok" if already else "set"))
    return out


def fence_needs(params: dict, plan: Plan) -> list[Need]:
    """The polygon fence iterplan uploads is enforced, breached into RTL, and not cut by the others."""
    from .geofence import Geofence
    from .workspace import home_pose

    out = [_want("fence enforces polygons", params, ("FENCE_TYPE",), 0, ok=lambda v: int(v) & 4 != 0)]
    if out[0].status == "set":
        out[0].new = float(int(out[0].current) | 4)
    out.append(_want("fence breach action: RTL", params, ("FENCE_ACTION",), 1, ok=lambda v: v != 0))
    ftype = int(params.get("FENCE_TYPE", 0)) | 4
    alt = float(plan.vehicle.altitude)
    if ftype & 1:
        out.append(_want(f"fence ceiling above {alt:g} m", params, ("FENCE_ALT_MAX",), alt + 50.0,
                         ok=lambda v: v > alt))
    if ftype & 2:
        fence = Geofence.from_plan(plan)
        hx, hy, _ = home_pose(plan)
        reach = math.ceil(max(math.hypot(x - hx, y - hy) for x, y in fence.inclusion))
        out.append(_want(f"fence circle holds the workspace ({reach} m from home)", params, ("FENCE_RADIUS",),
                         reach, ok=lambda v: v >= reach))
    out.append(_info("fence on/off (iterplan fly enables it after uploading the fence)", params,
                     ("FENCE_ENABLE",)))
    return out


def flight_needs(params: dict, plan: Plan) -> list[Need]:
    """Speed within the airspeed limits; the parameters behind the real turn radius, for reference."""
    speed = float(plan.vehicle.speed)
    lo_name, hi_name = resolve(params, AIRSPEED_MIN), resolve(params, AIRSPEED_MAX)

    def in_limits(name, value):
        if name == lo_name and speed < value:
            return f"the plan's speed {speed:g} m/s is below it: raise vehicle.speed"
        if name == hi_name and speed > value:
            return f"the plan's speed {speed:g} m/s is above it: lower vehicle.speed"
        return ""
    return [
        _info("minimum airspeed, m/s", params, AIRSPEED_MIN, in_limits),
        _info("maximum airspeed, m/s", params, AIRSPEED_MAX, in_limits),
        _info("cruise airspeed (m/s, or cm/s in TRIM_ARSPD_CM)", params, CRUISE, required=False),
        _info("roll limit (deg, or cdeg in LIM_ROLL_CD)", params, ROLL_LIMIT, required=False),
        _info("L1 period, s (sets how tight the autopilot turns)", params, ("NAVL1_PERIOD",), required=False),
        _info("loiter radius, m", params, ("WP_LOITER_RAD",), required=False),
    ]


def plan_needs(params: dict, plan: Plan, *, gcs_sysid: int = 255, camera: str = "servo",
               voltage: float | None = None) -> list[Need]:
    """Every parameter ``plan`` needs on a vehicle whose parameter list is ``params``."""
    if camera not in CAMERA_CHOICES:
        raise ValueError(f"camera must be one of {', '.join(CAMERA_CHOICES)}")
    return (failsafe_needs(params, gcs_sysid) + battery_needs(params, voltage) + landing_needs(params)
            + camera_needs(params, plan, camera) + fence_needs(params, plan) + flight_needs(params, plan))


def problems(needs: list[Need]) -> list[Need]:
    """The needs no write can fix: missing parameters and the ones a person must change."""
    return [n for n in needs if n.status in ("missing", "fail")]


def changes(needs: list[Need]) -> dict[str, float]:
    """name -> new value for every need to be written."""
    return {n.name: n.new for n in needs if n.status == "set" and n.name is not None and n.new is not None}


# ---- .param files -------------------------------------------------------------------------------------


def param_file_values(needs: list[Need]) -> dict[str, float]:
    """name -> value of every parameter the plan needs, as it is (or will be) on the vehicle."""
    out = {}
    for n in needs:
        if n.name is None or n.status in ("missing", "info", "absent"):
            continue
        out[n.name] = n.new if n.status == "set" and n.new is not None else n.current
    return out


def write_param_file(path: str | Path, values: dict[str, float], header: str = "") -> Path:
    """Write ``NAME,VALUE`` lines, which MAVProxy, Mission Planner and ArduPilot's --defaults load."""
    path = Path(path)
    lines = [f"# {line}" for line in header.splitlines()] + [f"{k},{_fmt(v)}" for k, v in values.items()]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def read_param_file(path: str | Path) -> dict[str, float]:
    """Parse a .param file: ``NAME,VALUE``, ``NAME VALUE`` or ``NAME\tVALUE`` lines, ``#`` comments."""
    out = {}
    for line in Path(path).read_text(encoding="utf-8").splitlines():
        line = line.split("#")[0].strip().replace(",", " ")
        if line:
            name, value = line.split()[:2]
            out[name] = float(value)
    return out


# ---- the MAVLink side ---------------------------------------------------------------------------------


class ParamLink:
    """A ground-station link for parameters only: list, set with retries, read back, reboot.

    Waits are in wall seconds (parameter traffic does not depend on the simulation's speed-up);
    GCS heartbeats go out while we wait (every 20 wall ms: fast enough for a SITL at 100x), so a
    vehicle with the GCS failsafe on keeps hearing us. Closing the link stops them: with
    ``FS_GCS_ENABL`` 1 a disarmed ArduPlane then goes to RTL, where it cannot arm (docs/flying.md).
    """

    def __init__(self, device: str, *, baud: int = 57600, source_system: int = 255, source_component: int = 190,
                 heartbeat_timeout: float = 15.0):
        try:
            self.conn = mavutil.mavlink_connection(device, baud=baud, source_system=source_system,
                                                   source_component=source_component, autoreconnect=False)
        except Exception as err:  # pymavlink raises OSError, ModuleNotFoundError (serial), ValueError...
            raise SetupError(f"cannot open {device}: {err}") from None
        use_mavlink2(self.conn)
        self.types: dict[str, int] = {}
        self.voltages: list[float] = []
        self._last_hb = 0.0
        self.texts: list[str] = []
        self._wait_heartbeat(heartbeat_timeout)

    def _beat(self) -> None:
        now = time.monotonic()
        # the GCS failsafe counts in vehicle time: a SITL at 100x needs our heartbeat every few wall ms
        if now - self._last_hb >= 0.02:
            self._last_hb = now
            self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def _recv(self, timeout: float):
        self._beat()
        try:
            msg = self.conn.recv_match(blocking=True, timeout=timeout)
        except (OSError, ConnectionError) as err:
            raise SetupError(f"link error: {err}") from None
        if msg is None:
            return None
        kind = msg.get_type()
        if kind == "SYS_STATUS" and msg.voltage_battery not in (0, 65535):
            self.voltages.append(msg.voltage_battery / 1000.0)
        elif kind == "STATUSTEXT":
            self.texts.append(msg.text)
        return msg

    def _wait_heartbeat(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            msg = self._recv(0.2)
            if msg is not None and msg.get_type() == "HEARTBEAT" and msg.type != mavlink.MAV_TYPE_GCS \
                    and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID:
                self.sysid, self.compid = msg.get_srcSystem(), msg.get_srcComponent()
                self.conn.target_system, self.conn.target_component = self.sysid, self.compid
                # SYS_STATUS carries the battery voltage the threshold is derived from
                self.conn.mav.request_data_stream_send(self.sysid, self.compid,
                                                       mavlink.MAV_DATA_STREAM_EXTENDED_STATUS, 2, 1)
                return
        raise SetupError(f"no heartbeat from a vehicle in {timeout:g} s: check the connection string")

    @staticmethod
    def _name(msg) -> str:
        pid = msg.param_id
        return pid if isinstance(pid, str) else pid.decode("ascii", "ignore")

    def fetch_all(self, timeout: float = 60.0) -> dict[str, float]:
        """Every parameter: PARAM_REQUEST_LIST, then the missing indices one by one."""
        values: dict[str, float] = {}
        seen: set[int] = set()
        count = None
        self.conn.mav.param_request_list_send(self.sysid, self.compid)
        deadline = time.monotonic() + timeout
        quiet_since = time.monotonic()
        while time.monotonic() < deadline:
            msg = self._recv(0.1)
            if msg is not None and msg.get_type() == "PARAM_VALUE":
                name = self._name(msg)
                values[name], self.types[name] = float(msg.param_value), msg.param_type
                count = msg.param_count
                if 0 <= msg.param_index < 65535:
                    seen.add(msg.param_index)
                quiet_since = time.monotonic()
                if len(seen) >= count:
                    return values
            elif count and time.monotonic() - quiet_since > 1.0:
                for i in sorted(set(range(count)) - seen)[:30]:
                    self.conn.mav.param_request_read_send(self.sysid, self.compid, b"", i)
                quiet_since = time.monotonic()
        if count is None:
            raise SetupError("the vehicle sent no parameters")
        raise SetupError(f"only {len(seen)} of {count} parameters arrived in {timeout:g} s")

    def read(self, name: str, tries: int = 3, timeout: float = 2.0) -> float:
        """The vehicle's value of ``name`` (PARAM_REQUEST_READ by name, retried)."""
        for _ in range(tries):
            self.conn.mav.param_request_read_send(self.sysid, self.compid, name.encode(), -1)
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline:
                msg = self._recv(0.1)
                if msg is not None and msg.get_type() == "PARAM_VALUE" and self._name(msg) == name:
                    return float(msg.param_value)
        raise SetupError(f"the vehicle did not answer a read of {name} ({tries} tries)")

    def write(self, name: str, value: float, tries: int = 3, timeout: float = 2.0) -> float:
        """PARAM_SET ``name`` (retried until its PARAM_VALUE echo), then read it back; return the value."""
        ptype = self.types.get(name, mavlink.MAV_PARAM_TYPE_REAL32)
        for _ in range(tries):
            self.conn.mav.param_set_send(self.sysid, self.compid, name.encode(), float(value), ptype)
            deadline = time.monotonic() + timeout
            echoed = False
            while time.monotonic() < deadline and not echoed:
                msg = self._recv(0.1)
                echoed = msg is not None and msg.get_type() == "PARAM_VALUE" and self._name(msg) == name
            if echoed:
                break
        back = self.read(name)
        # values travel as float32: compare at its precision
        if abs(back - float(value)) > 1e-5 * max(1.0, abs(float(value))):
            raise SetupError(f"the vehicle kept {name} = {_fmt(back)} (asked {_fmt(value)})")
        return back

    @property
    def voltage(self) -> float | None:
        """The median battery voltage of the SYS_STATUS messages seen (the first after boot can be off)."""
        if not self.voltages:
            return None
        v = sorted(self.voltages)
        return v[len(v) // 2]

    def wait_voltage(self, samples: int = 5, timeout: float = 3.0) -> float | None:
        """Collect ``samples`` SYS_STATUS voltages (or what arrives in ``timeout`` wall seconds)."""
        deadline = time.monotonic() + timeout
        while len(self.voltages) < samples and time.monotonic() < deadline:
            self._recv(0.1)
        return self.voltage

    def reboot(self, timeout: float = 5.0) -> bool:
        """Ask the autopilot to reboot (MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN); True if it accepted."""
        self.conn.mav.command_long_send(self.sysid, self.compid, mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN,
                                        0, 1, 0, 0, 0, 0, 0, 0)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            msg = self._recv(0.1)
            if msg is not None and msg.get_type() == "COMMAND_ACK" \
                    and msg.command == mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN:
                return msg.result == mavlink.MAV_RESULT_ACCEPTED
        return False

    def close(self) -> None:
        """Close the link."""
        try:
            self.conn.close()
        except OSError:
            pass


def apply(link: ParamLink, needs: list[Need], say=lambda text: None) -> dict[str, float]:
    """Write every ``set`` need and read it back; return name -> value read back."""
    done = {}
    for name, value in changes(needs).items():
        done[name] = link.write(name, value)
        say(f"wrote {name} = {_fmt(done[name])} (read back)")
    return done
