"""Benchmark: our master, libcosim and fmpy.ssp on the same exported ``.ssp`` (issue 16).

One Section 4.1 maneuver (RTAC by default, 6000 s) exported as ``zpm export-ssp`` does
(:func:`cosim.zpm_system.export_zpm_ssp`), then run from that one archive, with the same
FMUs and the same communication step, by

* our master (:meth:`cosim.master.Master.load` of the ``.ssp``),
* libcosim (``libcosimpy``, :func:`cosim.third_party.run_libcosim`), when importable,
* fmpy.ssp (:func:`cosim.third_party.run_fmpy_ssp`),

in rotating order, ``--repeat`` times (the best CPU time of each counts: the machine is
shared), all in this process; CPU (all threads of the process: libcosim may step on a
thread pool) and wall time. Each master's time is that of a whole run from the archive:
unpacking, instantiating and initialising the FMUs included. Printed side by side: CPU
time per maneuver, its ratio to ours, and the terminal error against the monolithic truth
model (DOP853, rtol 1e-9): ``|h_c(tf) - truth|`` [Nms] and the attitude error [deg]. Both
peers are Jacobi masters with held inputs (first order, see
tests/interop/test_third_party_masters.py); ours resolves the feedthrough chains and ramps
the command (second order), so the errors differ by orders of magnitude at the same step;
the CPU ratio is what is tracked as the FMUs change.

Usage: .venv/bin/python benchmarks/bench_peers.py [--step 1.0] [--repeat 2]
       [--strategy rtac] [--stop 6000]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from cosim.master import Master
from cosim.run import DEFAULT_STEP, ensure_fmus
from cosim.scenario import load_scenario
from cosim.third_party import run_fmpy_ssp, run_libcosim
from cosim.zpm_system import export_zpm_ssp
from zpm_models.mrp import principal_angle_between
from zpm_models.nominal import load_default_nominal
from zpm_models.truth import simulate_truth

OUT = ["cmg.h_cmg_B", "plant.sigma_BO"]


def _ours(ssp: Path, stop: float, h: float, outputs: list[str]) -> dict[str, np.ndarray]:
    """Our master on the archive: the final values, as the peers' runners return them."""
    with Master.load(ssp) as m:
        m.initialize()
        r = m.run(stop_time=stop, step_size=h, record=outputs, record_every=10**9)
    return {name: r.vector(*name.split("."))[-1:] for name in outputs}


def _libcosim_available() -> bool:
    try:
        import libcosimpy  # noqa: F401
    except ImportError:
        return False
    return True


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--step", type=float, default=DEFAULT_STEP,
                    help="communication step [s] of every master")
    ap.add_argument("--repeat", type=int, default=2, help="runs of each master; best counts")
    ap.add_argument("--strategy", default="rtac", help="strategy of Section 4.1")
    ap.add_argument("--stop", type=float, default=None,
                    help="stop time [s] (default: the maneuver's tf)")
    args = ap.parse_args()
    if args.repeat < 1:
        ap.error("--repeat must be >= 1")
    case = load_scenario("4.1").case(args.strategy)
    nominal = load_default_nominal()
    stop = case.mission.tf if args.stop is None else args.stop
    masters: dict[str, Callable[..., dict[str, np.ndarray]]] = {"ours": _ours}
    if _libcosim_available():
        masters["libcosim"] = run_libcosim
    else:
        print("libcosim: libcosimpy not importable here, left out")
    masters["fmpy.ssp"] = run_fmpy_ssp

    c = time.process_time()
    truth = simulate_truth(case, nominal, t_out=[case.mission.t0, stop])
    t_truth = time.process_time() - c
    x = truth.series["x"][-1]
    cpu: dict[str, list[float]] = {name: [] for name in masters}
    wall: dict[str, list[float]] = {name: [] for name in masters}
    final: dict[str, dict[str, np.ndarray]] = {}
    with tempfile.TemporaryDirectory(prefix="zpm-peers-") as tmp:
        ssp = export_zpm_ssp(case, nominal, ensure_fmus().resolve(),
                             Path(tmp) / "zpm_4.1.ssp", step_size=args.step)
        names = list(masters)
        for k in range(args.repeat):  # rotate the order: each sees the drifting load alike
            for name in names[k % len(names):] + names[:k % len(names)]:
                w, c = time.perf_counter(), time.process_time()
                final[name] = masters[name](ssp, stop, args.step, OUT)
                cpu[name].append(time.process_time() - c)
                wall[name].append(time.perf_counter() - w)
                print(f"  run {k + 1}: {name:9s} {cpu[name][-1]:7.2f} s CPU "
                      f"{wall[name][-1]:7.2f} s wall", flush=True)
    steps = round((stop - case.mission.t0) / args.step)
    print(f"\nSection 4.1 {case.strategy.value}, {stop - case.mission.t0:g} s, step "
          f"{args.step:g} s ({steps} steps), the same .ssp; best CPU of {args.repeat}; "
          f"truth model {t_truth:.2f} s CPU")
    print(f"  {'master':10s} {'CPU [s]':>8s} {'/ ours':>7s} {'us/step':>8s} {'wall [s]':>9s} "
          f"{'/ ours':>7s} {'|h_c - truth| [Nms]':>20s} {'attitude [deg]':>15s}")
    ours, ours_wall = min(cpu["ours"]), min(wall["ours"])
    for name in masters:
        best, best_wall = min(cpu[name]), min(wall[name])
        dh = float(np.linalg.norm(final[name]["cmg.h_cmg_B"][-1] - x[6:9]))
        da = float(np.degrees(principal_angle_between(final[name]["plant.sigma_BO"][-1],
                                                      x[0:3])))
        print(f"  {name:10s} {best:8.2f} {best / ours:7.2f} {1e6 * best / steps:8.0f} "
              f"{best_wall:9.2f} {best_wall / ours_wall:7.2f} {dh:20.3f} {da:15.2e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
