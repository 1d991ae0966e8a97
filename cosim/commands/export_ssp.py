"""``zpm export-ssp``: write the ZPM system of a scenario as an SSP archive with the FMUs."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "export-ssp"
HELP = "write a scenario's four-FMU system as an .ssp archive (SSD + FMUs) for other tools"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", nargs="?", default="4.1", help="scenario name (default 4.1)")
    p.add_argument("--strategy", default="rtac", choices=["traditional", "ltac", "rtac"])
    p.add_argument("--step", type=float, default=None, help="communication step [s]")
    p.add_argument("--out", type=Path, default=None, help="output .ssp (default zpm_<scenario>"
                                                        "_<strategy>.ssp)")


def run(args: argparse.Namespace) -> int:
    from cosim.run import DEFAULT_STEP, ensure_fmus, fmu_nominal
    from cosim.scenario import load_scenario
    from cosim.zpm_system import COMPONENT_FMUS, export_zpm_ssp

    sc = load_scenario(args.scenario)
    out = args.out or Path(f"zpm_{sc.name}_{args.strategy}.ssp")
    fmu_dir = ensure_fmus()
    nominal = fmu_nominal(fmu_dir / f"{COMPONENT_FMUS['guidance']}.fmu")  # the one it carries
    path = export_zpm_ssp(sc.case(args.strategy), nominal, fmu_dir, out,
                          step_size=args.step or DEFAULT_STEP)
    print(f"wrote {path}")
    return 0
