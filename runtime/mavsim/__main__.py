"""``python -m runtime.mavsim``: the same as ``iterplan sim-vehicle``."""

from .cli import sim_vehicle

sim_vehicle(prog_name="iterplan sim-vehicle")
