"""Builtin GR(1) synthesis engine that reproduces MTSA's verdicts and controllers.

Public API: ``solve``, ``check_compatibility``, ``solve_composite``, ``SynthesisResult``,
``SynthesisError``, ``minimise``, ``trace_equivalent``, ``check_controller``.
"""

from .api import SynthesisResult, check_compatibility, solve, solve_composite
from .check import CheckReport, check_controller
from .errors import SynthesisError
from .minimise import minimise, trace_equivalent

__all__ = [
    "CheckReport",
    "SynthesisError",
    "SynthesisResult",
    "check_compatibility",
    "check_controller",
    "minimise",
    "solve",
    "solve_composite",
    "trace_equivalent",
]
