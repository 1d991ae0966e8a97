"""Campaign benchmark: wall time per maneuver, parallel efficiency of 2 workers against 1.

Prints figures; it is not a test. The same samples run on a local cluster of 1 worker and
of 2 workers, in this one run (``--repeat`` times each, in ABBA order, the fastest counts);
the results of all runs must be bit-identical. Efficiency is
``T1 / (2 T2)`` over the time from the first submitted sample to the last result (cluster
start-up excluded, and shown apart). From the 2-worker time per maneuver it projects the
whole reproduction (Tables 3-5 of 100 samples x 3 strategies, plus the 9 single runs of
Sections 4.1-4.3); ``--full`` runs that reproduction instead (its three campaigns on one
:func:`~cosim.campaign.engine.shared_cluster`, or ``--separate-clusters``) and prints its
measured breakdown (:class:`cosim.campaign.timing.Breakdown`, as ``zpm reproduce`` can).

For the cosim engine it prints, side by side (issue 16):

* the CPU a maneuver costs its worker (``cpu_time`` of the results: the worker process
  while it runs the sample, the runner's setup apart) against the single-run benchmark
  (``bench_cosim.py``: one Section 4.1 maneuver, ``Master.run`` CPU) timed in this process
  before each campaign run, alone and as many at once as the campaign has workers (two
  processes on two cores slow each other, campaign or not), target <= 1.15x; and against
  the whole single run through the same runner (:func:`~cosim.campaign.timing.
  reference_maneuver_cpu`: reset, run, metrics);
* the cost of a Table 5 sample (its own inertia, known to the controller: the momentum
  target offset of Sec. 4.3 solved when the guidance is initialised, zpm_models.target)
  against the same draw flown with the planned inertia, as Table 3/4 samples are, in this
  process, alternately (issue 12 allows <= 5 % extra).

Usage::

    .venv/bin/python benchmarks/bench_campaign.py                  # cosim, table4, 4 samples
    .venv/bin/python benchmarks/bench_campaign.py --engine truth --samples 2
    .venv/bin/python benchmarks/bench_campaign.py --full
    .venv/bin/python benchmarks/bench_campaign.py --quiet-ab 6     # what QUIET_WORKER saves
    .venv/bin/python benchmarks/bench_campaign.py --initialize 3 --scenario table3

``--initialize N`` times ``Master.initialize`` of N samples per strategy in this process
(the guidance FMU's per-process caches cleared before every controller build, as before
they existed; cleared once before the initialise; in place) and counts the guidance
previews per initialise. Every mode prints the load average at its start and its end.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import multiprocessing
import os
import struct
import sys
import tempfile
import time
from pathlib import Path

from bench_cosim import single_run_cpu

from cosim.campaign.engine import (
    LOCAL_CLUSTER,
    CampaignSpec,
    CampaignSummary,
    run_campaign,
    shared_cluster,
)
from cosim.campaign.store import ResultStore
from cosim.campaign.timing import (
    TARGET_RATIO,
    Breakdown,
    CampaignCost,
    reference_maneuver_cpu,
)
from cosim.run import DEFAULT_STEP

MC_SCENARIOS = ("table3", "table4", "table5")
N_SINGLE_RUNS = 9  # Sections 4.1, 4.2, 4.3 x 3 strategies


def _load() -> str:
    """The load average now (1, 5, 15 min), as the benchmark prints it."""
    return ", ".join(f"{x:.1f}" for x in os.getloadavg())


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


def _idle_per_sample(s: CampaignSummary) -> float:
    """[s] per ok sample, of the workers' time from the first submission to the last result,
    what was not spent in the runner (``wall_time`` of the results, setups included): the
    round trip of a sample between the driver and its worker, the commit, the submission."""
    run = s.wall_time - s.startup_time
    return (s.n_workers * run - s.sample_time) / max(s.ok, 1)


def _singles_at_once(step: float, n: int) -> list[float]:
    """The single-run benchmark in ``n`` processes at once (one each): its CPU under the
    load of ``n`` busy processes, as the workers of an ``n``-worker campaign run."""
    if n == 1:
        return [single_run_cpu(step, 1)]
    with multiprocessing.get_context("spawn").Pool(n) as pool:
        return pool.starmap(single_run_cpu, [(step, 1)] * n)


def _inertia_cost(spec: CampaignSpec, samples: int) -> str:
    """CPU of Table 5 draws with their own inertia against the same draws with the planned
    one, through the campaign's runner in this process, alternately (the best of each)."""
    from cosim.campaign.runner import get_runner
    from cosim.scenario import load_scenario

    sc = load_scenario("table5")
    runner = get_runner(spec.engine, spec.engine_options)
    own, planned = [], []
    J = sc.mission.inertia_B
    runner.run(sc.sample_case("rtac", samples)[0])  # warm: nothing of a first run is timed
    for i in range(samples):
        case = sc.sample_case("rtac", i)[0]
        flat = dataclasses.replace(case, inertia_true_B=J, inertia_ctrl_B=J)
        for c, acc in ((case, own), (flat, planned)):
            t = time.process_time()
            runner.run(c)
            acc.append(time.process_time() - t)
    a, b = min(own), min(planned)
    return (f"Table 5 sample with its own inertia (rtac, best of {samples}): {a:.3f} s CPU, the "
            f"same draws with the planned inertia: {b:.3f} s = {100 * (a / b - 1):+.1f} % "
            f"(issue 12: <= 5 %)")


