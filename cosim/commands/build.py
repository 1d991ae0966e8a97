"""``zpm build``: build the FMUs of ``fmus/`` with PythonFMU and check them with fmpy."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "build"
HELP = "build the FMUs of fmus/ into build/fmus (validated with fmpy)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("names", nargs="*", metavar="FMU",
                   help="FMU folder names under fmus/ (default: all)")
    p.add_argument("--dest", default=None,
                   help="output folder (default: build/fmus in the repository)")
    p.add_argument("--no-validate", action="store_true",
                   help="skip fmpy validate and the module-name check")
    p.add_argument("--list", action="store_true", help="list the FMU folders and exit")
    p.add_argument("--write-references", action="store_true",
                   help="after building, simulate each FMU alone over its default experiment "
                        "and write fmus/<name>/<model>_ref.csv")


def run(args: argparse.Namespace) -> int:
    from cosim.fmu_build import (
        DEFAULT_DEST,
        FMUS_DIR,
        BuildError,
        build_all,
        discover,
        write_reference,
    )

    if args.list:
        for s in discover():
            print(f"{s.folder.name}: script {s.script}, models {list(s.models)}, "
                  f"data {list(s.data)}")
        return 0
    dest = Path(args.dest) if args.dest else DEFAULT_DEST
    try:
        built = build_all(dest=dest, names=args.names or None, validate=not args.no_validate)
    except BuildError as exc:
        print(f"error: {exc}")
        return 1
    for name, path in built.items():
        print(f"{name}: {path}" + ("" if args.no_validate else " (fmpy validate: no problems)"))
        if args.write_references:
            ref = write_reference(path, FMUS_DIR / name / f"{path.stem}_ref.csv")
            print(f"  wrote {ref}")
    return 0
