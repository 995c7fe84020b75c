"""The two exceptions the command line turns into exit statuses.

`InputError` is bad input (exit 2, one line on stderr); `SimulationDiverged` is an
analysis that ran and found the states blowing up (reported, never returned as numbers).
"""

from __future__ import annotations


class InputError(ValueError):
    """Invalid user input: the message names the field, node or value at fault."""


class SimulationDiverged(RuntimeError):
    """The integration left every reasonable bound (non-finite or huge states)."""

    def __init__(self, t: float, bound: float) -> None:
        super().__init__(f"simulation diverged at t = {t:.4g} s (|x| exceeded {bound:.3g})")
        self.t = t
        self.bound = bound
