"""Campaign benchmark: wall time per maneuver, parallel efficiency of 2 workers against 1.

Prints figures; it is not a test. The same samples run on a local cluster of 1 worker and
of 2 workers, in this one run (``--repeat`` times each, in ABBA order, the fastest counts);
the results of all runs must be bit-identical. Efficiency is
``T1 / (2 T2)`` over the time from the first submitted sample to the last result (cluster
start-up excluded, and shown apart). From the 2-worker time per maneuver it projects the
whole reproduction (Tables 3-5 of 100 samples x 3 strategies, plus the 9 single runs of
Sections 4.1-4.3); ``--full`` runs that reproduction instead of projecting it.

For the cosim engine it also times the single-run benchmark (``bench_cosim.py``: one
Section 4.1 maneuver, ``Master.run`` CPU) in this process before each campaign run, and
prints the CPU a maneuver costs inside a worker (the thread that runs it: FMU reset and
initialisation, the run, the metrics) against it (target <= 1.15x, issue 16).

Usage::

    .venv/bin/python benchmarks/bench_campaign.py                  # cosim, table4, 4 samples
    .venv/bin/python benchmarks/bench_campaign.py --engine truth --samples 2
    .venv/bin/python benchmarks/bench_campaign.py --full
"""

from __future__ import annotations

import argparse
import struct
import sys
import tempfile
import time
from pathlib import Path

from bench_cosim import single_run_cpu

from cosim.campaign.engine import CampaignSpec, CampaignSummary, run_campaign
from cosim.campaign.store import ResultStore
from cosim.run import DEFAULT_STEP

MC_SCENARIOS = ("table3", "table4", "table5")
N_SINGLE_RUNS = 9  # Sections 4.1, 4.2, 4.3 x 3 strategies


def _campaign(spec: CampaignSpec, db: Path, workers: int) -> tuple[CampaignSummary, list]:
    with ResultStore(db) as store:
        s = run_campaign(spec, store, workers=workers, progress=False)
        rows = store.samples(s.campaign.id)
    bits = [(r.strategy, r.index, r.status,
             None if r.metrics is None else tuple(struct.pack("<d", v)
                                                  for v in r.metrics.values())) for r in rows]
    return s, bits


def _line(label: str, s: CampaignSummary) -> str:
    run = s.wall_time - s.startup_time
    n = s.ok + s.failed
    return (f"{label}: {s.n_workers} worker(s), {n} maneuvers ({s.ok} ok, {s.failed} failed "
            f"twice, {s.retried} retried), start-up {s.startup_time:.1f} s, run {run:.1f} s "
            f"= {run / max(n, 1):.2f} s per maneuver")


