"""The `hkbproof` command line: a thin shell that parses arguments, calls one core function
and hands its result to a renderer.  One module per subcommand, each with `register`.

Exit status: 0 when the analysis ran (whatever its verdict); 1 when a simulation diverged, a
work budget was exceeded, --bounds proven (--zmax proven) found no proof, or
--require-certificate found nothing certified; 2 for invalid input or usage.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import sys
from typing import NoReturn

from hkbproof import progress
from hkbproof.errors import BoundsNotProven, InputError, SimulationDiverged, WorkBudgetExceeded, collect_notes
from hkbproof.io import check_writable_dir

# subcommand modules, in the order `hkbproof --help` lists them
_COMMANDS = ("simulate", "metrics", "fit", "contraction", "quad", "bounds", "thresholds", "dyad", "sweep",
             "reproduce")


DESCRIPTION = """\
Prove, falsify and measure synchronization in heterogeneous networks of HKB oscillators
(Alderisio, Bardy & di Bernardo).  NETWORK is a graph.json or a preset: paper-6 (Table 3,
the complete graph) or paper-5 (Table 6, the weighted graph of the numerical validation)."""
EPILOG = """\
Every certificate has a status: proven (every hypothesis proven), conditional (on hypotheses
you stated, none contradicted by the tool's own runs), estimate (a hypothesis was read off a
simulation) or none.  Every analysis command takes --format md|json|tex and --out DIR
(reproduce: --format md|json, --out DIR).  Work longer than 2 s prints progress on stderr;
--quiet turns it off.
Exit status: 0 when the analysis ran (whatever its verdict); 1 when a simulation diverged, a
work budget was exceeded, --bounds proven (--zmax proven) found no proof, or
--require-certificate found no proven or conditional result; 2 for invalid input or usage
(one line on stderr naming the field).
Examples:
  hkbproof simulate paper-6 --coupling hkb          the paper's HKB run (a = b = -1, c = 0.15)
  hkbproof quad paper-5 --c 1.45 --bounds 2.6,0.96  the paper's corollary, re-checked
  hkbproof contraction --N 6 --params paper-6       Theorem 1, and what contracts rigorously
  hkbproof bounds paper-6 --c 0.15                  a proven box that no trajectory leaves
  hkbproof thresholds paper-5 --coupling psc        observed, linear, phase and proven side by side
  hkbproof reproduce --quick                        every table and figure of the paper"""


class _Parser(argparse.ArgumentParser):
    """argparse, but usage errors are one line on stderr and exit 2."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="hkbproof", description=DESCRIPTION, epilog=EPILOG,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    from hkbproof import __version__

    parser.add_argument("--version", action="version", version=f"hkbproof {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in _COMMANDS:
        importlib.import_module(f".{name}", __name__).register(sub)
    for command in sub.choices.values():
        command.add_argument("--quiet", action="store_true",
                             help=f"no progress lines on stderr (shown after {progress.QUIET_FOR:g} s of work)")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if getattr(args, "out", None) is not None:  # fail before the work, not after it
            check_writable_dir(args.out)
        shown = contextlib.nullcontext() if args.quiet else progress.reporting(f"hkbproof {args.command}")
        with collect_notes(), shown:  # solver warnings become notes of the result (`cli.common.emit`)
            return int(args.run(args))
    except InputError as exc:
        from hkbproof.cli.common import in_cli_words

        sys.stderr.write(f"hkbproof {args.command}: error: {in_cli_words(str(exc))}\n")
        return 2
    except (SimulationDiverged, WorkBudgetExceeded, BoundsNotProven) as exc:
        sys.stderr.write(f"hkbproof {args.command}: {exc}\n")
        return 1
    except BrokenPipeError:
        return 0
    except KeyboardInterrupt:
        # every file is written atomically (`io.write_atomic`), so nothing is left half-written
        sys.stderr.write(f"hkbproof {args.command}: interrupted; nothing was written half-way\n")
        return 130


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
