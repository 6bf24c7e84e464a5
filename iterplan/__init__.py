"""iterplan, the application: the command line, the mission loader, the
experiments, the simulators and the MAVProxy module.

MAVProxy imports ``MAVProxy.modules.mavproxy_NAME`` or, failing that, a module
named NAME, and calls its ``init(mpstate)``: ``module load iterplan`` lands
here, and the module itself is ``iterplan.mavproxy``.
"""


def init(mpstate):
    """Create the iterplan MAVProxy module."""
    from iterplan.mavproxy import IterplanModule

    return IterplanModule(mpstate)