def scaling(args: argparse.Namespace) -> int:
    spec = CampaignSpec.from_scenario(args.scenario, samples=args.samples, engine=args.engine,
                                      strategies=args.strategy)
    n = spec.samples * len(spec.strategies)
    print(f"engine {spec.engine!r}, scenario {spec.scenario}, {spec.samples} samples x "
          f"{len(spec.strategies)} strategies = {n} maneuvers, each on 1 then 2 workers")
    # ABBA order (1, 2, 2, 1 workers ...) and the fastest of each: a shared machine's load
    # drifts, and the minimum is the least disturbed measurement.
    order = [1, 2, 2, 1] * (args.repeat // 2) + [1, 2] * (args.repeat % 2)
    runs: dict[int, list[tuple[CampaignSummary, list]]] = {1: [], 2: []}
    singles: list[float] = []
    step = float(spec.engine_options.get("step_size", DEFAULT_STEP))
    with tempfile.TemporaryDirectory() as tmp:
        for k, w in enumerate(order):
            if spec.engine == "cosim":  # alternating with the campaigns: the same load
                singles.append(single_run_cpu(step, 1))
            s, bits = _campaign(spec, Path(tmp) / f"run{k}.db", w)
            runs[w].append((s, bits))
            print(_line(f"{w} worker{'s' if w > 1 else ' '}", s), flush=True)

    def run_time(s: CampaignSummary) -> float:
        return s.wall_time - s.startup_time

    s1, b1 = min(runs[1], key=lambda r: run_time(r[0]))
    s2, b2 = min(runs[2], key=lambda r: run_time(r[0]))
    identical = all(b == b1 for _, b in runs[1] + runs[2])
    b2 = b1 if identical else b2
    t1, t2 = run_time(s1), run_time(s2)
    eff = t1 / (2.0 * t2)
    eff_total = s1.wall_time / (2.0 * s2.wall_time)
    print(f"fastest of {len(runs[1])} and {len(runs[2])}: 1 worker {t1:.1f} s, 2 workers "
          f"{t2:.1f} s")
    print(f"runner time per ok maneuver (inside the worker): 1-worker run "
          f"{s1.sample_time / max(s1.ok, 1):.2f} s, 2-worker run "
          f"{s2.sample_time / max(s2.ok, 1):.2f} s")
    if singles:
        single = min(singles)
        for label, s in (("1-worker", s1), ("2-worker", s2)):
            cpu = s.sample_cpu_time / max(s.ok, 1)
            print(f"maneuver CPU in a worker ({label} run) / single-run benchmark "
                  f"({single:.2f} s, best of {len(singles)}): {cpu:.2f} s = "
                  f"{cpu / single:.2f}x (target <= 1.15x)")
    print(f"parallel efficiency 2 vs 1 workers: {100 * eff:.1f} % (target >= 80 %); "
          f"with cluster start-up: {100 * eff_total:.1f} %")
    print(f"results of every run bit-identical: {identical}")
    total = 3 * 100 * 3 + N_SINGLE_RUNS
    proj = total * t2 / n
    print(f"projected whole reproduction ({total} maneuvers) on 2 workers: {proj / 60:.1f} min "
          f"(target <= 15 min, ambition <= 5 min)")
    return 0 if identical else 1


def full(args: argparse.Namespace) -> int:
    import functools

    from cosim.campaign.report import cosim_series, single_runs, truth_series

    t0 = time.perf_counter()
    problems = 0
    with tempfile.TemporaryDirectory() as tmp:
        for name in MC_SCENARIOS:
            spec = CampaignSpec.from_scenario(name, engine=args.engine)
            s, _ = _campaign(spec, Path(tmp) / f"{name}.db", args.workers)
            problems += s.failed
            print(_line(name, s), flush=True)
    t_mc = time.perf_counter() - t0
    t1 = time.perf_counter()
    if args.engine == "truth":
        provider = truth_series
    else:
        from cosim.run import ensure_fmus

        provider = functools.partial(cosim_series, fmu_dir=str(ensure_fmus()))
    _, errors = single_runs(provider, processes=args.workers)
    problems += len(errors)
    t_single = time.perf_counter() - t1
    print(f"single runs ({args.engine}, {N_SINGLE_RUNS}): {t_single:.1f} s, "
          f"{len(errors)} failed")
    print(f"whole reproduction: {(t_mc + t_single) / 60:.1f} min (Tables 3-5 {t_mc / 60:.1f} "
          f"min) on {args.workers} workers")
    return min(problems, 100)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--engine", default="cosim", help="runner: cosim (default) or truth")
    p.add_argument("--scenario", default="table4", help="Monte-Carlo scenario (table4)")
    p.add_argument("--samples", type=int, default=4, help="samples per strategy (4)")
    p.add_argument("--strategy", action="append", help="strategies (default: all three)")
    p.add_argument("--repeat", type=int, default=2,
                   help="runs of each worker count, in ABBA order; the fastest counts (2)")
    p.add_argument("--full", action="store_true", help="run the whole reproduction")
    p.add_argument("--workers", type=int, default=2, help="workers for --full (2)")
    args = p.parse_args(argv)
    if args.repeat < 1 or args.samples < 1 or args.workers < 1:
        p.error("--repeat, --samples and --workers must be >= 1")
    return full(args) if args.full else scaling(args)


if __name__ == "__main__":
    sys.exit(main())
