"""MAVProxy's entry point for iterplan: ``module load iterplan``.

MAVProxy imports ``MAVProxy.modules.mavproxy_NAME`` or, failing that, a module
named NAME, and calls its ``init(mpstate)``. This package exists for that
alone; the module itself is ``runtime.mavproxy_module``.
"""


def init(mpstate):
    """Create the iterplan MAVProxy module."""
    from runtime.mavproxy_module import IterplanModule

    return IterplanModule(mpstate)
