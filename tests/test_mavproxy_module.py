"""`module load iterplan` inside a real MAVProxy, as an operator uses it: on the built-in simulator
(pause and resume; two flights in one session, one output, a fresh status each; the heartbeat
warning; unload), and on the real ArduPlane SITL (one task flown twice in a row, with pause and
resume).

MAVProxy comes from tests/mavproxy_env.py: the one installed beside iterplan, or a console-only
MAVProxy installed once into a cache folder; the tests skip, saying why, when neither can be had.
"""

from __future__ import annotations

import json
import subprocess
import threading
import time
from pathlib import Path

import pytest

from iterplan.commands.fly import SIM_PARAMS

import sitl as sitl_mod
from conftest import TASKS, iterplan_exe
from mavproxy_env import mavproxy
from small_tasks import ORDERED


class Session:
    """A MAVProxy process on ``master`` with ``module load iterplan``; its output collected as it comes."""

    def __init__(self, master: str, workdir: Path, popen=subprocess.Popen, commands=()):
        argv, env = mavproxy()
        cmd = "; ".join(["module load iterplan", *commands])
        self.proc = popen([*argv, f"--master={master}", f"--state-basedir={workdir}", f"--cmd={cmd}"],
                          stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          cwd=workdir, env=env)
        self.lines: list[str] = []
        threading.Thread(target=lambda: self.lines.extend(iter(self.proc.stdout.readline, "")), daemon=True).start()

    @property
    def text(self) -> str:
        return "".join(self.lines)

    def mark(self) -> int:
        """A place in the output: ``wait_for(..., after=mark)`` looks only at what came later."""
        return len(self.lines)

    def wait_for(self, text: str, timeout: float, after: int = 0) -> None:
        deadline = time.monotonic() + timeout
        while not any(text in line for line in self.lines[after:]):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise AssertionError(f"no {text!r} within {timeout} s:\n{self.text[-6000:]}")
            time.sleep(0.1)

    def send(self, command: str) -> None:
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def close(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()


def arrivals(rundir: Path) -> int:
    path = rundir / "events.jsonl"
    return sum('"label": "arrived"' in x or '"label":"arrived"' in x
               for x in (path.read_text().splitlines() if path.exists() else []))


def until(cond, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.05)
    return False


def fly_with_pause(session: Session, task: Path, rundir: Path, done: str, vehicle_clock, timeout: float) -> None:
    """``iterplan start``, pause after two arrivals for 30 s of vehicle time, resume, wait for ``done``."""
    start = session.mark()
    session.send(f"iterplan start {task} {rundir}")
    session.wait_for("pre-flight checks passed", 120, after=start)
    assert until(lambda: arrivals(rundir) >= 2, timeout), session.text[-6000:]
    session.send("iterplan pause")
    session.wait_for("paused by the operator", 30, after=start)
    session.send("iterplan status")
    session.wait_for("paused (operator)", 15, after=start)
    t0 = vehicle_clock()
    assert until(lambda: vehicle_clock() >= t0 + 30.0, 60)
    paused = arrivals(rundir)
    session.send("iterplan resume")
    session.wait_for("resumed by the operator", 30, after=start)
    session.wait_for(done, timeout, after=start)
    assert arrivals(rundir) > paused


def start_sim(speedup: float = 10.0):
    from iterplan.simulators.arduplane import ArduPlaneSimulator

    return ArduPlaneSimulator(listen="udp:127.0.0.1:0", speedup=speedup, home=(-35.3650, 149.1630, 584, 90),
                              params=dict(SIM_PARAMS)).start()


def test_module_flies_pauses_and_resumes(tmp_path):
    sim = start_sim()
    session = Session(f"udpout:127.0.0.1:{sim.port}", tmp_path)
    try:
        session.wait_for("Loaded module iterplan", 30)
        fly_with_pause(session, TASKS / "cover.yaml", tmp_path / "run", "cover: done", lambda: sim.time, 240)
    finally:
        session.close()
        sim.stop()
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["photos"] == 61 and summary["outcome"] == "done"
    assert arrivals(tmp_path / "run") == 61


def test_two_flights_in_one_session_share_one_output_and_each_has_its_own_status(tmp_path):
    task = tmp_path / "ordered_small.yaml"
    task.write_text(ORDERED)
    sim = start_sim()
    session = Session(f"udpout:127.0.0.1:{sim.port}", tmp_path)
    try:
        session.wait_for("Loaded module iterplan", 30)
        for n in (1, 2):
            start = session.mark()
            session.send(f"iterplan start {task} {tmp_path / f'run{n}'}")
            if n == 1:   # MAVProxy's 1 Hz heartbeat at a speed-up of 10: the operator is told the fix
                session.wait_for("set heartbeat 20", 60, after=start)
                session.send("set heartbeat 20")
            session.wait_for("ordered_small: done", 240, after=start)
            session.wait_for("iterplan: done", 30, after=start)
            session.wait_for(f"(flight {n})", 30, after=start)
            assert "a mission is already" not in "".join(session.lines[start:])
        mark = session.mark()
        session.send("output list")
        session.wait_for("1 outputs", 15, after=mark)   # the module's one output, not one per start
        session.send("module unload iterplan")
        session.wait_for("Removing output", 15, after=mark)
        session.send("output list")
        session.wait_for("0 outputs", 15, after=mark)
    finally:
        session.close()
        sim.stop()
    for n in (1, 2):
        summary = json.loads((tmp_path / f"run{n}" / "summary.json").read_text())
        assert summary["outcome"] == "done" and arrivals(tmp_path / f"run{n}") >= 3, summary


@pytest.mark.skipif(sitl_mod.skip_reason() is not None, reason=sitl_mod.skip_reason() or "")
def test_on_real_sitl_one_task_flies_twice_in_a_row_with_pause_and_resume(tmp_path):
    task = tmp_path / "ordered_small.yaml"
    task.write_text(ORDERED)
    s = sitl_mod.Sitl(tmp_path / "sitl", home=(-35.3650, 149.1630, 584.0, 90.0), speedup=10.0,
                      params=[Path(__file__).with_name("sitl_ci.parm")]).start()
    try:
        r = s.run([iterplan_exe(), "setup", task, "--connect", s.url, "--write", "--reboot"], timeout=120)
        assert r.returncode == 0, r.stdout + r.stderr
        session = Session(s.url, tmp_path, popen=s.popen, commands=["set heartbeat 20"])
        try:
            session.wait_for("Loaded module iterplan", 60)
            for n in (1, 2):
                fly_with_pause(session, task, tmp_path / f"run{n}", "ordered_small: done",
                               lambda: time.monotonic() * 10.0, 400)
                session.wait_for(f"(flight {n})", 30)
            assert "GCS failsafe will trip" not in session.text   # 20 Hz is enough at 10x
        finally:
            session.close()
    finally:
        s.stop()
    for n in (1, 2):
        summary = json.loads((tmp_path / f"run{n}" / "summary.json").read_text())
        assert summary["outcome"] == "done" and arrivals(tmp_path / f"run{n}") >= 3, summary
