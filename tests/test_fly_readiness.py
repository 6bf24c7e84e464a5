"""``fly`` waits until the autopilot is ready, puts it in an armable mode and retries arming (issue 10, item 3).

On the built-in simulator, which reports as ArduPlane does: GLOBAL_POSITION_INT 0, 0 until the first
fix, GPS_GLOBAL_ORIGIN and HOME_POSITION then, SYS_STATUS's pre-arm bit, "RTL mode not armable",
MISSION_START DENIED in AUTO. The same on real SITL: tests/test_sitl.py.
"""

from __future__ import annotations

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from test_fly_sim import FIRE_PATROL, run_fly, start_sim, write_task

from iterplan.simulators.arduplane.modes import RTL
from runtime.mavlink import MavlinkConfig, MavlinkVehicle

from plan_helpers import make_plan


def acks(tlog, command: int) -> list[int]:
    """The results of every COMMAND_ACK for ``command`` in a tlog."""
    log = mavutil.mavlink_connection(str(tlog), dialect="ardupilotmega")
    out = []
    while (m := log.recv_match(type="COMMAND_ACK")) is not None:
        if m.command == command:
            out.append(m.result)
    return out


def test_connect_waits_for_the_origin_and_ignores_the_zero_position():
    sim = start_sim(gps_warmup=40.0)
    vehicle = MavlinkVehicle(f"udpout:127.0.0.1:{sim.port}", make_plan(), config=MavlinkConfig())
    said = []
    vehicle.status = said.append
    try:
        vehicle.connect()
        # ready only after the simulated 40 s of GPS warm-up, in vehicle time
        assert vehicle.link.tboot >= 40.0
        assert any(s.startswith("waiting for a 3D GPS fix, the EKF origin") for s in said), said
        assert any(s.startswith("autopilot ready") for s in said)
        assert vehicle._origin is not None and vehicle.home_latlon is not None
        # the pose is the aircraft's (at home), never lat/lon 0, 0 in the plan's frame
        assert abs(vehicle.pose().x) < 50 and abs(vehicle.pose().y) < 50
    finally:
        vehicle.close()
        sim.stop()


def test_fly_arms_from_rtl_after_the_autopilot_is_ready(tmp_path):
    """A plane left in RTL by a ground GCS failsafe, its GPS still warming up: fly waits, switches, flies."""
    task = write_task(tmp_path, FIRE_PATROL, "fire_patrol")
    rundir = tmp_path / "run"
    sim = start_sim(gps_warmup=20.0)
    try:
        sim.call(lambda ap: ap.set_mode(RTL))
        code, out, err = run_fly([str(task), "--connect", f"udpout:127.0.0.1:{sim.port}", "-o", str(rundir),
                                  "--quiet"])
    finally:
        sim.stop()
    assert code == 0, out + err
    assert "waiting for a 3D GPS fix" in err
    assert "in RTL, which cannot arm: switching to MANUAL" in err
    # armed outside AUTO, then MISSION_START, accepted; never sent in AUTO (where ArduPlane denies it)
    assert acks(rundir / "flight.tlog", mavlink.MAV_CMD_MISSION_START) == [mavlink.MAV_RESULT_ACCEPTED]


def test_a_transient_arming_refusal_is_retried(tmp_path):
    """The autopilot refuses the first try (as SITL's IMUs while they settle), then arms: fly retries."""
    task = write_task(tmp_path, FIRE_PATROL, "fire_patrol")
    rundir = tmp_path / "run"
    sim = start_sim()
    tries = []

    def settle(ap):
        arm = ap.arm

        def arm_once_settled(force=False):
            tries.append(ap.t)
            return (False, "Arm: Accels inconsistent") if len(tries) == 1 else arm(force)
        ap.arm = arm_once_settled
    sim.call(settle)
    try:
        code, out, err = run_fly([str(task), "--connect", f"udpout:127.0.0.1:{sim.port}", "-o", str(rundir),
                                  "--quiet"])
    finally:
        sim.stop()
    assert code == 0, out + err
    assert "arming refused (MAV_RESULT_FAILED), try 1; the autopilot says: Arm: Accels inconsistent" in err
    assert len(tries) == 2 and tries[1] - tries[0] > 0.5   # backed off (1 s of vehicle time as fly saw it)


