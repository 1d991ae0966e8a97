"""``zpm mc SCENARIO``: a Monte-Carlo campaign of Tables 3-5 on a dask cluster."""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from pathlib import Path
from typing import Any

from cosim.cli import backend_argument, fmu_argument, seconds, strategy_argument

NAME = "mc"
HELP = "run a Monte-Carlo campaign (Tables 3-5) on a dask cluster into a results store"

EPILOG = """\
examples:
  zpm mc table3                                # 100 samples x 3 strategies, all cores
  zpm mc table4 --samples 10 --workers 2 --db runs.db
  zpm mc table3 --resume                       # continue an interrupted campaign
  zpm mc table5 --scheduler tcp://127.0.0.1:8786
  zpm mc table3 --engine truth --db truth.db   # the monolithic reference instead
  zpm mc table3 --fmu cmg=build/fmus/ZpmDgcmg.fmu --db dgcmg.db   # a swapped component
  zpm mc table5 --backend c                    # the four C FMUs (built if needed)
  zpm report --db campaigns.db --out report/

engines: 'cosim' (default) co-simulates the four FMUs; 'truth' is the monolithic
reference runner (one ODE, not a co-simulation). 'package.module:Class' names any class
with setup()/run(case)/close().

A replaced component (--fmu, or the scenario's [components]) and the scenario's nominal go
to the workers by content, also to a remote --scheduler; the campaign's identity holds
their content hashes, not their paths (a moved checkout resumes). --backend c replaces the
four by their C FMUs the same way (built here first; --fmu and [components] win), so a
campaign with the C FMUs never resumes one with the Python FMUs.
"""


def _option(text: str) -> tuple[str, Any]:
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    try:
        return key.strip(), json.loads(value)
    except json.JSONDecodeError:
        return key.strip(), value


def _raise_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def _sigterm_interrupts() -> Any:
    """Make SIGTERM (a batch system's stop) a clean interruption like Ctrl-C; old handler."""
    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGTERM, _raise_interrupt)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.epilog = EPILOG
    p.add_argument("scenario", help="Monte-Carlo scenario: a shipped one with a [dispersion] "
                   "table (table3, table4, table5, scenarios/*_mc.toml) or a .toml file "
                   "with one")
    p.add_argument("--samples", type=int,
                   help="number of samples per strategy (default: the scenario's, 100)")
    p.add_argument("--seed", type=int, help="seed of the draw (default: the scenario's)")
    p.add_argument("--engine", default="cosim",
                   help="runner: 'cosim' (the FMUs), 'truth' (monolithic reference) "
                   "or 'module:Class'")
    p.add_argument("--engine-option", action="append", type=_option, default=[],
                   metavar="KEY=VALUE", help="keyword option of the runner (JSON value), "
                   "repeatable; part of the campaign's identity")
    p.add_argument("--workers", type=int,
                   help="worker processes of the local cluster (default: one per core)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on an existing dask cluster (tcp://host:port) instead")
    p.add_argument("--db", type=Path, default=Path("campaigns.db"),
                   help="SQLite results store")
    strategy_argument(p)
    fmu_argument(p)
    backend_argument(p)
    p.add_argument("--resume", action="store_true",
                   help="continue the campaign of the same scenario, seed and engine in --db")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--connect-timeout", type=seconds, default=20.0,
                   help="seconds to reach --scheduler and see a worker")


