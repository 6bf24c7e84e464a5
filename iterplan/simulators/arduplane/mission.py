"""The MAVLink mission protocol, vehicle side, for MISSION, FENCE and RALLY lists.

Upload: MISSION_COUNT -> MISSION_REQUEST_INT(seq)... <- MISSION_ITEM_INT -> MISSION_ACK.
Download: MISSION_REQUEST_LIST -> MISSION_COUNT; MISSION_REQUEST_INT / MISSION_REQUEST
-> MISSION_ITEM_INT / MISSION_ITEM; the ground station's MISSION_ACK ends it.
MISSION_CLEAR_ALL empties a list.  As on ArduPilot, item 0 of the MISSION list is
home: whatever the ground station uploads there is kept, but a download always
returns the current home.  Retries and timeouts use wall-clock time: they are
link behaviour, and vehicle time at a 100x speed-up would make them absurd.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

MISSION = mavlink.MAV_MISSION_TYPE_MISSION
FENCE = mavlink.MAV_MISSION_TYPE_FENCE
RALLY = mavlink.MAV_MISSION_TYPE_RALLY
ALL = mavlink.MAV_MISSION_TYPE_ALL

FENCE_VERTEX_CMDS = (
    mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
    mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
)
FENCE_CMDS = FENCE_VERTEX_CMDS + (
    mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
    mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
    mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT,
)
RALLY_CMDS = (mavlink.MAV_CMD_NAV_RALLY_POINT,)

GLOBAL_FRAMES = {mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                 mavlink.MAV_FRAME_GLOBAL_INT,
                 mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
                 mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT}
RETRY_S = 1.0  # re-request an item not received within this (wall) time
UPLOAD_TIMEOUT_S = 8.0  # then give up, as ArduPilot does


@dataclass
class MissionItem:
    """One stored item, in MISSION_ITEM_INT units (x, y: degrees * 1e7)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int = MISSION

    @classmethod
    def from_msg(cls, msg) -> MissionItem:
        """From a MISSION_ITEM_INT, or a float MISSION_ITEM (lat/lon converted)."""
        x, y = msg.x, msg.y
        if msg.get_type() == "MISSION_ITEM":
            # as ArduPilot converts: positions scale by 1e7, other frames carry param5/6 as is
            scale = 1e7 if msg.frame in GLOBAL_FRAMES else 1.0
            x, y = int(round(x * scale)), int(round(y * scale))
        return cls(msg.seq, msg.frame, msg.command, msg.current, msg.autocontinue, msg.param1, msg.param2,
                   msg.param3, msg.param4, int(x), int(y), float(msg.z),
                   getattr(msg, "mission_type", MISSION))

    @property
    def lat(self) -> float:
        return self.x / 1e7

    @property
    def lon(self) -> float:
        return self.y / 1e7


def validate(mission_type: int, items: list[MissionItem]) -> int:
    """MAV_MISSION_RESULT for a complete upload (ACCEPTED when it may be stored)."""
    if mission_type == FENCE:
        i = 0
        while i < len(items):
            it = items[i]
            if it.command not in FENCE_CMDS:
                return mavlink.MAV_MISSION_UNSUPPORTED
            if it.command in FENCE_VERTEX_CMDS:
                # a polygon is param1 consecutive vertices of one kind, at least three
                n = int(round(it.param1))
                group = items[i:i + n]
                if n < 3 or len(group) < n or any(g.command != it.command or int(round(g.param1)) != n
                                                  for g in group):
                    return mavlink.MAV_MISSION_INVALID_PARAM1
                i += n
                continue
            if it.command != mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT and it.param1 <= 0:
                return mavlink.MAV_MISSION_INVALID_PARAM1  # a circle needs a radius
            i += 1
        return mavlink.MAV_MISSION_ACCEPTED
    if mission_type == RALLY:
        ok = all(it.command in RALLY_CMDS for it in items)
        return mavlink.MAV_MISSION_ACCEPTED if ok else mavlink.MAV_MISSION_UNSUPPORTED
    if any(it.command in FENCE_CMDS or it.command in RALLY_CMDS for it in items[1:]):
        return mavlink.MAV_MISSION_UNSUPPORTED
    return mavlink.MAV_MISSION_ACCEPTED


