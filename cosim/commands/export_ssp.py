"""``zpm export-ssp``: write the ZPM system of a scenario as an SSP archive with the FMUs."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cosim.cli import STRATEGIES, fmu_argument, seconds
from cosim.step_check import DEFAULT_STEP

NAME = "export-ssp"
HELP = "write a scenario's four-FMU system as an .ssp archive (SSD + FMUs) for other tools"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", nargs="?", default="4.1",
                   help="scenario name or .toml file (its [components] are exported too)")
    fmu_argument(p)
    p.add_argument("--strategy", default="rtac", choices=STRATEGIES,
                   help="guidance strategy of the exported system")
    p.add_argument("--step", type=seconds, default=DEFAULT_STEP,
                   help="communication step [s], checked as in 'zpm run'")
    p.add_argument("--out", type=Path, default=None, help="output .ssp (default zpm_<scenario>"
                                                        "_<strategy>.ssp)")


def run(args: argparse.Namespace) -> int:
    from cosim.components import merge_swaps, require_swaps
    from cosim.run import ensure_fmus, fmu_nominal
    from cosim.scenario import load_scenario
    from cosim.step_check import check_step
    from cosim.zpm_system import COMPONENT_FMUS, export_zpm_ssp, zpm_system

    sc = load_scenario(args.scenario)
    step = args.step
    m = sc.mission
    warning = check_step(step, m.tf - m.t0, m.gains.omega_n, m.gains.zeta)
    if warning:
        print(f"WARNING {warning}", file=sys.stderr)
    out = args.out or Path(f"zpm_{sc.name}_{args.strategy}.ssp")
    if out.is_dir():
        raise ValueError(f"--out: {out} is a folder; give the .ssp file to write")
    fmu_dir = ensure_fmus()
    # the scenario's nominal (carried in the archive), else the one the guidance FMU carries
    nominal = sc.nominal() if sc.nominal_file is not None else \
        fmu_nominal(fmu_dir / f"{COMPONENT_FMUS['guidance']}.fmu")
    case = sc.case(args.strategy)
    swaps = merge_swaps(sc.components, args.fmu)
    if swaps:  # every problem listed before anything is written
        require_swaps(swaps, fmu_dir, lambda: zpm_system(case, nominal, fmu_dir, step,
                                                         components=swaps))
    path = export_zpm_ssp(case, nominal, fmu_dir, out, step_size=step, components=swaps)
    print(f"wrote {path}")
    return 0