def _periods(dask_worker: object, quiet: bool) -> None:
    """Set a worker's periodic callbacks to QUIET_WORKER's periods or back to dask's."""
    from cosim.campaign.engine import QUIET_WORKER

    pcs = dask_worker.periodic_callbacks  # type: ignore[attr-defined]
    saved = dask_worker.__dict__.setdefault(  # type: ignore[attr-defined]
        "_bench_periods", {k: pcs[k].callback_time for k in QUIET_WORKER if k in pcs})
    for key, ms in saved.items():
        pcs[key].callback_time = QUIET_WORKER[key] if quiet else ms
        pcs[key].stop()
        pcs[key].start()


def quiet_ab(args: argparse.Namespace) -> int:
    """One worker of dask's defaults; the same samples, one task each, alternately with the
    worker's callbacks at dask's periods and at QUIET_WORKER's (ABBA): process and thread
    CPU per maneuver of each."""
    import dask
    from distributed import Client, LocalCluster

    from cosim.campaign.runner import run_sample

    spec = CampaignSpec.from_scenario(args.scenario, samples=args.quiet_ab,
                                      engine=args.engine, strategies=args.strategy)
    strategy = spec.strategies[-1]
    res: dict[bool, list[tuple[float, float]]] = {False: [], True: []}
    with dask.config.set({"distributed.worker.daemon": True}), \
            LocalCluster(n_workers=1, **LOCAL_CLUSTER) as cluster, Client(cluster) as client:
        client.submit(run_sample, spec.task(strategy, 0), pure=False).result()  # setup
        for i in range(args.quiet_ab):
            for quiet in ((False, True) if i % 2 == 0 else (True, False)):
                client.run(_periods, quiet=quiet)
                r = client.submit(run_sample, spec.task(strategy, i), pure=False).result()
                res[quiet].append((r["cpu_time"], r["thread_cpu_time"]))
    print(f"{spec.scenario} {strategy}, {args.quiet_ab} samples, one worker, alternately:")
    for quiet in (False, True):
        p = sum(x for x, _ in res[quiet]) / len(res[quiet])
        t = sum(y for _, y in res[quiet]) / len(res[quiet])
        print(f"  {'QUIET_WORKER' if quiet else 'dask defaults':13s} CPU per maneuver: worker "
              f"process {p:.3f} s, task thread {t:.3f} s ({100 * (p / t - 1):.1f} % beside it)")
    ratio = sum(x for x, _ in res[True]) / sum(x for x, _ in res[False])
    print(f"  quiet / defaults, worker process CPU: {ratio:.3f}")
    return 0


