"""Run in SITL's network by ``test_sitl.py``: connect a ``MavlinkVehicle`` to URL, upload a fence
and the take-off and landing mission, read the fence back, print what happened as JSON.

    python tests/transfer_probe.py URL PLAN.json RUNDIR
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from runtime.mavlink import MavlinkVehicle
from runtime.plan import Plan


def fence_items(lat: float, lon: float, n: int = 12) -> list[tuple]:
    """An inclusion polygon of ``n`` vertices, about 900 m across, around (lat, lon)."""
    import math
    cmd = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
    return [(mavlink.MAV_FRAME_GLOBAL, cmd, n, 0, 0, 0, lat + 0.004 * math.sin(2 * math.pi * i / n),
             lon + 0.005 * math.cos(2 * math.pi * i / n), 0.0) for i in range(n)]


def main(url: str, plan_path: str, rundir: str) -> None:
    vehicle = MavlinkVehicle(url, Plan.load(Path(plan_path)), rundir=Path(rundir))
    try:
        vehicle.connect()
        lat, lon = vehicle.latlon(*vehicle.home_xy)
        items = fence_items(lat, lon)
        vehicle.upload(items, mavlink.MAV_MISSION_TYPE_FENCE)
        fence_stats = dataclasses.asdict(vehicle.transfer_stats)
        vehicle.prepare_mission()
        mission_stats = dataclasses.asdict(vehicle.transfer_stats)
        back = vehicle.download(mavlink.MAV_MISSION_TYPE_FENCE)
        mission = vehicle.download(mavlink.MAV_MISSION_TYPE_MISSION)
        print(json.dumps({
            "uploaded": [[it[1], round(it[6] * 1e7), round(it[7] * 1e7)] for it in items],
            "fence": [[it.command, it.x, it.y] for it in back],
            "mission": [it.command for it in mission],
            "fence_stats": fence_stats, "mission_stats": mission_stats,
        }))
    finally:
        vehicle.close()


if __name__ == "__main__":
    main(*sys.argv[1:4])
