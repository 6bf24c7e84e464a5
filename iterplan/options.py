"""Command-line value types that refuse what the runtime cannot use (NaN, inf, zero, negatives).

Click's ``FloatRange`` lets NaN through (every comparison with NaN is false), so
``--speedup nan`` or ``--cpu-scale inf`` would reach the simulator's clock.
"""

from __future__ import annotations

import math

import click


class FiniteFloat(click.ParamType):
    """A finite number in [low, high] (``low`` excluded when ``open_low``)."""

    name = "number"

    def __init__(self, low: float, high: float, open_low: bool = False):
        self.low, self.high, self.open_low = low, high, open_low

    def convert(self, value, param, ctx):
        """The number, or a usage error saying what was expected (exit code 2)."""
        try:
            x = float(value)
        except (TypeError, ValueError):
            self.fail(f"expected a number, got {value!r}", param, ctx)
        below = x <= self.low if self.open_low else x < self.low
        if not math.isfinite(x) or below or x > self.high:
            rel = ">" if self.open_low else ">="
            self.fail(f"expected a finite number {rel} {self.low:g} and <= {self.high:g}, got {value!r}", param, ctx)
        return x


POSITIVE_SPEEDUP = FiniteFloat(0.0, 1000.0, open_low=True)
CPU_SCALE = FiniteFloat(0.0, 1e6)