def _guidance_module() -> dict:
    """The globals of the guidance FMU's module loaded in this process (PythonFMU imports it
    without registering it in ``sys.modules``): its class and its two caches."""
    import gc

    found = {id(g): g for c in gc.get_objects()
             if isinstance(c, type) and c.__name__ == "ZpmGuidance"
             and "_controller" in (g := c.__init__.__globals__)}
    if len(found) != 1:
        raise RuntimeError(f"expected one ZpmGuidance module in this process, found "
                           f"{len(found)} (the Python FMUs only)")
    return next(iter(found.values()))


def initialize_cost(args: argparse.Namespace) -> int:
    """``Master.initialize`` of the campaign runner's master, per sample, in this process:
    with the guidance FMU's caches (the nominal, the controller) cleared before each of its
    controller builds (what every preview cost before the caches), cleared once before the
    initialise (a worker's first sample of a parameter set), and in place; alternately, the
    CPU of each, and the guidance previews per initialise (``initialize`` calls of the slave
    in Initialization Mode beside the one of ``exitInitializationMode``)."""
    from cosim.run import CampaignRunner
    from cosim.scenario import load_scenario
    from cosim.zpm_system import case_parameters

    sc = load_scenario(args.scenario)
    runner = CampaignRunner(**CampaignSpec.from_scenario(args.scenario).engine_options)
    runner.setup()
    assert runner._runner is not None and runner._runner._master is not None
    cosim, m = runner._runner, runner._runner._master
    g = _guidance_module()
    cls, caches = g["ZpmGuidance"], (g["_controller"], g["_load_nominal"])
    calls = {"init": 0, "final": 0}
    mode = {"clear_each": False}
    init, final = cls.initialize, cls.exit_initialization_mode

    def counted_init(self: object) -> None:
        calls["init"] += 1
        if mode["clear_each"]:
            for c in caches:
                c.cache_clear()
        init(self)

    def counted_final(self: object) -> None:
        calls["final"] += 1
        final(self)

    cls.initialize, cls.exit_initialization_mode = counted_init, counted_final
    modes = ("uncached", "cold", "warm")
    cpu: dict[str, list[float]] = {k: [] for k in modes}
    previews: list[int] = []
    run_cpu: list[float] = []
    strategies = [x.value for x in sc.strategies] if not args.strategy else args.strategy
    try:
        for i in range(args.initialize):
            for strategy in strategies:
                case = sc.sample_case(strategy, i)[0]
                params = case_parameters(case, cosim.nominal, max_internal_step=runner.step_size)
                order = modes if i % 2 == 0 else modes[::-1]
                for k in order:
                    mode["clear_each"] = k == "uncached"
                    if k != "warm":
                        for c in caches:
                            c.cache_clear()
                    else:  # the caches hold this sample's parameters
                        m.initialize(start_time=case.mission.t0, parameters=params)
                    calls.update(init=0, final=0)
                    t = time.process_time()
                    m.initialize(start_time=case.mission.t0, parameters=params)
                    cpu[k].append(time.process_time() - t)
                    previews.append(calls["init"] - calls["final"])
                mode["clear_each"] = False
                t = time.process_time()
                runner.run(case)  # initialise (warm) and fly: the whole sample
                run_cpu.append(time.process_time() - t)
    finally:
        cls.initialize, cls.exit_initialization_mode = init, final
        runner.close()
    n = len(run_cpu)
    print(f"{sc.name}, {args.initialize} samples x {len(strategies)} strategies = {n} "
          f"samples, in this process (CPU, mean over the samples):")
    for k, label in zip(modes, ("caches cleared before every controller build",
                                "caches cleared before the initialise", "caches in place"),
                        strict=True):
        print(f"  Master.initialize, {label:45s}: {sum(cpu[k]) / n:.3f} s")
    print(f"  guidance previews per initialise: {min(previews)}-{max(previews)} (besides "
          f"its exitInitializationMode)")
    print(f"  the whole sample (runner.run: initialise, fly, metrics): {sum(run_cpu) / n:.3f} s")
    return 0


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
    singles: dict[int, list[float]] = {1: [], 2: []}  # at once with 1 or 2 processes
    step = float(spec.engine_options.get("step_size", DEFAULT_STEP))
    cosim = spec.engine == "cosim"
    with tempfile.TemporaryDirectory() as tmp:
        for k, w in enumerate(order):
            if cosim:  # alternating with the campaigns: the same load
                singles[1].append(single_run_cpu(step, 1))
                if w > 1:
                    singles[w] += _singles_at_once(step, w)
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
    for label, s in (("1-worker", s1), ("2-worker", s2)):
        print(f"worker time per sample outside its runner ({label} run: workers x run time "
              f"- the samples' wall times, per sample; the dask round trip of one sample in "
              f"flight per worker, the store's commit): {1e3 * _idle_per_sample(s):.0f} ms")
    for label, s in (("1-worker", s1), ("2-worker", s2)):
        print(f"CPU per maneuver in its worker ({label} run): {s.maneuver_cpu or 0:.3f} s "
              f"(its thread {s.sample_thread_cpu_time / max(s.ok, 1):.3f} s with the setups; "
              f"setups {s.setup_cpu_time:.2f} s in all, driver {s.driver_cpu_time:.1f} s)")
    if cosim:
        alone = min(singles[1])
        for w, s in ((1, s1), (2, s2)):
            cpu = s.maneuver_cpu or 0.0
            at_once = min(singles[w])
            line = (f"  {w}-worker run / single-run benchmark (bench_cosim, best of "
                    f"{len(singles[1])}) alone {alone:.3f} s: {cpu / alone:.2f}x")
            if w > 1:
                line += (f"; {w} at once ({at_once:.3f} s, best of {len(singles[w])}): "
                         f"{cpu / at_once:.2f}x")
            print(f"{line} (target <= {TARGET_RATIO:g}x)")
        ref = reference_maneuver_cpu(spec.engine, spec.engine_options)
        print(f"  the whole single run through the same runner (reset, run, metrics), alone: "
              f"{ref:.3f} s; 1-worker run / it: {(s1.maneuver_cpu or 0) / ref:.2f}x")
        print(_inertia_cost(spec, args.t5_samples))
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
    rows = []
    shared = contextlib.nullcontext() if args.separate_clusters else shared_cluster()
    with tempfile.TemporaryDirectory() as tmp, shared:
        for name in MC_SCENARIOS:
            spec = CampaignSpec.from_scenario(name, engine=args.engine,
                                              samples=args.samples_full)
            s, _ = _campaign(spec, Path(tmp) / f"{name}.db", args.workers)
            problems += s.failed
            rows.append(CampaignCost.from_summary(name, s))
            print(_line(name, s), flush=True)
    t_mc = time.perf_counter() - t0
    ref = reference_maneuver_cpu(spec.engine, spec.engine_options)
    print(Breakdown(rows, ref).format())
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
    p.add_argument("--separate-clusters", action="store_true",
                   help="--full with a cluster per campaign, not one shared_cluster()")
    p.add_argument("--samples-full", type=int, default=None,
                   help="samples per strategy of --full (the scenarios', 100)")
    p.add_argument("--t5-samples", type=int, default=3,
                   help="Table 5 draws of the own-inertia cost (3)")
    p.add_argument("--quiet-ab", type=int, default=0, metavar="N",
                   help="instead: N samples in one worker, alternately with dask's periodic "
                   "callbacks and with QUIET_WORKER's, CPU per maneuver of each")
    p.add_argument("--initialize", type=int, default=0, metavar="N",
                   help="instead: Master.initialize of N samples per strategy of --scenario "
                   "in this process, the guidance FMU's caches cleared or in place, and its "
                   "previews per initialise")
    args = p.parse_args(argv)
    if min(args.repeat, args.samples, args.workers, args.t5_samples,
           args.samples_full or 1) < 1:
        p.error("--repeat, --samples, --workers, --t5-samples and --samples-full must be "
                ">= 1")
    if args.quiet_ab < 0:
        p.error("--quiet-ab must be >= 0")
    if args.initialize < 0:
        p.error("--initialize must be >= 0")
    mode = quiet_ab if args.quiet_ab else initialize_cost if args.initialize else \
        full if args.full else scaling
    print(f"load average (1, 5, 15 min) at the start: {_load()}", flush=True)
    try:
        return mode(args)
    finally:
        print(f"load average (1, 5, 15 min) at the end: {_load()}")


if __name__ == "__main__":
    sys.exit(main())
