"""``zpm report``: Markdown and PNG figures of the reproduction, ours beside the paper's."""

from __future__ import annotations

import argparse
from pathlib import Path

from cosim.cli import seconds
from cosim.step_check import DEFAULT_STEP

NAME = "report"
HELP = "write the reproduction report (Tables 2-5, Figures 2-12) as Markdown with PNG figures"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--db", type=Path, default=Path("campaigns.db"),
                   help="results store of 'zpm mc'")
    p.add_argument("--out", type=Path, default=Path("report"),
                   help="output folder: report.md and figures/")
    p.add_argument("--single-runs", choices=["truth", "cosim", "none"], default="truth",
                   help="engine of the single runs of Sections 4.1-4.3 for Table 2 and the "
                   "figures: truth (monolithic reference), cosim (the FMUs) or none")
    p.add_argument("--step", type=seconds, default=None,
                   help="communication step [s] of --single-runs cosim (default "
                   f"{DEFAULT_STEP}; checked only when given)")
    p.add_argument("--processes", type=int, default=0,
                   help="processes for the single runs (0: one per core)")


def run(args: argparse.Namespace) -> int:
    import functools
    import os

    from rich.console import Console

    from cosim.campaign.report import cosim_series, single_runs, truth_series, write_report
    from cosim.campaign.store import ResultStore, StoreError

    console = Console(stderr=True)
    if not args.db.exists():
        raise StoreError(f"db: no results file {args.db} (run 'zpm mc' first, or pass --db)")
    if args.out.exists() and not args.out.is_dir():
        raise ValueError(f"out: {args.out} exists and is not a folder")
    if args.step is not None:
        from cosim.scenario import load_scenario
        from cosim.step_check import check_step

        m = load_scenario("4.1").mission  # the single runs 4.1-4.3 share the mission
        warning = check_step(args.step, m.tf - m.t0, m.gains.omega_n, m.gains.zeta)
        if warning:
            console.print(f"[bold red]WARNING {warning}")
    if args.processes < 0:
        raise ValueError(f"processes: --processes must be >= 0, got {args.processes}")
    runs, errors, note = None, {}, ""
    n = args.processes or len(os.sched_getaffinity(0))
    if args.single_runs == "truth":
        with console.status("single runs 4.1-4.3 with the truth model ..."):
            runs, errors = single_runs(truth_series, processes=n)
        note = ("Single runs: monolithic truth model (`zpm_models.truth.simulate_truth`), "
                "the reference, not the co-simulation.")
    elif args.single_runs == "cosim":
        from cosim.run import ensure_fmus

        with console.status("building the FMUs (if needed) ..."):
            fmu_dir = str(ensure_fmus())  # once here, not raced for by the processes
        step = DEFAULT_STEP if args.step is None else args.step
        with console.status("single runs 4.1-4.3 through the FMUs ..."):
            runs, errors = single_runs(functools.partial(cosim_series, fmu_dir=fmu_dir,
                                                         step_size=step), processes=n)
        note = f"Single runs: co-simulation of the four FMUs, communication step {step:g} s."
    with ResultStore(args.db) as store:
        path = write_report(args.out, store, single_runs=runs, engine_note=note,
                            single_run_errors=errors)
    console.print(f"wrote {path}")
    for (n_, s), e in errors.items():
        console.print(f"[red]single run {n_} {s} failed: {e}")
    return len(errors)
