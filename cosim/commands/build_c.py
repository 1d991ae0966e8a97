"""``zpm build-c``: build the FMUs of ``fmus/`` written in C (folders with ``c_fmu.toml``)."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "build-c"
HELP = ("build the C FMUs of fmus/ (c_fmu.toml) with gcc against the FMI 2.0 headers into "
        "build/fmus (validated with fmpy)")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("names", nargs="*", metavar="FMU",
                   help="C FMU folder names under fmus/ (default: all)")
    p.add_argument("--dest", default=None,
                   help="output folder (default: build/fmus in the repository)")
    p.add_argument("--no-validate", action="store_true", help="skip fmpy validate")
    p.add_argument("--update-model-description", action="store_true",
                   help="first build each interface_of reference FMU with PythonFMU and "
                        "rewrite the folder's modelDescription.xml from it")
    p.epilog = "Example: zpm build-c zpm_environment_c --update-model-description"


def run(args: argparse.Namespace) -> int:
    import tempfile

    from cosim.c_fmu import DEFAULT_DEST, CFmuError, build_c_fmu, discover_c
    from cosim.c_fmu import update_model_description as update
    from cosim.fmu_build import BuildError, build_all

    specs = discover_c()
    if args.names:
        unknown = set(args.names) - {s.folder.name for s in specs}
        if unknown:
            print(f"error: unknown C FMU(s) {sorted(unknown)}; available: "
                  f"{[s.folder.name for s in specs]}")
            return 1
        specs = [s for s in specs if s.folder.name in args.names]
    dest = Path(args.dest) if args.dest else DEFAULT_DEST
    problems = 0
    for spec in specs:
        try:
            if args.update_model_description and spec.interface_of:
                with tempfile.TemporaryDirectory() as tmp:
                    ref = build_all(dest=Path(tmp), names=[spec.interface_of])[spec.interface_of]
                    print(f"{spec.folder.name}: wrote {update(spec, ref)} from {ref.name}")
            path = build_c_fmu(spec.folder, dest, validate=not args.no_validate)
        except (CFmuError, BuildError) as exc:
            print(f"error: {exc}")
            problems += 1
            continue
        print(f"{spec.folder.name}: {path}" +
              ("" if args.no_validate else " (fmpy validate: no problems)"))
    return problems
