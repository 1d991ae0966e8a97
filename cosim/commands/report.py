"""``zpm report``: Markdown and PNG figures of the reproduction, ours beside the paper's."""

from __future__ import annotations

import argparse
from pathlib import Path

from cosim.cli import backend_argument, seconds
from cosim.step_check import DEFAULT_STEP

NAME = "report"
HELP = "write the reproduction report (Tables 2-5, Figures 2-12) as Markdown with PNG figures"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--db", type=Path, default=Path("campaigns.db"),
                   help="results store of 'zpm mc'")
    p.add_argument("--out", type=Path, default=Path("report"),
                   help="output folder: report.md and figures/")
    p.add_argument("--single-runs", choices=["truth", "cosim", "none"], default="truth",
                   help="engine of the single runs (Table 2 and the figures): truth "
                   "(monolithic reference), cosim (the FMUs) or none")
    p.add_argument("--scenario", action="append", default=None, metavar="SCENARIO",
                   help="single-run scenario (name or .toml file, e.g. flyback or "
                   "scenarios/three_cmg.toml), repeatable; default: the paper's "
                   "Section 4 single runs (Table 2, Figures 2-12)")
    p.add_argument("--step", type=seconds, default=None,
                   help="communication step [s] of --single-runs cosim (default "
                   f"{DEFAULT_STEP}; checked only when given)")
    p.add_argument("--processes", type=int, default=0,
                   help="processes for the single runs (0: one per core)")
    backend_argument(p)


def run(args: argparse.Namespace) -> int:
    import functools
    import os

    from rich.console import Console

    from cosim.campaign.report import (
        SINGLE_RUN_SCENARIOS,
        cosim_series,
        single_runs,
        truth_series,
        write_report,
    )
    from cosim.campaign.store import ResultStore, StoreError

    console = Console(stderr=True)
    if not args.db.exists():
        raise StoreError(f"db: no results file {args.db} (run 'zpm mc' first, or pass --db)")
    if args.out.exists() and not args.out.is_dir():
        raise ValueError(f"out: {args.out} exists and is not a folder")
    scenarios = _single_run_scenarios(args.scenario or SINGLE_RUN_SCENARIOS)
    if args.step is not None:
        from cosim.step_check import check_mission_step

        for sc in scenarios.values():  # each against its own gains and horizon
            warning = check_mission_step(args.step, sc.mission)
            if warning:
                console.print(f"[bold red]WARNING {sc.name}: {warning}")
    if args.processes < 0:
        raise ValueError(f"processes: --processes must be >= 0, got {args.processes}")
    runs, errors, note = None, {}, ""
    names = ", ".join(sc.name for sc in scenarios.values())
    n = args.processes or len(os.sched_getaffinity(0))
    if args.single_runs == "truth":
        with console.status(f"single runs {names} with the truth model ..."):
            runs, errors = single_runs(truth_series, list(scenarios), processes=n)
        note = ("Single runs: monolithic truth model (`zpm_models.truth.simulate_truth`), "
                "the reference, not the co-simulation.")
    elif args.single_runs == "cosim":
        from cosim.run import ensure_fmus

        with console.status("building the FMUs (if needed) ..."):
            fmu_dir = str(ensure_fmus())  # once here, not raced for by the processes
            if args.backend != "python":
                from cosim.c_fmu import with_backend

                for sc in scenarios.values():
                    with_backend(args.backend, sc.nominal())
        step = DEFAULT_STEP if args.step is None else args.step
        with console.status(f"single runs {names} through the FMUs ..."):
            runs, errors = single_runs(functools.partial(cosim_series, fmu_dir=fmu_dir,
                                                         step_size=step, backend=args.backend),
                                       list(scenarios), processes=n)
        note = f"Single runs: co-simulation of the four FMUs, communication step {step:g} s" \
            + (", the generated C FMUs (`--backend c`)." if args.backend == "c" else ".")
    with ResultStore(args.db) as store:
        path = write_report(args.out, store, single_runs=runs, engine_note=note,
                            single_run_errors=errors)
    console.print(f"wrote {path}")
    for (n_, s), e in errors.items():
        console.print(f"[red]single run {n_} {s} failed: {e}")
    return len(errors)


def _single_run_scenarios(keys: list[str] | tuple[str, ...]) -> dict:
    """``--scenario`` values, loaded: single-run scenarios of distinct names (they name the
    figures); a Monte-Carlo scenario belongs to ``zpm mc``."""
    from cosim.scenario import ScenarioError, load_scenario

    out, seen = {}, {}
    for key in keys:
        sc = load_scenario(key)
        if sc.dispersion is not None:
            raise ScenarioError(f"scenario: {key!r} is a Monte-Carlo scenario (it has a "
                                f"[dispersion] table): its campaign goes into the report "
                                f"through 'zpm mc', not --scenario")
        if sc.name in seen:
            raise ScenarioError(f"scenario: {key!r} and {seen[sc.name]!r} have the same "
                                f"name {sc.name!r}; the report's figures need distinct names")
        seen[sc.name] = key
        out[key] = sc
    return out
