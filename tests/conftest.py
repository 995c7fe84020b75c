"""Shared fixtures: run the `hkbproof` command line in this process (`run_cli`, fast), or the
installed console script in a subprocess as a user would (`run_installed`, for the few tests
that check the script itself: its exit codes and what reaches stderr end to end)."""

from __future__ import annotations

import contextlib
import io
import json
import re
import subprocess
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from hkbproof import cli

PROGRESS_LINE = re.compile(r"^hkbproof [a-z]+: \[ *[0-9.]+ s\] ")


@dataclass(frozen=True)
class CliResult:
    returncode: int
    stdout: str
    stderr: str

    def json(self) -> Any:
        return json.loads(self.stdout)

    @property
    def messages(self) -> list[str]:
        """The lines on stderr that are not progress (`hkbproof.progress`: `hkbproof CMD: [  3.5 s] ...`)."""
        return [line for line in self.stderr.strip().splitlines() if not PROGRESS_LINE.match(line)]


def _command() -> list[str]:
    """The `hkbproof` installed beside this interpreter (the venv under test), never one that
    happens to be first on PATH; else the module itself."""
    beside = Path(sys.executable).parent / "hkbproof"
    if beside.exists():
        return [str(beside)]
    return [sys.executable, "-m", "hkbproof.cli"]


def cli_in_process(*args: str) -> CliResult:
    """`hkbproof ARGS` through `cli.main` in this process: stdout and stderr captured, argparse's
    exit taken as the exit status, and warnings written to stderr as the interpreter would (the
    suite's filterwarnings = error would otherwise turn them into exceptions here)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), \
            warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")
        try:
            code = cli.main(list(args))
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 0 if exc.code is None else 1
    for w in caught:
        err.write(warnings.formatwarning(w.message, w.category, w.filename, w.lineno))
    return CliResult(int(code), out.getvalue(), err.getvalue())


@pytest.fixture
def run_cli():
    """run_cli("simulate", "paper-6", "--format", "json") -> CliResult, in this process."""

    def run(*args: str, timeout: float = 600) -> CliResult:
        del timeout  # in process: the test's own timeout applies
        return cli_in_process(*args)

    return run


@pytest.fixture
def run_installed():
    """The installed console script in a subprocess -> CliResult (never raises)."""

    def run(*args: str, timeout: float = 600) -> CliResult:
        proc = subprocess.run([*_command(), *args], capture_output=True, text=True, timeout=timeout)
        return CliResult(proc.returncode, proc.stdout, proc.stderr)

    return run


def assert_one_line_error(res: CliResult, *fragments: str) -> None:
    """Exit 2, exactly one line on stderr, no traceback, and the line names the fault."""
    assert res.returncode == 2, (res.returncode, res.stderr)
    lines = res.messages
    assert len(lines) == 1, res.stderr
    assert "Traceback" not in res.stderr
    for frag in fragments:
        assert frag in lines[0], (frag, lines[0])