def fly_against_tcp_peer(tmp_path, handler) -> tuple[int, str, str]:
    """``iterplan fly`` connected to a one-connection TCP server on loopback that runs ``handler(conn)``."""
    import socket
    import threading

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)

    def serve():
        conn, _ = server.accept()
        handler(conn)
        conn.close()
    threading.Thread(target=serve, daemon=True).start()
    task = write_task(tmp_path, FIRE_PATROL, "fire_patrol")
    try:
        return run_fly([str(task), "--connect", f"tcp:127.0.0.1:{server.getsockname()[1]}",
                        "-o", str(tmp_path / "run"), "--quiet", "--heartbeat-timeout", "30"])
    finally:
        server.close()


def test_a_tcp_peer_that_is_not_mavlink_is_one_clear_error(tmp_path):
    """A TCP server that answers with text and hangs up: one error line, well within the heartbeat timeout."""
    import socket

    def answer(conn):
        conn.sendall(b"SSH-2.0-OpenSSH_9.2\r\n")
        # hang up our side (FIN), then drain until the client goes: closing with its heartbeats
        # unread would reset the connection instead, and a reset may drop the banner in flight
        conn.shutdown(socket.SHUT_WR)
        conn.settimeout(30)
        try:
            while conn.recv(4096):
                pass
        except OSError:
            pass
    code, out, err = fly_against_tcp_peer(tmp_path, answer)
    assert code == 2
    # (not "no heartbeat in 30 s": the closed peer is seen at once)
    assert "the peer closed the connection before any MAVLink heartbeat" in err
    assert "bytes that are not MAVLink" in err
    assert "EOF on TCP socket" not in out + err and (out + err).count("\n") < 10


def test_a_tcp_peer_that_resets_the_connection_is_the_same_clear_error(tmp_path):
    """A peer that hangs up with our heartbeats unread resets the connection (RST), not closes it."""
    import socket
    import struct
    import time

    def reset(conn):
        time.sleep(0.5)  # the client's heartbeats arrive and stay unread
        conn.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))  # close = RST
    code, out, err = fly_against_tcp_peer(tmp_path, reset)
    assert code == 2, out + err
    assert "the peer closed the connection before any MAVLink heartbeat" in err, err
    assert "Traceback" not in err and (out + err).count("\n") < 10


def test_sim_resume_takes_off_again_and_finishes(tmp_path):
    """``fly --sim --resume``: the journal's aircraft was in the air, the new simulated one is on the ground."""
    import json
    import signal
    import subprocess
    import sys

    from test_fly_sim import PATROL_CELLS, cells, events, labels, until

    task = write_task(tmp_path, FIRE_PATROL, "fire_patrol")
    rundir = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "iterplan.commands.fly", str(task), "--sim", "--speedup", "25",
                             "-o", str(rundir), "--quiet"], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    try:
        until(lambda: len(labels(rundir, "arrived")) >= 2 or proc.poll() is not None, 300)
        assert proc.poll() is None, proc.communicate()
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    code, out, err = run_fly([str(task), "--sim", "--speedup", "25", "--resume", str(rundir), "--quiet"])
    assert code == 0, out + err
    assert "the aircraft is on the ground: taking off again to resume the mission" in err
    assert [e for e in events(rundir) if "resumed" in e]
    assert sorted(cells(labels(rundir, "arrived"))) == sorted(PATROL_CELLS)   # nothing lost, nothing repeated
    assert json.loads((rundir / "summary.json").read_text())["outcome"] == "done"


def _sim_vehicle(*flags):
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-m", "iterplan.simulators.arduplane", "--listen", "udp:127.0.0.1:0",
                             "--speedup", "25", "--home", "-35.365,149.163,584,90", *flags],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    return proc, int(line.split("udp:127.0.0.1:")[1].split(",")[0])


def test_sim_vehicle_is_stock_and_configured_passes_the_preflight(tmp_path):
    """Stock (as SITL) fly refuses, naming what to set; with --configured its pre-flight passes."""
    task = write_task(tmp_path, FIRE_PATROL, "fire_patrol")
    for flags, code_wanted in (((), 2), (("--configured",), 0)):
        proc, port = _sim_vehicle(*flags)
        try:
            code, out, err = run_fly([str(task), "--connect", f"udpout:127.0.0.1:{port}", "-o",
                                      str(tmp_path / f"run{len(flags)}"), "--quiet"])
        finally:
            proc.kill()
            proc.wait(10)
        assert code == code_wanted, out + err
        if flags:
            assert "pre-flight checks passed" in err
        else:
            assert "RTL_AUTOLAND = 0" in err and "FS_LONG_ACTN = 0" in err
