"""The exceptions the command line turns into exit statuses, and the checks that raise them.

`InputError` is bad input (exit 2, one line on stderr); `SimulationDiverged` is an analysis
that ran and found the states blowing up, `WorkBudgetExceeded` one that would not finish in
reasonable time (both exit 1 with one line, never returned as numbers).

Every number a user gives passes `finite_number`, and every unknown key `unknown_key`, so
that messages read the same everywhere.  A solver's warnings ("Solution may be inaccurate")
are caught where it is called (`solver_warnings`) and become notes of the command's result
(`collect_notes`), never lines on stderr.
"""

from __future__ import annotations

import contextlib
import contextvars
import difflib
import math
import warnings
from collections.abc import Iterable, Iterator
from typing import Any

# Model inputs (parameters, weights, strengths, states, bounds) beyond this modulus are
# rejected: states are declared diverged at DIVERGENCE_BOUND, and larger inputs overflow the
# certificates' arithmetic (omega^2, M-bar ~ alpha p^3) long before they mean anything.
MAX_MAGNITUDE = 1e6
# |x| beyond this in a simulation is a divergence (the one bound every integrator uses).
DIVERGENCE_BOUND = 1e6


class InputError(ValueError):
    """Invalid user input: the message names the field, node or value at fault."""


class SimulationDiverged(RuntimeError):
    """The integration left every reasonable bound (non-finite or huge states)."""

    def __init__(self, t: float, bound: float, *, norm: float | None = None, node: str | None = None,
                 how: str | None = None) -> None:
        where = "" if norm is None else f": |x| = {norm:.3g}" + ("" if node is None else f" (node {node})")
        super().__init__(f"simulation diverged at t = {t:.4g} s{where}; " + (how or f"|x| exceeded {bound:.3g}"))
        self.t = t
        self.bound = bound


class BoundsNotProven(RuntimeError):
    """Proven trajectory bounds were asked for (`--bounds proven`) and none could be proven;
    the message gives the reason of every method tried."""


class WorkBudgetExceeded(RuntimeError):
    """An integration needed far more steps than the model's time scales justify (stiff or
    extreme inputs); the message says how far it got."""


def finite_number(value: Any, where: str, *, positive: bool = False, nonneg: bool = False,
                  limit: float | None = MAX_MAGNITUDE) -> float:
    """A user-given number: an int or float (not a bool), finite, |value| <= limit, and
    positive / non-negative when asked; InputError naming `where` otherwise."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{where}: expected a number, got {_show(value)}")
    try:
        v = float(value)
    except OverflowError:
        raise InputError(f"{where}: {str(value)[:12]}... is too large for a float") from None
    if not math.isfinite(v):
        raise InputError(f"{where}: expected a finite number, got {value!r}")
    if limit is not None and abs(v) > limit:
        raise InputError(f"{where}: |{v:g}| exceeds {limit:g}, the largest magnitude hkbproof accepts")
    if positive and v <= 0:
        raise InputError(f"{where}: must be positive, got {v:g}")
    if nonneg and v < 0:
        raise InputError(f"{where}: must be non-negative, got {v:g}")
    return v


def unknown_key(what: str, key: Any, allowed: Iterable[str], where: str = "", of: str = "") -> InputError:
    """The error for an unknown key, with the closest valid name when there is one:
    "graph.json: edge 1-2: unknown edge key 'wieght' (did you mean 'weight'?)"."""
    options = sorted(allowed)
    close = difflib.get_close_matches(str(key), options, n=1, cutoff=0.6)
    hint = f" (did you mean {close[0]!r}?)" if close else f" (expected one of {', '.join(options)})"
    owner = f" of {of}" if of else ""
    return InputError(f"{where + ': ' if where else ''}unknown {what} {_show(key)}{owner}{hint}")


def _show(value: Any) -> str:
    """repr(value), cut to one short line (hostile input can be huge)."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


_NOTES: contextvars.ContextVar[list[str] | None] = contextvars.ContextVar("hkbproof_notes", default=None)


@contextlib.contextmanager
def solver_warnings(solver: str) -> Iterator[None]:
    """Run a solver call with its warnings caught; each becomes a note of the running command
    (`collect_notes`; dropped outside one).  The caller's status check and the independent
    re-check decide what the solution is worth, not the warning."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        yield
    sink = _NOTES.get()
    if sink is not None:
        sink.extend(f"{solver}: {w.message}" for w in caught)


@contextlib.contextmanager
def collect_notes() -> Iterator[list[str]]:
    """The solver notes made while the block runs (`solver_warnings`), in order."""
    token = _NOTES.set([])
    try:
        notes = _NOTES.get()
        assert notes is not None
        yield notes
    finally:
        _NOTES.reset(token)


def current_notes() -> list[str]:
    """The running command's solver notes so far, each once with how often it came."""
    seen: dict[str, int] = {}
    for note in _NOTES.get() or []:
        seen[note] = seen.get(note, 0) + 1
    return [n if k == 1 else f"{n} (x{k})" for n, k in seen.items()]
