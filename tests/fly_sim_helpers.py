"""The helpers of the ``iterplan fly`` tests on the built-in ArduPlane simulator: start a simulator,
run ``fly`` in-process, read events.jsonl and the tlog, inject faults with a UDP relay, wait
(bounded) for conditions in wall or vehicle time."""

from __future__ import annotations

import json
import select
import socket
import threading
import time
from pathlib import Path

from click.testing import CliRunner
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from iterplan.commands.fly import SIM_PARAMS, fly
from iterplan.simulators.arduplane import ArduPlaneSimulator
from runtime.controller import Controller, Monitor

SPEEDUP = 25.0


def write_task(tmp_path: Path, text: str, name: str) -> Path:
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return path


def start_sim(speedup: float = SPEEDUP, listen: str = "udp:127.0.0.1:0", **kw) -> ArduPlaneSimulator:
    params = dict(SIM_PARAMS)
    params.update(kw.pop("params", {}))
    return ArduPlaneSimulator(listen=listen, speedup=speedup, home=(-35.365, 149.163, 584.0, 90.0),
                      params=params, **kw).start()


def run_fly(args: list[str]):
    runner = CliRunner()
    result = runner.invoke(fly, args, catch_exceptions=False)
    stderr = result.stderr if hasattr(result, "stderr") else ""
    return result.exit_code, result.stdout, stderr


def fly_on_new_sim(task, rundir, *extra, scheme: str = "udpout", **sim_kw):
    """Start a simulator (``start_sim(**sim_kw)``), fly ``task`` on it into ``rundir``, stop it."""
    sim = start_sim(**sim_kw)
    try:
        return run_fly([str(task), "--connect", f"{scheme}:127.0.0.1:{sim.port}", "-o", str(rundir), *extra])
    finally:
        sim.stop()


def events(rundir: Path) -> list[dict]:
    path = rundir / "events.jsonl"
    if not path.exists():
        return []
    out = []
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            pass  # a line being written
    return out


def labels(rundir: Path, label: str) -> list[dict]:
    return [e for e in events(rundir) if e.get("label") == label]


def replay(rundir: Path, name: str) -> tuple[Monitor, list[str]]:
    """The controller's monitor over the whole of events.jsonl (every label, every bulk skip)."""
    controller = Controller.load(rundir / f"{name}.controller.json")
    m = Monitor(controller)
    taken = []
    for e in events(rundir):
        if "label" in e:
            assert e["from"] == m.state, e
            m.step(e["label"])
            assert e["to"] == m.state, e
            taken.append(e["label"])
        elif "skip" in e:
            for _ in range(e["skip"]):
                m.walk(e["round"])
        assert "error" not in e, e
    return m, taken


def cells(rows: list[dict]) -> list[tuple[int, int]]:
    return [(e["loc"]["row"], e["loc"]["col"]) for e in rows]


def until(cond, timeout: float = 60.0) -> bool:
    """Poll ``cond()`` until it holds (True) or ``timeout`` wall seconds pass (False)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.005)
    return False


def vehicle_seconds(sim: ArduPlaneSimulator, seconds: float, timeout: float = 60.0) -> None:
    """Wait until ``seconds`` of the simulator's vehicle time have passed (not wall time)."""
    t0 = sim.time
    assert until(lambda: sim.time >= t0 + seconds, timeout), f"the simulator's clock stopped at {sim.time}"


def when(cond, action, timeout: float = 60.0) -> threading.Thread:
    """Run ``action()`` in a thread as soon as ``cond()`` holds (bounded)."""
    def loop():
        if until(cond, timeout):
            action()
    t = threading.Thread(target=loop, daemon=True)
    t.start()
    return t


class Relay:
    """A UDP relay runtime <-> simulator that can cut the link or drop chosen messages from the vehicle."""

    def __init__(self, sim_port: int):
        self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.front.bind(("127.0.0.1", 0))
        self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.back.bind(("127.0.0.1", 0))
        self.sim = ("127.0.0.1", sim_port)
        self.port = self.front.getsockname()[1]
        self.client = None
        self.cut = False
        self.cut_up = False   # only runtime -> vehicle
        self.drop = None      # predicate on a parsed message from the vehicle
        self.dropped = 0
        self._parser = mavlink.MAVLink(None)
        self._parser.robust_parsing = True
        self._stop = False
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop:
            ready, _, _ = select.select([self.front, self.back], [], [], 0.05)
            for s in ready:
                try:
                    data, addr = s.recvfrom(65535)
                except OSError:
                    continue
                if s is self.front:
                    self.client = addr
                    if not self.cut and not self.cut_up:
                        self.back.sendto(data, self.sim)
                elif not self.cut and self.client is not None:
                    if self.drop is not None:
                        msgs = self._parser.parse_buffer(data) or []
                        if any(self.drop(m) for m in msgs):
                            self.dropped += 1
                            continue
                    self.front.sendto(data, self.client)

    def close(self):
        self._stop = True
        self._thread.join(2.0)
        self.front.close()
        self.back.close()


def common_checks(rundir: Path, name: str):
    for f in ("events.jsonl", "summary.json", "track.geojson", "track.png", "flight.tlog", "fence.plan",
              "journal.json"):
        assert (rundir / f).exists(), f
    fence = json.loads((rundir / "fence.plan").read_text())
    assert fence["fileType"] == "Plan" and fence["geoFence"]["polygons"][0]["inclusion"] is True
    return replay(rundir, name)


def tlog_summary(path: Path) -> dict:
    from pymavlink import mavutil
    log = mavutil.mavlink_connection(str(path))
    out: dict = {}
    while True:
        m = log.recv_match()
        if m is None:
            break
        key = (m.get_srcSystem(), m.get_type())
        out[key] = out.get(key, 0) + 1
    return out


def stays(rundir: Path, sensor: str) -> list[tuple[dict, dict]]:
    """Consecutive answers of a current-location sensor at one location: (first, again).

    An ask is logged before the layer carries it out (and waits), its answer after. A go_next in
    between ends the stay: asking again after flying back to the same location is a new visit."""
    pairs, last = [], None
    for e in events(rundir):
        if e.get("label") == "go_next":
            last = None
        elif e.get("label") in (f"yes_{sensor}", f"no_{sensor}"):
            if last is not None and last["loc"]["index"] == e["loc"]["index"]:
                pairs.append((last, e))
            last = e
    return pairs


def stay_checks(rundir: Path, sensor: str) -> list[tuple[dict, dict]]:
    """The stays happened, in vehicle time: the sensor's 2 s period between two answers at one location."""
    pairs = stays(rundir, sensor)
    assert pairs, f"no stay: {sensor} never answered twice at one location"
    for a, b in pairs:
        # the vehicle waited: 2 s of vehicle time between the asks, give or take a position report
        assert b["t"] - a["t"] >= 1.5, (a, b)
    return pairs
