"""Benchmark of the nominal trajectory planner and the reference evaluation (issue 3).

Printed, not asserted: planning time with default settings (target <= 60 s, ambition
<= 10 s on the 2-core reference machine), its phases, and the cost of
``NominalTrajectory.sample`` (used inside ODE right-hand sides).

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

    from zpm_models.mission import paper_mission
    from zpm_models.nominal import load_default_nominal
    from zpm_models.planner import PlannerSettings, plan

    m = paper_mission()
    print(f"machine: {os.cpu_count()} cores")
    totals = []
    for i in range(args.repeat):
        tic = time.perf_counter()
        r = plan(m, PlannerSettings())
        totals.append(time.perf_counter() - tic)
        ph = ", ".join(f"{k} {v:.2f} s" for k, v in r.timings.items())
        print(f"plan {i + 1}: {totals[-1]:.2f} s ({ph}; {r.solution.iterations} IPOPT "
              f"iterations, {len(r.solution.mesh) - 1} intervals, "
              f"IPOPT {r.solution.solve_time:.2f} s)")
    s = r.summary()
    print(f"planning time: min {min(totals):.2f} s, median {statistics.median(totals):.2f} s "
          f"(target <= 60 s, ambition <= 10 s)")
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
