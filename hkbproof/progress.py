"""Progress of long computations, on stderr: what is being done and how far.

Core functions call `step("what", k, n)` at their natural milestones (a simulation starts, a
bisection step, a cover's round, an iteration of a fixed point); nothing is printed unless a
command has opened `reporting` (the CLI does, unless `--quiet`).  A line appears only once
the command has run for `QUIET_FOR` seconds, so that quick answers stay silent, and then at
most one per `EVERY` seconds, except that a new kind of step is always shown.  Progress never
enters a result: it goes to stderr only.
"""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses
import sys
import time
from collections.abc import Iterator
from typing import TextIO

QUIET_FOR = 2.0  # seconds a command runs before its first progress line
EVERY = 1.0  # seconds between two lines about the same kind of step


@dataclasses.dataclass
class _Reporter:
    label: str
    stream: TextIO
    start: float
    last: float = -1e9
    last_what: str = ""

    def show(self, what: str, k: int | None, n: int | None, detail: str) -> None:
        now = time.monotonic()
        if now - self.start < QUIET_FOR or (what == self.last_what and now - self.last < EVERY):
            return
        far = "" if k is None else (f" {k}/{n}" if n is not None else f" {k}")
        more = f" ({detail})" if detail else ""
        self.stream.write(f"{self.label}: [{now - self.start:6.1f} s] {what}{far}{more}\n")
        self.stream.flush()
        self.last, self.last_what = now, what


_CURRENT: contextvars.ContextVar[_Reporter | None] = contextvars.ContextVar("hkbproof_progress", default=None)


@contextlib.contextmanager
def reporting(label: str, stream: TextIO | None = None) -> Iterator[None]:
    """Show the progress of the block's work on `stream` (default stderr), each line led by `label`."""
    token = _CURRENT.set(_Reporter(label=label, stream=stream or sys.stderr, start=time.monotonic()))
    try:
        yield
    finally:
        _CURRENT.reset(token)


def step(what: str, k: int | None = None, n: int | None = None, detail: str = "") -> None:
    """A milestone of the running computation: `what` it is doing, `k` of `n` done (both
    optional), and a `detail` that changes from step to step (not a new kind of step)."""
    reporter = _CURRENT.get()
    if reporter is not None:
        reporter.show(what, k, n, detail)
