"""``zpm build-c``: an alias of ``zpm build --backend c`` (the C FMUs generated from the
zpm_models kernels, :mod:`cosim.cgen`)."""

from __future__ import annotations

import argparse

NAME = "build-c"
HELP = "alias of `zpm build --backend c`: the C FMUs generated from the kernels (gcc)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from cosim.commands.build import target_arguments

    target_arguments(p, "FMU folder names under fmus/ (default: all with a C backend)")
    p.epilog = "Example: zpm build-c zpm_environment --dest /tmp/fmus"


def run(args: argparse.Namespace) -> int:
    from cosim.commands.build import run_c

    return run_c(args)
