"""Benchmark: one co-simulated 6000 s maneuver beside the truth model and plain Python.

Prints, measured side by side in one run (Section 4.1, RTAC):

* the co-simulation of the four FMUs through FMI (fmpy) at the step that meets the accuracy
  of tests/test_cosim.py (1 s),
* the same master loop calling the FMUs' Python slave classes directly (no FMI),
* the monolithic truth model (one DOP853 ODE, rtol 1e-9),

as wall and CPU seconds and as ratios. Targets (issue 6): <= 2 s per co-simulated maneuver
(ambition <= 1 s), FMI overhead <= 1.5x plain Python.

Usage: .venv/bin/python benchmarks/bench_cosim.py [--step 1.0] [--repeat 2]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from cosim.master import Master
from cosim.run import DEFAULT_STEP, ensure_fmus
from cosim.scenario import load_scenario
from cosim.zpm_system import zpm_system
from zpm_models.nominal import load_default_nominal
from zpm_models.truth import simulate_truth


def _timed(f):
    w, c = time.perf_counter(), time.process_time()
    out = f()
    return time.perf_counter() - w, time.process_time() - c, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--step", type=float, default=DEFAULT_STEP)
    ap.add_argument("--repeat", type=int, default=2, help="best of N (default 2)")
    args = ap.parse_args()
    nominal = load_default_nominal()
    case = load_scenario("4.1").case("rtac")
    system = zpm_system(case, nominal, fmu_dir=ensure_fmus().resolve(), step_size=args.step)
    rows = {}
    finals = {}
    for backend in ("fmi", "python"):
        best = None
        with Master(system, backend=backend) as m:
            for _ in range(args.repeat):
                m.initialize()
                w, c, res = _timed(lambda m=m: m.run(record=["cmg.h_cmg_B"],
                                                     record_every=10**6))
                best = (w, c) if best is None or w < best[0] else best
            finals[backend] = res.vector("cmg", "h_cmg_B")[-1]
        rows[f"co-simulation, {backend}"] = best
    w, c, truth = _timed(lambda: simulate_truth(case, nominal))
    rows["truth model (DOP853, rtol 1e-9)"] = (w, c)
    steps = round(6000 / args.step)
    print(f"Section 4.1 RTAC, 6000 s, co-simulation step {args.step:g} s ({steps} steps)")
    for name, (w, c) in rows.items():
        print(f"  {name:34s} wall {w:6.2f} s   cpu {c:6.2f} s")
    fmi, py = rows["co-simulation, fmi"], rows["co-simulation, python"]
    tr = rows["truth model (DOP853, rtol 1e-9)"]
    print(f"  FMI overhead (fmi / python, cpu)   {fmi[1] / py[1]:.2f}x  (target <= 1.5x)")
    print(f"  co-simulation / truth model (cpu)  {fmi[1] / tr[1]:.2f}x")
    print(f"  per step (fmi, cpu)                {1e6 * fmi[1] / steps:.0f} us")
    same = np.array_equal(finals["fmi"], finals["python"])
    err = np.linalg.norm(finals["fmi"] - truth.series["h_cmg_B"][-1])
    print(f"  fmi and python backends bit-identical: {same}; |h_c(tf) - truth| = {err:.3f} Nms")


if __name__ == "__main__":
    main()
