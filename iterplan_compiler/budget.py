"""The state budget: how far an explicit product or game may grow before synthesis stops and says so.

The builtin engine is explicit-state: a spec whose composition explodes would
otherwise grow memory without bound (about 100 MB/s) and never answer. Every
product (``fsp.lts_ops.compose``) and every game (``synthesis.game``) counts
its states as it explores them and stops past the budget with an
``InputError`` (exit code 2) that gives the size reached and how to raise it.

The default, 3 000 000 states, is a game of some 5 GB in this engine (1.44 M
states took 2.45 GB): room for every shipped task and MTSA corpus spec, well
inside the 24 GB of the machines iterplan is built on. ``iterplan synth
--max-states N`` or ``ITERPLAN_MAX_STATES=N`` changes it.
"""

from __future__ import annotations

import os
from contextlib import contextmanager

from runtime.errors import InputError

DEFAULT_MAX_STATES = 3_000_000
_override: list[int] = []


class StateBudgetExceeded(InputError):
    """A product or a game grew past the state budget (exit code 2)."""


def limit() -> int:
    """The budget in force: the innermost ``max_states``, else ITERPLAN_MAX_STATES, else the default."""
    if _override:
        return _override[-1]
    text = os.environ.get("ITERPLAN_MAX_STATES")
    if text:
        try:
            value = int(text)
        except ValueError:
            raise InputError(f"ITERPLAN_MAX_STATES={text!r}: expected a whole number of states") from None
        if value < 1:
            raise InputError(f"ITERPLAN_MAX_STATES={text!r}: expected at least 1")
        return value
    return DEFAULT_MAX_STATES


@contextmanager
def max_states(n: int | None):
    """Run the body with a budget of ``n`` states (``None``: leave the budget as it is)."""
    if n is None:
        yield
        return
    _override.append(int(n))
    try:
        yield
    finally:
        _override.pop()


def exceeded(what: str, reached: int, budget: int) -> StateBudgetExceeded:
    """The error for ``what`` having reached ``reached`` states against ``budget``."""
    return StateBudgetExceeded(
        f"{what} grew past {reached:,} states, the state budget of {budget:,}: the spec is too large "
        "for the explicit engine as it stands (raise the budget with --max-states N or "
        "ITERPLAN_MAX_STATES=N if the machine has the memory, about 1.7 kB a game state)")
