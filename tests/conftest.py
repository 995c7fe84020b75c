"""Shared fixtures: run the installed `hkbproof` command as a user would."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest


@dataclass(frozen=True)
class CliResult:
    returncode: int
    stdout: str
    stderr: str

    def json(self) -> Any:
        return json.loads(self.stdout)


def _command() -> list[str]:
    """The `hkbproof` installed beside this interpreter (the venv under test), never one that
    happens to be first on PATH; else the module itself."""
    beside = Path(sys.executable).parent / "hkbproof"
    if beside.exists():
        return [str(beside)]
    return [sys.executable, "-m", "hkbproof.cli"]


@pytest.fixture
def run_cli():
    """run_cli("simulate", "paper-6", "--format", "json") -> CliResult (never raises)."""

    def run(*args: str, timeout: float = 600) -> CliResult:
        proc = subprocess.run([*_command(), *args], capture_output=True, text=True, timeout=timeout)
        return CliResult(proc.returncode, proc.stdout, proc.stderr)

    return run


def assert_one_line_error(res: CliResult, *fragments: str) -> None:
    """Exit 2, exactly one line on stderr, no traceback, and the line names the fault."""
    assert res.returncode == 2, (res.returncode, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert "Traceback" not in res.stderr
    for frag in fragments:
        assert frag in lines[0], (frag, lines[0])