class MissionProtocol:
    """Stores the lists and runs the transfer transactions.

    ``send(msg)`` emits a message; ``home_item()`` returns item 0 of MISSION for
    downloads; ``on_change(mission_type)`` runs after an upload or clear.
    """

    def __init__(self, send, home_item, on_change=None, clock=time.monotonic):
        self.send = send
        self.home_item = home_item
        self.on_change = on_change or (lambda mission_type: None)
        self.clock = clock
        self.lists: dict[int, list[MissionItem]] = {MISSION: [], FENCE: [], RALLY: []}
        self._up = None  # upload under way: dict(type, count, items, next, peer, last, start)

    def items(self, mission_type: int = MISSION) -> list[MissionItem]:
        """The stored list (MISSION includes the uploaded item 0)."""
        return self.lists[mission_type]

    def handle(self, msg) -> bool:
        """Handle a mission-protocol message; False if it is not one."""
        kind = msg.get_type()
        if kind == "MISSION_COUNT":
            self._start_upload(msg)
        elif kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            self._receive_item(msg)
        elif kind in ("MISSION_REQUEST_LIST", "MISSION_REQUEST_INT", "MISSION_REQUEST") and self._uploading(msg):
            # as ArduPilot: no download of a list while it is being uploaded
            self._ack(msg, mavlink.MAV_MISSION_DENIED, getattr(msg, "mission_type", MISSION))
        elif kind == "MISSION_REQUEST_LIST":
            mtype = getattr(msg, "mission_type", MISSION)
            if mtype not in self.lists:
                self._ack(msg, mavlink.MAV_MISSION_UNSUPPORTED, mtype)
                return True
            count = max(len(self.lists[mtype]), 1) if mtype == MISSION else len(self.lists[mtype])
            self.send(mavlink.MAVLink_mission_count_message(msg.get_srcSystem(), msg.get_srcComponent(),
                                                            count, mtype))
        elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            self._send_item(msg, as_int=(kind == "MISSION_REQUEST_INT"))
        elif kind == "MISSION_CLEAR_ALL":
            mtype = getattr(msg, "mission_type", MISSION)
            types = list(self.lists) if mtype == ALL else [mtype]
            if any(t not in self.lists for t in types):
                self._ack(msg, mavlink.MAV_MISSION_UNSUPPORTED, mtype)
                return True
            for t in types:
                self.lists[t] = []
                self.on_change(t)
            self._ack(msg, mavlink.MAV_MISSION_ACCEPTED, mtype)
        elif kind == "MISSION_ACK":
            pass  # end of a download: nothing to release
        else:
            return False
        return True

    def tick(self) -> None:
        """Re-request a missing upload item, or abandon a stalled upload."""
        up = self._up
        if up is None:
            return
        now = self.clock()
        if now - up["last_rx"] > UPLOAD_TIMEOUT_S:
            self._up = None
            self.send(mavlink.MAVLink_mission_ack_message(
                up["sys"], up["comp"], mavlink.MAV_MISSION_OPERATION_CANCELLED, up["type"]))
        elif now - up["last_tx"] > RETRY_S:
            self._request(up)

    # ---------------------------------------------------------------- upload

    def _uploading(self, msg) -> bool:
        return self._up is not None and self._up["type"] == getattr(msg, "mission_type", MISSION)

    def _start_upload(self, msg) -> None:
        mtype = getattr(msg, "mission_type", MISSION)
        if mtype not in self.lists:
            self._ack(msg, mavlink.MAV_MISSION_UNSUPPORTED, mtype)
            return
        if msg.count == 0:
            self._up = None
            self.lists[mtype] = []
            self.on_change(mtype)
            self._ack(msg, mavlink.MAV_MISSION_ACCEPTED, mtype)
            return
        now = self.clock()
        self._up = {"type": mtype, "count": msg.count, "items": [], "sys": msg.get_srcSystem(),
                    "comp": msg.get_srcComponent(), "last_rx": now, "last_tx": now}
        self._request(self._up)

    def _request(self, up) -> None:
        up["last_tx"] = self.clock()
        self.send(mavlink.MAVLink_mission_request_int_message(up["sys"], up["comp"], len(up["items"]),
                                                              up["type"]))

    def _receive_item(self, msg) -> None:
        up = self._up
        mtype = getattr(msg, "mission_type", MISSION)
        if up is None or mtype != up["type"]:
            self._ack(msg, mavlink.MAV_MISSION_DENIED, mtype)  # no upload under way
            return
        if msg.seq != len(up["items"]):
            # as ArduPilot: a duplicate or out-of-order item is answered, the upload goes on
            self._ack(msg, mavlink.MAV_MISSION_INVALID_SEQUENCE, mtype)
            return
        up["items"].append(MissionItem.from_msg(msg))
        up["last_rx"] = self.clock()
        if len(up["items"]) < up["count"]:
            self._request(up)
            return
        self._up = None
        result = validate(mtype, up["items"])
        if result == mavlink.MAV_MISSION_ACCEPTED:
            self.lists[mtype] = up["items"]
            self.on_change(mtype)
        self._ack(msg, result, mtype)

    # -------------------------------------------------------------- download

    def _send_item(self, msg, as_int: bool) -> None:
        mtype = getattr(msg, "mission_type", MISSION)
        items = self.lists.get(mtype)
        if items is None:
            self._ack(msg, mavlink.MAV_MISSION_UNSUPPORTED, mtype)
            return
        seq = msg.seq
        if mtype == MISSION and seq == 0:
            it = self.home_item()
        elif 0 <= seq < len(items):
            it = items[seq]
        else:
            self._ack(msg, mavlink.MAV_MISSION_INVALID_SEQUENCE, mtype)
            return
        sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
        if as_int:
            out = mavlink.MAVLink_mission_item_int_message(
                sysid, compid, seq, it.frame, it.command, it.current, it.autocontinue, it.param1, it.param2,
                it.param3, it.param4, it.x, it.y, it.z, mtype)
        else:
            scale = 1e7 if it.frame in GLOBAL_FRAMES else 1.0
            out = mavlink.MAVLink_mission_item_message(
                sysid, compid, seq, it.frame, it.command, it.current, it.autocontinue, it.param1, it.param2,
                it.param3, it.param4, it.x / scale, it.y / scale, it.z, mtype)
        self.send(out)

    def _ack(self, msg, result: int, mtype: int) -> None:
        self.send(mavlink.MAVLink_mission_ack_message(msg.get_srcSystem(), msg.get_srcComponent(), result,
                                                      mtype))
