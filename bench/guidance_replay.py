"""Replay a recorded flight's guided targets through the built-in simulator's flight model; print how far
its predictions land from where the aircraft really flew.

    .venv/bin/python bench/guidance_replay.py RUNDIR/flight.tlog [more.tlog ...] [--horizon 10] [--every 2]

For every ``--every`` s of GUIDED flight (after the first target), the model starts from the recorded
position, course and ground speed, is given the recorded DO_REPOSITION targets (centre, radius,
direction, as ArduPlane reads param3/param4) as they were sent, and flies ``--horizon`` s; the table
gives the distance between its position and the recorded one at the horizon (median, 90th percentile,
mean) per model: the calibrated ``L1LoiterModel`` (iterplan/simulators/arduplane/guidance.py) and
the model the simulator had before it (FixedWingModel: 45 degree bank at cruise, 8 s L1, circles as
asked). This is how TURN_EFFICIENCY and EAS2TAS were checked against SITL (docs/flying.md "Turns").
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
from pymavlink import mavutil  # noqa: E402

from iterplan.simulators.arduplane.guidance import L1LoiterModel  # noqa: E402
from iterplan.simulators.fixedwing import FixedWingModel  # noqa: E402
from runtime.vehicle import Pose  # noqa: E402

GUIDED = 15
DO_REPOSITION = 192


def read(tlog: str):
    """(positions [t, x, y, vx, vy], targets [t, x, y, signed radius], guided [t0, t1] spans), vehicle time."""
    m = mavutil.mavlink_connection(tlog)
    lat0 = lon0 = None
    tb, pos, cmds, spans, mode = 0.0, [], [], [], None
    radius = 0.0

    def xy(lat, lon):
        return (lon - lon0) * math.cos(math.radians(lat0)) * 111319.49, (lat - lat0) * 111319.49
    while True:
        msg = m.recv_match()
        if msg is None:
            break
        kind = msg.get_type()
        if kind == "HOME_POSITION":
            lat0, lon0 = msg.latitude / 1e7, msg.longitude / 1e7
        if lat0 is None:
            continue
        if hasattr(msg, "time_boot_ms"):
            tb = msg.time_boot_ms / 1000.0
        if kind == "GLOBAL_POSITION_INT":
            x, y = xy(msg.lat / 1e7, msg.lon / 1e7)
            pos.append((tb, x, y, msg.vy / 100.0, msg.vx / 100.0))
        elif kind == "HEARTBEAT" and msg.get_srcSystem() == 1:
            if msg.custom_mode == GUIDED and mode != GUIDED:
                spans.append([tb, math.inf])
            elif msg.custom_mode != GUIDED and mode == GUIDED and spans:
                spans[-1][1] = tb
            mode = msg.custom_mode
        elif kind == "COMMAND_INT" and msg.command == DO_REPOSITION and msg.get_srcSystem() != 1:
            if msg.param3 > 0:   # ArduPlane keeps radius and direction otherwise
                radius = -msg.param3 if (not math.isnan(msg.param4) and msg.param4 != 0) else msg.param3
            x, y = xy(msg.x / 1e7, msg.y / 1e7)
            cmds.append((tb, x, y, radius))
    return np.array(pos), np.array(cmds), spans


def predict(make, pos, cmds, t0: float, horizon: float) -> float | None:
    """Distance between the model's and the recorded position ``horizon`` s after ``t0``."""
    i = np.searchsorted(pos[:, 0], t0)
    j = np.searchsorted(pos[:, 0], t0 + horizon)
    if j >= len(pos) or i >= len(pos):
        return None
    t, x, y, vx, vy = pos[i]
    gs = math.hypot(vx, vy)
    if gs < 5.0:
        return None
    model = make(Pose(x, y, math.atan2(vy, vx)), gs)
    k = np.searchsorted(cmds[:, 0], t, side="right") - 1
    if k < 0:
        return None
    while t < pos[j, 0] - 1e-9:
        _, cx, cy, r = cmds[k]
        model.loiter((cx, cy), abs(r), r >= 0)
        nxt = cmds[k + 1, 0] if k + 1 < len(cmds) else math.inf
        dt = min(nxt, pos[j, 0]) - t
        model.advance(dt, 0.05)
        t += dt
        if t >= nxt - 1e-9:
            k += 1
    return math.hypot(model.pose.x - pos[j, 1], model.pose.y - pos[j, 2])


MODELS = {
    "L1LoiterModel (calibrated)": lambda pose, gs: L1LoiterModel(pose, gs),
    "FixedWingModel (before)": lambda pose, gs: _old(pose, gs),
}


def _old(pose, gs):
    class Old(FixedWingModel):
        def loiter(self, centre, radius, clockwise=True):
            super().loiter(centre, max(radius, self.min_turn_radius), clockwise)
    return Old(pose, gs, 22.0 ** 2 / (9.80665 * math.tan(math.radians(45.0))))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("tlogs", nargs="+")
    ap.add_argument("--horizon", type=float, default=10.0)
    ap.add_argument("--every", type=float, default=2.0)
    args = ap.parse_args()
    errs: dict[str, list[float]] = {name: [] for name in MODELS}
    for tlog in args.tlogs:
        pos, cmds, spans = read(tlog)
        for t0, t1 in spans:
            first = cmds[cmds[:, 0] >= t0]
            if not len(first):
                continue
            t = first[0, 0] + 0.5
            while t + args.horizon < min(t1, pos[-1, 0]):
                for name, make in MODELS.items():
                    e = predict(make, pos, cmds, t, args.horizon)
                    if e is not None:
                        errs[name].append(e)
                t += args.every
    print(f"| model | windows of {args.horizon:g} s | median error | 90th percentile | mean |")
    print("|---|---|---|---|---|")
    for name, e in errs.items():
        a = np.array(e)
        print(f"| {name} | {len(a)} | {np.median(a):.1f} m | {np.percentile(a, 90):.1f} m | {a.mean():.1f} m |")


if __name__ == "__main__":
    main()
