"""``zpm plan``: plan the momentum-optimal nominal ZPM trajectory (Section 4).

Solves the optimal control problem with CasADi/IPOPT (see ``docs/planner.md``), writes the
nominal data file (default: the shipped ``src/zpm_models/data/nominal_v1.npz``) and, with
``--plot``, PNGs of the reference against the limits.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from zpm_models.planner import PlannerSettings

NAME = "plan"
PLAN_DEFAULTS = PlannerSettings()
MAX_WALL_TIME = 120.0  # [s] of each IPOPT solve
HELP = "plan the momentum-optimal nominal trajectory (CasADi/IPOPT) and write its data file"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--mission", metavar="FILE",
                   help="mission file (.json or .toml); default: the paper's (Section 4)")
    p.add_argument("--objective", choices=("integral", "min_peak"), default="min_peak",
                   help="minimum peak |h_c| (default) or integral of |h_c|^2")
    p.add_argument("--intervals", type=int, default=None,
                   help="collocation intervals between the end windows")
    p.add_argument("--degree", type=int, default=None, help="Radau collocation degree")
    p.add_argument("--control-weight", type=float, default=None, metavar="W",
                   help="weight of the control regularisation int |hdot/hdot_plan|^2 "
                   f"(default {PLAN_DEFAULTS.control_weight:g}; >= 0)")
    p.add_argument("--max-wall-time", type=float, default=MAX_WALL_TIME, metavar="SECONDS",
                   help="stop IPOPT after this wall time with an error (default "
                   f"{MAX_WALL_TIME:g} s; a normal plan takes seconds, an infeasible mission "
                   "can take IPOPT many minutes to prove)")
    p.add_argument("--output", "-o", metavar="PATH",
                   help="data file to write; default: the shipped nominal_v1.npz (only for the "
                   "default settings and the paper's mission)")
    p.add_argument("--no-write", action="store_true", help="plan and report, write nothing")
    p.add_argument("--plot", nargs="?", const=".", metavar="DIR",
                   help="write PNGs of sigma, omega, |h_c| and |h_c dot| to DIR (default .)")
    p.add_argument("--verbose", "-v", action="store_true", help="show IPOPT's iterations")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress display")


def run(args: argparse.Namespace) -> int:
    from zpm_models.mission import MissionData, paper_mission
    from zpm_models.planner import PlannerError, PlannerSettings, plan, write_nominal_file

    mission = MissionData.load(args.mission) if args.mission else paper_mission()
    changes: dict = {"objective": args.objective}
    if args.intervals is not None:
        changes["n_intervals"] = args.intervals
    if args.degree is not None:
        changes["degree"] = args.degree
    if args.control_weight is not None:
        changes["control_weight"] = args.control_weight
    if not args.max_wall_time > 0:
        raise ValueError(f"max_wall_time: --max-wall-time must be > 0 s, got "
                         f"{args.max_wall_time!r}")
    settings = PlannerSettings(**changes)
    shipped = args.output is None and not args.no_write
    if shipped and (settings != PlannerSettings()
                    or mission.fingerprint() != paper_mission().fingerprint()):
        print("error: the shipped nominal file holds the default plan of the paper's mission; "
              "give --output PATH (or --no-write) for other settings or missions",
              file=sys.stderr)
        return 2
    try:
        result = plan(mission, settings, verbose=args.verbose, progress=not args.quiet,
                      max_wall_time=args.max_wall_time)
    except PlannerError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    s = result.summary()
    total = sum(result.timings.values())
    print(f"planned in {total:.1f} s ({result.solution.iterations} IPOPT iterations, "
          f"{result.solution.status})")
    print(f"peak |h_c| = {s['peak_h']:.1f} Nms ({100 * s['peak_h_over_h_max']:.1f} % of h_max), "
          f"max |h_c dot| = {s['max_hdot']:.2f} Nm "
          f"({100 * s['max_hdot_over_plan_limit']:.2f} % of the planning limit)")
    print(f"boundary errors: sigma {max(s['sigma0_error'], s['sigmaf_error']):.2e}, "
          f"omega {max(s['omega0_error'], s['omegaf_error']):.2e} rad/s, "
          f"h_c {max(s['h0_error'], s['hf_error']):.2e} Nms")
    if not args.no_write:
        path = write_nominal_file(result, args.output)
        print(f"wrote {path}")
    if args.plot is not None:
        from zpm_models.planner import plot_result

        for f in plot_result(result, mission, Path(args.plot)):
            print(f"wrote {f}")
    return 0
