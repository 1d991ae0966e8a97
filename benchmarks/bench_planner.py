"""Benchmark of the nominal trajectory planner and the reference evaluation (issue 3).

Printed, not asserted: the time to plan the shipped nominal again (its mission and the
planner settings recorded in its metadata; nothing is written, the shipped file is left
as it is): the planner's total beside IPOPT's own solve time (target <= 10 s on the 2-core
reference machine, issue 16), its phases, whether the plan has the shipped file's content,
and the cost of ``NominalTrajectory.sample`` (used inside ODE right-hand sides).

Run: ``.venv/bin/python benchmarks/bench_planner.py [--repeat N]``
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
import timeit

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="number of full plans")
    args = ap.parse_args()

    from zpm_models.nominal import content_hash, load_default_nominal
    from zpm_models.planner import PlannerSettings, plan

    shipped = load_default_nominal()
    m = shipped.mission
    settings = PlannerSettings(**shipped.metadata["planner"]["settings"])
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}; "
          f"planning the shipped nominal again ({shipped})")
    totals, ipopt, cpus = [], [], []
    for i in range(args.repeat):
        tic, cpu = time.perf_counter(), time.process_time()
        r = plan(m, settings)
        totals.append(time.perf_counter() - tic)
        cpus.append(time.process_time() - cpu)
        ipopt.append(r.solution.solve_time)
        ph = ", ".join(f"{k} {v:.2f} s" for k, v in r.timings.items())
        print(f"plan {i + 1}: planner {totals[-1]:.2f} s (CPU {cpus[-1]:.2f} s), IPOPT "
              f"{ipopt[-1]:.2f} s ({ph}; {r.solution.iterations} IPOPT iterations, "
              f"{len(r.solution.mesh) - 1} intervals)")
    s = r.summary()
    print(f"planner total: min {min(totals):.2f} s, median {statistics.median(totals):.2f} s; "
          f"IPOPT: min {min(ipopt):.2f} s, median {statistics.median(ipopt):.2f} s "
          f"(target: planner <= 10 s); planner CPU: min {min(cpus):.2f} s (the wall time "
          f"on a loaded machine is mostly waiting)")
    same = content_hash(r.arrays) == shipped.metadata["content_hash"]
    print(f"plan has the shipped file's content (hash): {same}")
    print(f"peak |h_c| {s['peak_h']:.1f} Nms, max |hdot| / (0.8 hdot_max) "
          f"{s['max_hdot_over_plan_limit']:.4f}, |h_c(tf) - Table 1| {s['hf_error']:.2e} Nms")

    tic = time.perf_counter()
    rp = plan(m, PlannerSettings(objective="integral"))
    print(f"integral plan: {time.perf_counter() - tic:.2f} s, peak |h_c| "
          f"{rp.summary()['peak_h']:.1f} Nms (min_peak, the default: {s['peak_h']:.1f} Nms)")

    nom = load_default_nominal()
    ts = np.random.default_rng(0).uniform(nom.t0, nom.tf, 20000).tolist()
    it = iter(ts * 10)
    n = 50000
    dt = timeit.timeit(lambda: nom.sample(next(it)), number=n) / n
    print(f"NominalTrajectory.sample: {dt * 1e6:.1f} us per call")
    tt = np.linspace(nom.t0, nom.tf, 6001)
    tic = time.perf_counter()
    nom.sample_many(tt)
    print(f"NominalTrajectory.sample_many: {(time.perf_counter() - tic) * 1e3:.1f} ms "
          f"for {tt.size} times")


if __name__ == "__main__":
    main()
