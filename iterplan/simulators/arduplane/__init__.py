"""A built-in ArduPlane simulator that speaks MAVLink like ArduPlane SITL.

``ArduPlaneSimulator(listen="udp:127.0.0.1:0", speedup=50).start()`` runs a simulated
fixed-wing on a free loopback port (``.port``); a ground station connects with
``mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}")`` and sends a HEARTBEAT
first (a listening UDP endpoint replies to whoever sent last).  ``iterplan
sim-vehicle`` is the command-line front end (:mod:`iterplan.commands.sim_vehicle`).

Modules: ``autopilot`` (mission execution, guided flight, failsafes), ``commands``
(COMMAND_LONG/INT), ``modes``, ``battery``, ``fence``, ``mission``
(the mission protocol), ``params`` (parameter table), ``telemetry`` (streamed
messages), ``link`` (sockets), ``sim`` (the clock and loop), ``testing`` (a
small ground-station client for tests and demos).
"""

from .autopilot import Autopilot
from .modes import MODES
from .params import Params
from .sim import DEFAULT_HOME, ArduPlaneSimulator, parse_home

__all__ = ["MODES", "Autopilot", "DEFAULT_HOME", "Params", "ArduPlaneSimulator", "parse_home"]