def _shipped_options(sc: Any, options: dict[str, Any], fmu: list[Any], engine: str,
                     backend: str = "python") -> dict[str, Any]:
    """The engine options with the scenario's nominal and replaced components (with
    ``backend`` c: the C FMUs under them) as content references (shipped to the workers;
    checked against our interfaces first)."""
    from cosim.campaign import shipping
    from cosim.components import merge_swaps, require_swaps, swaps_to_options
    from zpm_models.nominal import NominalTrajectory

    if backend != "python" and engine != "cosim":
        raise ValueError(f"--backend {backend}: engine {engine!r} runs no FMUs; use the "
                         "cosim engine")
    if sc.nominal_file is not None:  # the scenario's nominal, recorded with the campaign
        options.setdefault("nominal_file", str(sc.nominal_file))
    elif backend != "python":  # explicit: the C guidance is checked to carry it
        options.setdefault("nominal_file", str(sc.nominal().path))
    swaps = merge_swaps(sc.components, fmu)
    if backend != "python":
        from cosim.c_fmu import with_backend

        flown = NominalTrajectory.load(shipping.local_path(options["nominal_file"]))
        swaps = with_backend(backend, flown, swaps)[1]
    if isinstance(options.get("nominal_file"), str) and \
            not shipping.is_ref(options["nominal_file"]):
        options["nominal_file"] = shipping.ship(options["nominal_file"])
    if not swaps:
        return options
    if engine != "cosim":
        raise ValueError(f"--fmu / [components]: engine {engine!r} runs no FMUs; use the "
                         "cosim engine")
    from cosim.run import DEFAULT_STEP, ensure_fmus, fmu_nominal
    from cosim.zpm_system import COMPONENT_FMUS, zpm_system

    fmu_dir = ensure_fmus()
    nominal = NominalTrajectory.load(shipping.local_path(options["nominal_file"])) \
        if "nominal_file" in options else \
        fmu_nominal(fmu_dir / f"{COMPONENT_FMUS['guidance']}.fmu")
    case = sc.sample_case(sc.strategies[0], 0)[0]
    step = float(options.get("step_size", DEFAULT_STEP))
    require_swaps(swaps, fmu_dir, lambda: zpm_system(case, nominal, fmu_dir, step,
                                                     components=swaps))
    options["components"] = swaps_to_options(swaps, shipping.ship)
    return options


def run(args: argparse.Namespace) -> int:
    from rich.console import Console

    from cosim.campaign.engine import (
        MAX_LOST_PER_CALL,
        CampaignError,
        CampaignSpec,
        run_campaign,
    )
    from cosim.campaign.report import campaign_stats, format_mc_table
    from cosim.campaign.store import ResultStore
    from cosim.scenario import load_scenario

    console = Console(stderr=True)
    if args.workers is not None and args.workers < 1:
        raise CampaignError(f"workers: --workers must be >= 1, got {args.workers}")
    options = _shipped_options(load_scenario(args.scenario), dict(args.engine_option),
                               args.fmu, args.engine, args.backend)
    spec = CampaignSpec.from_scenario(
        args.scenario, samples=args.samples, seed=args.seed, strategies=args.strategy,
        engine=args.engine, engine_options=options)
    with ResultStore(args.db) as store:
        console.print(f"campaign {spec.scenario}: {spec.samples} samples x "
                      f"{len(spec.strategies)} strategies, seed {spec.seed}, engine "
                      f"{spec.engine!r}, results in {args.db}")
        previous = _sigterm_interrupts()
        try:
            summary = run_campaign(spec, store, resume=args.resume, workers=args.workers,
                                   scheduler=args.scheduler, progress=not args.no_progress,
                                   connect_timeout=args.connect_timeout)
        except KeyboardInterrupt:
            info = store.find_campaign(spec.scenario, spec.seed, spec.engine,
                                       spec.engine_options)
            n = sum(1 for r in store.samples(info.id, "ok")) if info else 0
            console.print(f"interrupted: {n} samples are committed in {args.db}; continue "
                          f"with the same command and --resume")
            raise
        finally:
            if previous is not None:
                signal.signal(signal.SIGTERM, previous)
        info = summary.campaign
        args.summary = summary  # for zpm reproduce's breakdown
        per = f", {summary.sample_cpu_time / summary.ok:.2f} s CPU a maneuver in the " \
            "workers" if summary.ok else ""
        console.print(f"{summary.submitted} to run ({summary.lost_before} lost with their "
                      f"worker before): {summary.ok} ok, {summary.failed} failed twice with "
                      f"their own error, {summary.retried} retried, {summary.rerun} rerun "
                      f"after a lost worker, {summary.lost} still lost; "
                      f"{summary.wall_time:.1f} s on {summary.n_workers} worker(s){per}")
        if summary.lost:
            console.print(f"[red]{summary.lost} sample(s) lost their worker "
                          f"{MAX_LOST_PER_CALL} times: rerun them with --resume")
        stats = campaign_stats(store, info)
        sc = load_scenario(spec.scenario_source)
        print(f"**{info.title}** (engine {info.engine}, seed {info.seed}, "
              f"{info.samples} samples): ours (paper)\n")
        print(format_mc_table(stats, sc.paper))
        failed = sum(stats.n_failed[s] for s in spec.strategies)
        missing = sum(stats.n_missing[s] for s in spec.strategies)
    if failed:
        print(f"{failed} sample(s) failed twice; see 'zpm report'", file=sys.stderr)
    return min(failed + missing, 100)
