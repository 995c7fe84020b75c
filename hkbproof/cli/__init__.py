"""The `hkbproof` command line: a thin shell that parses arguments, calls one core function
and hands its result to a renderer.  One module per subcommand, each with `register`.

Exit status: 0 when the analysis ran (whatever its verdict), 1 when a simulation diverged or
--require-certificate found nothing certified, 2 for invalid input or usage.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import NoReturn

from ..errors import InputError, SimulationDiverged

# subcommand modules, in the order `hkbproof --help` lists them; a module that is not there
# yet is skipped so that the package stays usable while commands are added
_COMMANDS = ("simulate", "metrics", "contraction", "quad", "bounds", "sweep", "reproduce")


class _Parser(argparse.ArgumentParser):
    """argparse, but usage errors are one line on stderr and exit 2."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="hkbproof", description=__doc__.split("\n\n")[0] if __doc__ else None)
    from .. import __version__

    parser.add_argument("--version", action="version", version=f"hkbproof {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in _COMMANDS:
        try:
            module = importlib.import_module(f".{name}", __name__)
        except ModuleNotFoundError as exc:
            if exc.name == f"{__name__}.{name}":
                continue
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.run(args))
    except InputError as exc:
        sys.stderr.write(f"hkbproof {args.command}: error: {exc}\n")
        return 2
    except SimulationDiverged as exc:
        sys.stderr.write(f"hkbproof {args.command}: {exc}\n")
        return 1
    except BrokenPipeError:
        return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
