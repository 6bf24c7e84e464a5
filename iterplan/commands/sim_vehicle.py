"""``iterplan sim-vehicle``: run the built-in ArduPlane simulator on a MAVLink endpoint."""

from __future__ import annotations

import signal
import sys

import click

from iterplan.simulators.arduplane.params import CONFIGURED
from iterplan.simulators.arduplane.sim import DEFAULT_HOME, ArduPlaneSimulator, parse_home

_CONFIGURED_FLAGS = " ".join(f"--param {k}={v:g}" for k, v in CONFIGURED.items())


def _params(values) -> dict[str, float]:
    out = {}
    for text in values:
        name, sep, value = text.partition("=")
        if not sep:
            raise click.BadParameter(f"{text!r}: expected NAME=VALUE", param_hint="--param")
        try:
            out[name.strip().upper()] = float(value)
        except ValueError:
            raise click.BadParameter(f"{text!r}: value is not a number", param_hint="--param") from None
    return out


def _interrupt(signum, frame):
    raise KeyboardInterrupt


@click.command("sim-vehicle")
@click.option("--listen", default="udp:127.0.0.1:14550", show_default=True,
              help="udp:HOST:PORT / udpin: (GCS connects to us), udpout:HOST:PORT (we send to a GCS), "
                   "tcp:HOST:PORT / tcpin: (listen on TCP). Port 0 picks a free port.")
@click.option("--speedup", type=float, default=1.0, show_default=True,
              help="Vehicle time runs this many times faster than wall time.")
@click.option("--home", "home_text", default=",".join(str(v) for v in DEFAULT_HOME), show_default=True,
              metavar="LAT,LON,ALT,HDG", help="Home / runway: degrees, metres MSL, runway heading degrees.")
@click.option("--param", "param_values", multiple=True, metavar="NAME=VALUE",
              help="Override a parameter default (repeatable), e.g. --param CAM1_TYPE=1.")
@click.option("--configured", is_flag=True,
              help=f"Start set up for `iterplan fly` (its pre-flight passes), as `iterplan setup --write` "
                   f"leaves a stock plane: the same as {_CONFIGURED_FLAGS}.")
@click.option("--old-firmware", is_flag=True,
              help="Emulate ArduPlane < 4.5 (TRIM_ARSPD_CM, not AIRSPEED_CRUISE).")
@click.option("--refuse-arming", is_flag=True, help="Refuse every arming request (for testing a GCS).")
@click.option("--low-battery", is_flag=True, help="Start with the battery voltage forced low.")
@click.option("--gps-warmup", type=float, default=5.0, show_default=True,
              help="Vehicle seconds before the GPS has a 3D fix.")
def sim_vehicle(listen, speedup, home_text, param_values, configured, old_firmware, refuse_arming, low_battery,
                gps_warmup):
    """Simulate an ArduPlane fixed-wing over MAVLink (no ArduPilot needed).

    It starts with ArduPlane's stock parameters, as SITL does, which `iterplan fly`'s pre-flight
    refuses (FS_LONG_ACTN, FS_GCS_ENABL, BATT_FS_LOW_ACT, RTL_AUTOLAND): give --configured, or run
    `iterplan setup TASK --connect URL --write` against it first.
    """
    try:
        home = parse_home(home_text)
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="--home") from None
    if speedup <= 0:
        raise click.BadParameter("must be positive", param_hint="--speedup")
    try:
        params = {**(CONFIGURED if configured else {}), **_params(param_values)}
        sim = ArduPlaneSimulator(listen, speedup, home, params=params, legacy_firmware=old_firmware,
                         refuse_arming=refuse_arming, low_battery=low_battery, gps_warmup=gps_warmup)
    except (ValueError, KeyError) as exc:
        raise click.UsageError(str(exc.args[0] if exc.args else exc)) from None
    except OSError as exc:
        raise click.ClickException(f"cannot open {listen}: {exc}") from None
    click.echo(sim.describe())
    sys.stdout.flush()
    # a parent process stopping us with SIGTERM gets the same clean exit as Ctrl-C
    signal.signal(signal.SIGTERM, _interrupt)
    try:
        sim.run()
    except KeyboardInterrupt:
        pass
    finally:
        sim.stop()
    click.echo("iterplan sim-vehicle: stopped")
