"""MAVLink message handlers of the simulated ArduPlane: parameters, mission items, modes.

A mixin of :class:`iterplan.simulators.arduplane.autopilot.Autopilot` (its state and helpers);
commands are in :mod:`iterplan.simulators.arduplane.commands`.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .commands import ABSOLUTE_FRAMES
from .mission import MISSION, MissionItem
from .modes import AUTO, GUIDED


class MessagesMixin:
    """Parameter, mission and mode messages of :class:`Autopilot`."""

    # ---------------------------------------------------------------- params

    def _param_value(self, name: str):
        p = self.params
        return mavlink.MAVLink_param_value_message(name.encode(), p[name], p.type_of(name), len(p.names()),
                                                   p.index(name))

    def _on_param_request_list(self, msg) -> None:
        for name in self.params.names():
            self._send(self._param_value(name))

    def _on_param_request_read(self, msg) -> None:
        names = self.params.names()
        name = _param_name(msg.param_id)
        if msg.param_index >= 0:
            if msg.param_index >= len(names):
                return
            name = names[msg.param_index]
        if name in self.params:
            self._send(self._param_value(name))

    def _on_param_set(self, msg) -> None:
        name = _param_name(msg.param_id)
        if not self.params.set(name, msg.param_value):
            return  # ArduPilot stays silent about unknown names
        if name == "SYSID_THISMAV":
            self.on_sysid(int(self.params[name]))
        if name in ("AIRSPEED_CRUISE", "TRIM_ARSPD_CM") and self.speed_cmd is None:
            self._apply_speed()
        self._send(self._param_value(name))

    # ---------------------------------------------------------------- mission

    def _on_mission_item_int(self, msg) -> None:
        if msg.current in (2, 3) and getattr(msg, "mission_type", MISSION) == MISSION:
            self._guided_item(msg)
        else:
            self.mission.handle(msg)

    def _on_mission_item(self, msg) -> None:
        self._on_mission_item_int(msg)

    def _guided_item(self, msg) -> None:
        """MISSION_ITEM(_INT) current=2 (go to) / 3 (change altitude): GUIDED only, no mode change."""
        if self.mode != GUIDED:
            self._send(mavlink.MAVLink_mission_ack_message(msg.get_srcSystem(), msg.get_srcComponent(),
                                                           mavlink.MAV_MISSION_ERROR, MISSION))
            return
        item = MissionItem.from_msg(msg)
        alt = self.rel_alt_of(item.frame, item.z)
        if msg.current == 3:
            self.model.set_altitude(alt)
            if self._guided:
                self._guided["alt"] = alt
        else:
            lat, lon = (item.lat, item.lon) if (item.x or item.y) else (self.lat, self.lon)
            self.guided_target(lat, lon, alt if item.z else self.rel_alt)
        self._send(mavlink.MAVLink_mission_ack_message(msg.get_srcSystem(), msg.get_srcComponent(),
                                                       mavlink.MAV_MISSION_ACCEPTED, MISSION))

    def _on_mission_set_current(self, msg) -> None:
        self._set_current(msg.seq)

    def _set_current(self, seq: int) -> bool:
        if self._mission_item(seq) is None:
            return False
        self.mission_current = seq
        self.in_landing_sequence = False   # as AP_Mission.set_current_cmd
        if self.mode == AUTO and not self.on_ground:
            self._start_item(seq)
        else:
            self._set_mission_current(seq)
        return True

    # ---------------------------------------------------------------- modes

    def _on_set_mode(self, msg) -> None:
        self.set_mode(int(msg.custom_mode))

    def _on_set_position_target_global_int(self, msg) -> None:
        # a plane takes only the altitude from this message (lat/lon are ignored)
        if self.mode != GUIDED or msg.type_mask & mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE:
            return
        alt = msg.alt - self.home[2] if msg.coordinate_frame in ABSOLUTE_FRAMES else msg.alt
        self.model.set_altitude(alt)
        if self._guided:
            self._guided["alt"] = alt


def _param_name(raw) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "ignore")
    return raw.split("\x00", 1)[0]
