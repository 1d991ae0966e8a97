"""``zpm truth SCENARIO``: run a scenario with the monolithic truth model (one ODE)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from cosim.cli import scenario_arguments

NAME = "truth"
HELP = "run a Section 4 scenario with the monolithic truth model and print its table"


def add_arguments(p: argparse.ArgumentParser) -> None:
    scenario_arguments(p)
    p.add_argument("--rtol", type=float, default=1e-9, help="relative tolerance")
    p.add_argument("--method", default="DOP853", help="solve_ivp method")
    p.add_argument("--out", type=Path, help="write metrics JSON here")


def run(args: argparse.Namespace) -> int:
    from rich.console import Console

    from cosim.campaign.runner import TruthRunner
    from cosim.commands.run import _finite_or_none, _write_json
    from cosim.scenario import load_scenario
    from cosim.tables import format_single_table
    from zpm_models.guidance import Strategy
    from zpm_models.truth import simulate_truth

    console = Console(stderr=True)
    sc = load_scenario(args.scenario)
    strategies = [Strategy.parse(s) for s in args.strategy] if args.strategy else sc.strategies
    # The truth engine's own checks of rtol and method (one place), before any run.
    settings = TruthRunner(rtol=args.rtol, method=args.method).settings
    if args.out is not None and (args.out.is_dir() or not args.out.parent.is_dir()):
        raise ValueError(f"--out: {args.out} must be a file in an existing folder")
    nominal = sc.nominal()
    ours, paper, problems = {}, {}, 0
    for s in strategies:
        t0 = time.perf_counter()
        with console.status(f"truth model: {sc.name} {s.value} ..."):
            try:
                res = simulate_truth(sc.case(s), nominal, settings)
            except (RuntimeError, FloatingPointError) as exc:
                console.print(f"[red]{s.value} failed: {exc}")
                problems += 1
                continue
        console.print(f"{s.value}: {time.perf_counter() - t0:.1f} s, {res.n_rhs} evaluations, "
                      f"{res.n_switches} limiter switches")
        ours[s] = res.metrics.as_dict()
        paper[s] = {m: sc.paper_value(s, m) for m in ours[s]}
    print(format_single_table(sc.title + " (truth model)", ours, paper,
                              [s for s in strategies if s in ours]))
    if args.out:
        _write_json(args.out, {s.value: _finite_or_none(v) for s, v in ours.items()})
    return problems
