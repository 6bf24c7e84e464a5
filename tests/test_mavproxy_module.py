"""`module load iterplan` inside a real MAVProxy, flying the built-in simulator.

Needs MAVProxy in the test environment (`pip install '.[mavproxy]'`, or MAVProxy
with --no-deps plus pyserial, defusedxml and pynmeagps for a console-only
MAVProxy); skipped otherwise.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from conftest import TASKS

pytest.importorskip("MAVProxy")
MAVPROXY = shutil.which("mavproxy.py", path=str(Path(sys.executable).parent)) or shutil.which("mavproxy.py")
pytestmark = pytest.mark.skipif(MAVPROXY is None, reason="mavproxy.py is not installed")

SIM_PARAMS = {"FS_LONG_ACTN": 1, "FS_GCS_ENABL": 1, "BATT_FS_LOW_ACT": 1, "BATT_LOW_VOLT": 10.5, "FENCE_TYPE": 4}


def test_module_flies_pauses_and_resumes(tmp_path):
    from iterplan.simulators.arduplane import ArduPlaneSimulator

    sim = ArduPlaneSimulator(listen="udp:127.0.0.1:0", speedup=10, home=(-35.3650, 149.1630, 584, 90), params=SIM_PARAMS)
    sim.start()
    proc = subprocess.Popen([MAVPROXY, f"--master=udpout:127.0.0.1:{sim.port}",
                             f"--state-basedir={tmp_path}",
                             f"--cmd=module load iterplan; iterplan start {TASKS / 'cover.yaml'} {tmp_path / 'run'}"],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            cwd=tmp_path)
    out: list[str] = []
    reader = threading.Thread(target=lambda: out.extend(iter(proc.stdout.readline, "")), daemon=True)
    reader.start()

    def wait_for(text, timeout):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if any(text in line for line in out):
                return True
            time.sleep(0.2)
        return False

    def arrivals() -> int:
        path = tmp_path / "run" / "events.jsonl"
        text = path.read_text() if path.exists() else ""
        return text.count('"label":"arrived"') + text.count('"label": "arrived"')

    def until(cond, timeout):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if cond():
                return True
            time.sleep(0.05)
        return False

    def send(cmd):
        proc.stdin.write(cmd + "\n")
        proc.stdin.flush()

    try:
        assert wait_for("Loaded module iterplan", 30), "".join(out)
        assert wait_for("pre-flight checks passed", 90), "".join(out)
        assert until(lambda: arrivals() >= 2, 120), "".join(out)   # flying the plan
        send("iterplan pause")
        assert wait_for("paused by the operator", 30), "".join(out)
        send("iterplan status")
        assert wait_for("paused (operator)", 15), "".join(out)
        t0 = sim.time
        assert until(lambda: sim.time >= t0 + 30.0, 60)   # 30 s of vehicle time paused
        paused_arrivals = arrivals()
        send("iterplan resume")
        assert wait_for("resumed by the operator", 30), "".join(out)
        assert wait_for("cover: done", 240), "".join(out)
        assert arrivals() > paused_arrivals
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
        sim.stop()
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["photos"] == 61 and summary["outcome"] == "done"
    labels = [json.loads(x).get("label") for x in (tmp_path / "run" / "events.jsonl").read_text().splitlines()]
    assert labels.count("arrived") == 61
