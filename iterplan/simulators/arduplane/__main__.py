"""``python -m iterplan.simulators.arduplane``: the same as ``iterplan sim-vehicle``."""

from iterplan.commands.sim_vehicle import sim_vehicle

sim_vehicle(prog_name="iterplan sim-vehicle")
