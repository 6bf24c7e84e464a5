"""iterplan inside MAVProxy, as the paper deployed its hybrid layer (section V-A).

    module load iterplan
    iterplan start tasks/fire_patrol.yaml [RUNDIR] [--force] [--allow-hooks]
    iterplan pause | resume | status
    iterplan adapt NEW_TASK.yaml [--allow-hooks]   (switch the flying mission, docs/adapt.md)

The first ``start`` adds one MAVProxy output on a free loopback port; every
flight runs the same runtime as ``iterplan fly`` on a thread of its own,
connected to that output: MAVProxy forwards the aircraft's messages to it and
its commands to the aircraft, exactly as for any ground station attached to
MAVProxy. So the module never blocks MAVProxy's loop: the only work done in
MAVProxy's thread is parsing a command and setting a flag.

Any number of flights may follow one another in a session, after landings,
aborts and pauses: each ``start`` begins from a clean status, the runtime
resets what the previous flight left on the aircraft (the mission's current
item, the fence, the speed), and each flight ends with a status line of its
own. ``module unload`` pauses a flight in progress (the aircraft circles),
stops the runtime's thread and removes the output.
"""

from __future__ import annotations

import socket
import threading
from pathlib import Path

from MAVProxy.modules.lib import mp_module

USAGE = ("usage: iterplan <start TASK.yaml|DIR [RUNDIR] [--force] [--allow-hooks] | pause | resume | status "
         "| adapt NEW_TASK.yaml>")


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nothing listens on now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class IterplanModule(mp_module.MPModule):
    """The ``iterplan`` command inside MAVProxy."""

    def __init__(self, mpstate):
        super().__init__(mpstate, "iterplan", "iterator-based mission plans (iterplan)", public=True)
        self.add_command("iterplan", self.cmd_iterplan, "iterplan mission runtime",
                         ["<start|pause|resume|status|adapt>", "start (FILENAME)", "adapt (FILENAME)"])
        self.thread: threading.Thread | None = None
        self.vehicle = None
        self.interp = None
        self.state = "idle"
        self.rundir: Path | None = None
        self.port: int | None = None   # the one output of this module, for every flight
        self.flights = 0

    # ---- commands (MAVProxy's thread: parse and set flags, nothing slow) ----

    def cmd_iterplan(self, args) -> None:
        """Dispatch ``iterplan SUBCOMMAND``."""
        if not args:
            print(USAGE)
            return
        verb, rest = args[0], args[1:]
        if verb == "start":
            self.start(rest)
        elif verb in ("pause", "resume"):
            if self.vehicle is None or self.state != "flying":
                print(f"iterplan: nothing to {verb} ({self.state})")
                return
            (self.vehicle.request_pause if verb == "pause" else self.vehicle.request_resume)()
            print(f"iterplan: {verb} requested")
        elif verb == "status":
            print(self.status_line())
        elif verb == "adapt":
            self.adapt(rest)
        else:
            print(USAGE)

    def start(self, args) -> None:
        """``iterplan start TASK [RUNDIR] [--force] [--allow-hooks]``: compile, synthesise, check and fly on a thread."""
        if self.thread is not None and self.thread.is_alive():
            print(f"iterplan: a mission is already {self.state}")
            return
        force, allow_hooks = "--force" in args, "--allow-hooks" in args
        args = [a for a in args if a not in ("--force", "--allow-hooks")]
        if not args:
            print(USAGE)
            return
        target = Path(args[0]).expanduser()
        self.rundir = Path(args[1]) if len(args) > 1 else Path("runs") / (target.stem if target.is_file()
                                                                           else target.name)
        if self.port is None:
            self.port = free_udp_port()
            # MAVProxy sends every message of the aircraft to this output and relays ours back.
            self.mpstate.functions.process_stdin(f"output add 127.0.0.1:{self.port}")
        self.vehicle, self.interp = None, None   # the status speaks of this flight only
        self.flights += 1
        self.state = "preparing"
        self.thread = threading.Thread(target=self._run, args=(target, force, allow_hooks), name="iterplan", daemon=True)
        self.thread.start()

    def _warn_heartbeat(self, vehicle) -> None:
        """MAVProxy's heartbeat is the ground station's: too rare for a fast SITL, the GCS failsafe trips."""
        from runtime.mavlink.link import heartbeat_advice

        speedup = vehicle.read_param("SIM_SPEEDUP")   # only a SITL has it
        advice = heartbeat_advice(float(self.mpstate.settings.heartbeat), float(speedup or 1.0))
        if advice is not None:
            self._say(f"warning: {advice}")

    def adapt(self, args) -> None:
        """``iterplan adapt NEW_TASK.yaml``: as ``iterplan adapt RUNDIR NEW_TASK.yaml`` on the
        mission flying; compiling and synthesising run on a thread of their own."""
        allow_hooks = "--allow-hooks" in args
        args = [a for a in args if a != "--allow-hooks"]
        if len(args) != 1:
            print(USAGE)
            return
        if self.rundir is None or self.thread is None or not self.thread.is_alive():
            print(f"iterplan: no mission to adapt ({self.state})")
            return
        threading.Thread(target=self._adapt, args=(Path(args[0]).expanduser(), allow_hooks),
                         name="iterplan-adapt", daemon=True).start()

    def _adapt(self, task: Path, allow_hooks: bool = False) -> None:
        from iterplan.adaptation import request
        from runtime.errors import IterplanError

        try:
            doc = request(self.rundir, task, allow_hooks=allow_hooks)
        except IterplanError as err:
            self._say(f"adapt refused (exit {err.exit_code}): {err}; the mission goes on untouched")
            return
        self._say(f"adapt: {doc['from_plan']} -> {doc['plan']} requested ({doc['when']}, "
                  f"{doc['timings']['adapt_total'] * 1000:.0f} ms); switching at the next such point")

    def status_line(self) -> str:
        """One line: what the runtime is doing."""
        text = f"iterplan: {self.state}" + (f" (flight {self.flights})" if self.flights else "")
        if self.vehicle is not None and self.interp is not None:
            v, it = self.vehicle, self.interp
            text += (f", mode {v.mode_name}, controller state {it.monitor.state}, "
                     f"locations {it.layer.iterator.done_count}/{it.layer.locations.n}, "
                     f"photos {len(it.layer.stats.photos)}")
            if v.paused:
                text += f", paused ({v.paused})"
        if self.rundir is not None:
            text += f", run directory {self.rundir}"
        return text

    # ---- the mission (its own thread) ----

    def _say(self, text: str) -> None:
        print(f"iterplan: {text}")

    def _run(self, target: Path, force: bool, allow_hooks: bool = False) -> None:
        from iterplan.loader import PrepareError, load_mission
        from runtime.flight import SetupFailed, fly_plan
        from runtime.mavlink import MavlinkConfig, MavlinkVehicle, VehicleSetupError

        try:
            # the same loader as `iterplan fly`: the controller checked against its spec, hooks only if allowed
            plan, controller, notes = load_mission(target, self.rundir, allow_hooks=allow_hooks)
            for n in notes:
                self._say(n)
            # A component id of our own: MAVProxy itself is the ground station (255/230).
            self.vehicle = MavlinkVehicle(f"udpin:127.0.0.1:{self.port}", plan, rundir=self.rundir,
                                          config=MavlinkConfig(source_system=255, source_component=191),
                                          status=self._say)
            self.vehicle.connect()
            self._warn_heartbeat(self.vehicle)
            self.state = "flying"

            def progress(interp):
                self.interp = interp

            flight = fly_plan(plan, controller, self.vehicle, self.rundir, force=force, progress=progress,
                              status=self._say)
            s = flight.result.summary
            self.state = f"{flight.result.outcome.reason} ({flight.landing})"
            self._say(f"{s['task']}: {flight.result.outcome.reason} after {s['mission_time'] / 60:.1f} min, "
                      f"{s['photos']} photos; outputs in {self.rundir}")
            print(self.status_line())
        except (PrepareError, SetupFailed, VehicleSetupError) as err:
            self.state = "not started"
            self._say(f"cannot fly: {err}")
        except Exception as err:  # the module must report, never take MAVProxy down
            self.state = "failed"
            self._say(f"stopped: {type(err).__name__}: {err}")
        finally:
            if self.vehicle is not None:
                self.vehicle.close()

    def unload(self) -> None:
        """MAVProxy unloads the module: leave the aircraft circling, not following a stale plan;
        stop the runtime's thread and remove the output."""
        vehicle, thread = self.vehicle, self.thread
        if vehicle is not None and self.state == "flying":
            vehicle.request_pause()
        if thread is not None and thread.is_alive():
            if vehicle is not None:
                vehicle.request_stop()
            thread.join(10.0)
        if self.port is not None:
            self.mpstate.functions.process_stdin(f"output remove 127.0.0.1:{self.port}")
            self.port = None
