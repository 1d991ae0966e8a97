"""The ``zpm`` command line: one entry point, one module per subcommand.

Each module in ``cosim.commands`` defines ``NAME``, ``HELP``, ``add_arguments(parser)`` and
``run(args) -> int``; the exit code is the number of problems (0 = success).
"""

from __future__ import annotations

import argparse
import importlib
import math
import sys

# Subcommand modules under cosim.commands, in the order the help lists them.
COMMANDS = [
    "mission",
    "plan",
    "nominals",
    "truth",
    "run",
    "export_ssp",
    "build",
    "env",
    "build_c",
    "mc",
    "report",
]


def seconds(text: str) -> float:
    """argparse type of a duration option: a positive finite number of seconds.

    argparse names the option in its error (``argument --step: ...``), exit code 2.
    """
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive finite number of seconds, got "
                                         f"{text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="zpm",
        description="Robust tracking guidance for the Zero Propellant Maneuver, "
        "as FMI co-simulation components.",
        epilog="Examples:\n  zpm mission            # print and check the Section 4 mission\n",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        mod = importlib.import_module(f"cosim.commands.{name}")
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args._run(args))
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except ValueError as exc:  # validation errors name the field and range
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a path the command could not use: one line, not a traceback
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
