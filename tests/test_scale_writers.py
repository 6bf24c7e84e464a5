"""The run's writers at scale: columnar records, the buffered events.jsonl, the vehicle's skipped checks.

Each is a speed change that must not change behaviour: records read back equal to what was
appended, every line of events.jsonl is the line the JSON encoder writes and reaches the file
without a close, and the simulated vehicle arrives at the same step as when it checks every step.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time

import numpy as np
import pytest

from iterplan.simulators.kinematic import KinematicVehicle
from runtime.log import EventLog, PoseRecorder
from runtime.motion import plan_path
from runtime.records import arrival_records, photo_records, track_records
from runtime.vehicle import Pose


def photo(i, **over):
    rec = {"t": 1.5 * i, "action": "take_photo", "index": i, "row": i // 7, "col": i % 7, "lat": -35.0 - i * 1e-6,
           "lon": 149.0 + i * 1e-6, "x": 3.25 * i, "y": -2.0 * i, "heading": 0.1 * i}
    rec.update(over)
    return rec


def test_records_read_back_what_was_appended():
    table, plain = photo_records(), []
    for i in range(50):
        rec = photo(i, index=None, row=None, col=None) if i % 9 == 0 else photo(i, action="snap" if i % 2 else "take_photo")
        table.append(rec)
        plain.append(rec)
    assert len(table) == 50 and table == plain and list(table) == plain
    assert table[0] == plain[0] and table[-1] == plain[-1] and table[3:40:6] == plain[3:40:6]
    assert table[-1]["index"] == 49 and table[0]["index"] is None
    assert np.array_equal(table.column("x"), [p["x"] for p in plain])
    assert json.dumps(list(table)) == json.dumps(plain)
    with pytest.raises(IndexError):
        table[50]  # noqa: B018


def test_a_record_that_does_not_fit_keeps_the_table_exact():
    table = arrival_records()
    first = {"t": 1.0, "index": 3, "row": 0, "col": 3, "lat": -35.0, "lon": 149.0}
    odd = [{"t": 2, "index": 4, "row": 0, "col": 4, "lat": -35.0, "lon": 149.0},            # an int time
           {"t": 3.0, "index": 5, "row": 0, "col": 5, "lat": None, "lon": 149.0},          # a None float
           {"t": 4.0, "index": 6, "row": 0, "col": 6, "lat": -35.0, "lon": 149.0, "x": 1.0},  # another key
           {"t": 5.0, "index": True, "row": 0, "col": 7, "lat": -35.0, "lon": 149.0}]       # a bool
    table.append(first)
    table.extend(odd)
    assert list(table) == [first, *odd]
    assert type(table[1]["t"]) is int and table[4]["index"] is True


def test_records_restore_and_track_tuples():
    table = photo_records()
    table.extend(photo(i) for i in range(5))
    table[:] = [photo(7), photo(8)]
    assert [p["index"] for p in table] == [7, 8]
    track = track_records()
    samples = [(0.1 * i, float(i), -float(i), 100.0, 0.5) for i in range(25)]
    track.extend(samples)
    assert track == samples and track[-1] == samples[-1] and track[::7] == samples[::7]


class _Vehicle:
    def __init__(self):
        self.p, self.altitude = Pose(10.0, 20.0, 0.3), 100.0

    def pose(self):
        return self.p


def latlon(x, y):
    return -35.0 + y * 1e-5, 149.0 + x * 1e-5


def test_event_lines_are_the_encoders_lines(tmp_path):
    vehicle = _Vehicle()
    log = EventLog(tmp_path / "events.jsonl", PoseRecorder(latlon, vehicle))
    cases = [(1.23456, "go_next", 3, 4, {"index": 5, "row": 0, "col": 5}),
             (2.0, "arrived", 4, 5, None),
             (2.0, 'odd "label"\u00e9', 5, 6, None),
             (float("inf"), "x", 1, 2, None),                                    # the encoder's Infinity
             (np.float64(3.5), "y", 1, 2, {"index": 1, "row": 0, "col": 1}),   # numpy time
             (4.0, "z", 1, 2, {"row": 0, "index": 1, "col": 1})]                 # keys in another order
    expected = []
    for t, label, a, b, where in cases:
        vehicle.p = Pose(vehicle.p.x + 1.0, vehicle.p.y, vehicle.p.heading)
        log.event(t, label, a, b, where)
        lat, lon = latlon(vehicle.p.x, vehicle.p.y)
        record = {"t": round(t, 3), "label": label, "from": a, "to": b, "loc": where,
                  "pose": [round(lat, 7), round(lon, 7), 100.0, round((90.0 - math.degrees(0.3)) % 360.0, 1)]}
        expected.append(json.dumps(record, separators=(",", ":")))
    log.close()
    assert (tmp_path / "events.jsonl").read_text().splitlines() == expected


def test_lines_reach_the_file_without_a_close(tmp_path):
    # A child writes one line and then sleeps without closing: the line must be on disk meanwhile,
    # and still be there after the child is killed.
    path = tmp_path / "events.jsonl"
    child = subprocess.Popen([sys.executable, "-c",
                              "import sys, time; sys.path.insert(0, sys.argv[2])\n"
                              "from runtime.log import EventLog\n"
                              "log = EventLog(sys.argv[1]); log.note(1.0, start='x')\n"
                              "time.sleep(60)", str(path), str(__import__("pathlib").Path(__file__).parents[1])])
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not (path.exists() and path.read_text().endswith("\n")):
            time.sleep(0.05)
        assert path.read_text() == '{"t":1.0,"start":"x"}\n'
    finally:
        child.kill()
        child.wait()
    assert path.read_text() == '{"t":1.0,"start":"x"}\n'


def test_a_normal_exit_flushes_without_close(tmp_path):
    path = tmp_path / "events.jsonl"
    subprocess.run([sys.executable, "-c",
                    "import sys; sys.path.insert(0, sys.argv[2])\n"
                    "from runtime.log import EventLog\n"
                    "log = EventLog(sys.argv[1], flush_every=3600)\n"
                    "for i in range(1000): log.note(float(i), n=i)", str(path),
                    str(__import__("pathlib").Path(__file__).parents[1])], check=True)
    assert len(path.read_text().splitlines()) == 1000


def fly_legs(check_every_step: bool) -> list:
    v = KinematicVehicle(Pose(0.0, 0.0, 0.0), 17.0, 50.0, 100.0)
    if check_every_step:
        v._safe_steps = lambda reach: 0
    v.takeoff()
    log = []
    targets = [(400.0, 300.0), (-200.0, 450.0), (0.0, -600.0), (900.0, 0.0)]
    for target in targets:
        v.wait_event()
        log.append((v.events.popleft(), round(v.t, 6), v.pose().x, v.pose().y))
        v.go(plan_path(v.pose(), target, 50.0, None), target, 25.0)
    v.wait_event()
    log.append((v.events.popleft(), round(v.t, 6), v.pose().x, v.pose().y))
    v.land()
    v.wait_event()
    log.append((v.events.popleft(), round(v.t, 6), v.distance, len(v.track)))
    return log


def test_skipped_arrival_checks_arrive_at_the_same_step():
    fast, slow = fly_legs(False), fly_legs(True)
    assert [e[0] for e in fast] == ["airborne", "arrived", "arrived", "arrived", "arrived", "landed"]
    assert fast == slow


def test_an_int_beyond_64_bits_keeps_the_table_exact():
    table = arrival_records()
    first = {"t": 1.0, "index": 3, "row": 0, "col": 3, "lat": -35.0, "lon": 149.0}
    huge = {"t": 2.0, "index": 1 << 70, "row": 0, "col": 4, "lat": -35.0, "lon": 149.0}
    table.extend([first, huge, first])
    assert list(table) == [first, huge, first]
