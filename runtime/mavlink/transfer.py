"""The MAVLink mission protocol, ground side: uploads and downloads that survive a lossy link.

The mission protocol (https://mavlink.io/en/services/mission.html) is driven by the
vehicle: after MISSION_COUNT it asks for each item with MISSION_REQUEST(_INT), and it
asks again when an item does not come (ArduPilot: every second of *its* time, which at
a SITL speed-up of 20 is every 50 ms of ours). So, over a slow or lossy link, the same
request arrives twice, the answer arrives twice, and ArduPilot replies to the second
copy with MISSION_ACK(INVALID_SEQUENCE) while the transfer goes on. The rules here:

- every request is answered, repeats included; requests for other lists are ignored;
- INVALID_SEQUENCE during an upload is the echo of a duplicate, never the end of it;
- OPERATION_CANCELLED (the vehicle's own upload timeout), or a silence before the
  first request, restarts the upload with a new MISSION_COUNT;
- a silence after the last item (the final ACK lost) is settled by reading back;
- every accepted upload is verified by downloading the list and comparing it; a
  download requests each item until it comes, and ignores duplicates and strays.

``MissionTransfer`` is a part of ``MavlinkVehicle`` (``runtime.mavlink.vehicle``).
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass

from .errors import CommandNotAcknowledged
from .modes import mavlink, mission_result_name

LIST_NAMES = {0: "mission", 1: "fence", 2: "rally points"}
MISSION_MESSAGES = ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK", "MISSION_COUNT",
                    "MISSION_ITEM_INT", "MISSION_ITEM")
# commands whose latitude and longitude the vehicle stores, so a read-back can compare them
_POSITIONED = {
    mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_UNLIM, mavlink.MAV_CMD_NAV_LOITER_TURNS,
    mavlink.MAV_CMD_NAV_LOITER_TIME, mavlink.MAV_CMD_NAV_LOITER_TO_ALT, mavlink.MAV_CMD_NAV_LAND,
    mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
    mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
    mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT, mavlink.MAV_CMD_NAV_RALLY_POINT,
}
_E7_TOLERANCE = 2   # 1e-7 degrees: what a float32 round trip may move a MISSION_ITEM position
# answers a download may meet that are not about it: a late ACK, the echo of a duplicate item
_ECHOES = (mavlink.MAV_MISSION_ACCEPTED, mavlink.MAV_MISSION_INVALID_SEQUENCE)
# The vehicle re-requests a lost item itself (ArduPilot: after 1 s of its time; the built-in
# simulator: after 1 s of wall time): wait at least this many wall seconds before taking a silence
# for a lost transfer, so a re-request can come first.
_PATIENCE_WALL_S = 1.5
_UPLOAD_TRIES = 5   # whole uploads (MISSION_COUNT again) before giving up


@dataclass
class TransferStats:
    """What one transfer met on the link (for the flight log and the tests)."""

    requests: int = 0        # item requests answered, repeats included
    repeats: int = 0         # of which asked before
    out_of_sequence: int = 0  # INVALID_SEQUENCE echoes of duplicated items
    restarts: int = 0        # MISSION_COUNTs sent again
    item_retries: int = 0    # download requests sent again


@dataclass(frozen=True)
class StoredItem:
    """One item as the vehicle reports it in a download (x, y in degrees * 1e7)."""

    seq: int
    command: int
    x: int
    y: int


class MissionTransfer:
    """Upload and download of the MISSION, FENCE and RALLY lists."""

    def upload(self, items: list[tuple], mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION) -> None:
        """Upload mission-protocol items (frame, command, p1, p2, p3, p4, lat, lon, z), then verify them."""
        what = LIST_NAMES.get(mission_type, "list")
        stats = self.transfer_stats = TransferStats()
        with self._transfer():
            for attempt in range(_UPLOAD_TRIES):
                if attempt:
                    stats.restarts += 1
                self.link.mav.mission_count_send(self.link.sysid, self.link.compid, len(items), mission_type)
                outcome = self._serve_upload(items, mission_type, what, stats)
                if outcome == "restart":
                    continue
                # "accepted", or the last item went out and the ACK did not come back: the list decides
                try:
                    stored = self._download(mission_type, what, stats)
                except CommandNotAcknowledged:
                    if outcome == "accepted":
                        raise
                    continue
                if self._same_list(items, stored, mission_type):
                    return
                if outcome == "accepted":
                    raise CommandNotAcknowledged(f"the {what} read back from the autopilot differs from "
                                                 "the one uploaded")
            raise CommandNotAcknowledged(f"the {what} upload got no answer after {_UPLOAD_TRIES} tries")

    def download(self, mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION) -> list[StoredItem]:
        """The list the vehicle holds (MISSION_REQUEST_LIST, then every item)."""
        what = LIST_NAMES.get(mission_type, "list")
        self.transfer_stats = TransferStats()
        with self._transfer():
            return self._download(mission_type, what, self.transfer_stats)

    # ---- the inbox --------------------------------------------------------------------------------------

    @contextmanager
    def _transfer(self):
        """Collect mission messages into the inbox for the length of one transfer."""
        self._mission_inbox.clear()
        self._transferring = True
        try:
            yield
        finally:
            self._transferring = False
            self._mission_inbox.clear()

    def _next_mission_msg(self, mission_type: int, vt0: float, wall0: float,
                          wall_min: float | None = None) -> object | None:
        """The next mission message of this list, or None after ``ack_timeout`` of silence
        (and at least ``wall_min`` wall seconds)."""
        inbox = self._mission_inbox
        while True:
            while inbox:
                m = inbox.popleft()
                if getattr(m, "mission_type", mission_type) == mission_type:
                    return m
            if self._timed_out(vt0, wall0, self.config.ack_timeout, wall_min):
                return None
            self._pump(0.02)
            self._raise_fault()

    # ---- upload -----------------------------------------------------------------------------------------

    def _serve_upload(self, items: list[tuple], mission_type: int, what: str, stats: TransferStats) -> str:
        """Answer item requests until the vehicle's verdict: "accepted", "restart" or "unsure"."""
        link = self.link
        asked: set[int] = set()
        vt0, wall0 = link.tboot, time.monotonic()
        while True:
            # a link busy with other traffic (a ground station fetching every parameter) delays the first
            # request as much as a later one: the same patience for both
            m = self._next_mission_msg(mission_type, vt0, wall0, _PATIENCE_WALL_S)
            if m is None:
                # silence: before any request the count was lost; after the last item, its ACK was
                return "unsure" if len(items) - 1 in asked else "restart"
            kind = m.get_type()
            if kind == "MISSION_ACK":
                if m.type == mavlink.MAV_MISSION_ACCEPTED and (len(items) == 0 or len(items) - 1 in asked):
                    return "accepted"
                if m.type == mavlink.MAV_MISSION_INVALID_SEQUENCE:
                    stats.out_of_sequence += 1   # the vehicle saw one of our duplicates: it asks again
                    continue
                if m.type == mavlink.MAV_MISSION_OPERATION_CANCELLED:
                    return "restart"
                if m.type == mavlink.MAV_MISSION_ACCEPTED:
                    continue   # a late ACK of an earlier transaction
                raise CommandNotAcknowledged(f"the autopilot refused the {what} upload "
                                             f"({mission_result_name(m.type)})")
            if kind not in ("MISSION_REQUEST_INT", "MISSION_REQUEST") or not 0 <= m.seq < len(items):
                continue
            vt0, wall0 = link.tboot, time.monotonic()
            stats.requests += 1
            stats.repeats += m.seq in asked
            asked.add(m.seq)
            frame, cmd, p1, p2, p3, p4, lat, lon, z = items[m.seq]
            link.mav.mission_item_int_send(link.sysid, link.compid, m.seq, frame, cmd, 0, 1, p1, p2, p3, p4,
                                           round(lat * 1e7), round(lon * 1e7), float(z), mission_type)

    # ---- download ---------------------------------------------------------------------------------------

    def _download(self, mission_type: int, what: str, stats: TransferStats) -> list[StoredItem]:
        link = self.link
        count = self._request_count(mission_type, what, stats)
        stored: list[StoredItem] = []
        for seq in range(count):
            stored.append(self._request_item(seq, mission_type, what, stats))
        link.mav.mission_ack_send(link.sysid, link.compid, mavlink.MAV_MISSION_ACCEPTED, mission_type)
        return stored

    def _request_count(self, mission_type: int, what: str, stats: TransferStats) -> int:
        link = self.link
        refusal = None   # a refusal may be the echo of a stray item of the upload: ask again first
        for attempt in range(self.config.retries):
            stats.item_retries += attempt > 0
            link.mav.mission_request_list_send(link.sysid, link.compid, mission_type)
            vt0, wall0 = link.tboot, time.monotonic()
            while (m := self._next_mission_msg(mission_type, vt0, wall0)) is not None:
                if m.get_type() == "MISSION_COUNT":
                    return m.count
                if m.get_type() == "MISSION_ACK" and m.type not in _ECHOES:
                    refusal = m.type
        if refusal is not None:
            raise CommandNotAcknowledged(f"the autopilot refused to send its {what} "
                                         f"({mission_result_name(refusal)})")
        raise CommandNotAcknowledged(f"the autopilot did not say how long its {what} is "
                                     f"after {self.config.retries} tries")

    def _request_item(self, seq: int, mission_type: int, what: str, stats: TransferStats) -> StoredItem:
        link = self.link
        refusal = None
        for attempt in range(self.config.retries + 2):   # items are many: a little more patience each
            stats.item_retries += attempt > 0
            link.mav.mission_request_int_send(link.sysid, link.compid, seq, mission_type)
            vt0, wall0 = link.tboot, time.monotonic()
            while (m := self._next_mission_msg(mission_type, vt0, wall0)) is not None:
                if m.get_type() in ("MISSION_ITEM_INT", "MISSION_ITEM") and m.seq == seq:
                    x, y = m.x, m.y
                    if m.get_type() == "MISSION_ITEM":
                        x, y = round(x * 1e7), round(y * 1e7)
                    return StoredItem(seq, m.command, int(x), int(y))
                if m.get_type() == "MISSION_ACK" and m.type not in _ECHOES:
                    refusal = m.type
        if refusal is not None:
            raise CommandNotAcknowledged(f"the autopilot refused {what} item {seq} "
                                         f"({mission_result_name(refusal)})")
        raise CommandNotAcknowledged(f"{what} item {seq} did not come after {self.config.retries + 2} requests")

    @staticmethod
    def _same_list(items: list[tuple], stored: list[StoredItem], mission_type: int) -> bool:
        """The vehicle holds what was uploaded: count, commands, and positions where it keeps them."""
        if len(stored) != len(items):
            return False
        for seq, (item, got) in enumerate(zip(items, stored)):
            if seq == 0 and mission_type == mavlink.MAV_MISSION_TYPE_MISSION:
                continue   # item 0 is home: a download returns the vehicle's own
            cmd, lat, lon = item[1], item[6], item[7]
            if got.command != cmd:
                return False
            if cmd in _POSITIONED and (abs(got.x - round(lat * 1e7)) > _E7_TOLERANCE
                                       or abs(got.y - round(lon * 1e7)) > _E7_TOLERANCE):
                return False
        return True
