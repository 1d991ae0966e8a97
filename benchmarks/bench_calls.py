"""Benchmark: the cost of single FMI calls of each FMU, and of the hot library calls.

Each FMU built afresh (PythonFMU ones and the C environment), driven through fmpy's
``FMU2Slave`` at h = 0.25 s with its default start values:

* ``doStep`` alone, and ``setReal`` of all Real inputs + ``doStep`` + ``getReal`` of all Real
  outputs (what a master pays per step and FMU);
* instantiation (imports), ``fmi2Reset`` + initialization, ``fmi2GetFMUstate`` and
  ``fmi2SetFMUstate`` (where the FMU can);

and ``NominalTrajectory.sample(t)``, one guidance command with its rate
(``GuidanceController.command_and_rate``, complex step, and ``rate_program``, the traced
forward mode the guidance FMU runs; Section 4.1 and 4.3) and the Section 4.3 momentum
target (``zpm_models.target``: the basis, the offset for J_ctrl, one evaluation). Each
figure is the best of ``--repeat`` batches of CPU time of this process (the machine is
shared: CPU time, and the best batch, are the least disturbed by other jobs), in
microseconds (``_ms``: milliseconds).

``--json PATH`` writes the figures with the date, the machine and the load average: the
docs quote that file (docs/measured/bench_calls.json) and tests/test_doc_figures.py checks
that they quote it right.

Usage: .venv/bin/python benchmarks/bench_calls.py [--repeat 5] [--json PATH]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from cosim.cgen.build import build_c
from cosim.fmu_build import build_all

H = 0.25  # [s] communication step of the call figures
FMUS = ("ZpmPlant", "ZpmEnvironment", "ZpmCmg", "ZpmDgcmg", "ZpmEnvironmentC")


def best_us(fn: Callable[[], object], n: int, repeat: int) -> float:
    """Best over ``repeat`` batches of the mean time of ``n`` calls [us]."""
    best = float("inf")
    for _ in range(repeat):
        t = time.process_time()
        for _ in range(n):
            fn()
        best = min(best, (time.process_time() - t) / n)
    return 1e6 * best


def fmu_calls(fmu: Path, repeat: int) -> dict[str, float]:
    md = read_model_description(str(fmu))
    unzip = extract(str(fmu))
    reals = [v for v in md.modelVariables if v.type == "Real"]
    ins = [v.valueReference for v in reals if v.causality == "input"]
    in_vals = [float(v.start or 0.0) for v in reals if v.causality == "input"]
    outs = [v.valueReference for v in reals if v.causality == "output"]

    def init(s) -> None:
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()

    out: dict[str, float] = {}
    best = float("inf")
    for k in range(repeat):
        t = time.process_time()
        s = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"b{k}")
        s.instantiate()
        best = min(best, time.process_time() - t)
        if k < repeat - 1:
            s.freeInstance()
    out["instantiate_ms"] = 1e3 * best
    init(s)
    clock = {"t": 0.0}

    def step() -> None:
        s.doStep(clock["t"], H)
        clock["t"] += H

    def step_io() -> None:
        s.setReal(ins, in_vals)
        s.doStep(clock["t"], H)
        clock["t"] += H
        s.getReal(outs)

    out["doStep_us"] = best_us(step, 2000, repeat)
    out["doStep_io_us"] = best_us(step_io, 2000, repeat)

    def reset() -> None:
        s.reset()
        clock["t"] = 0.0
        init(s)

    out["reset_init_ms"] = 1e-3 * best_us(reset, 50, repeat)
    if md.coSimulation.canGetAndSetFMUstate:
        state = s.getFMUstate()
        out["get_state_us"] = best_us(lambda: s.freeFMUstate(s.getFMUstate()), 500, repeat)
        out["set_state_us"] = best_us(lambda: s.setFMUstate(state), 500, repeat)
        s.freeFMUstate(state)
    s.terminate()
    s.freeInstance()
    return out


def library_calls(repeat: int) -> dict[str, float]:
    from cosim.scenario import load_scenario
    from zpm_models.guidance import GuidanceController, Strategy
    from zpm_models.nominal import load_default_nominal
    from zpm_models.target import MomentumTargetBasis

    nom = load_default_nominal()
    case = load_scenario("4.1").case(Strategy.RTAC)
    g = GuidanceController.from_mission(case.mission, nom, Strategy.RTAC)
    x = nom.sample(3000.0)
    z = np.zeros(3)
    args = (3000.0, x.sigma_BO, x.omega_BI_B, x.h_cmg_B, z, z, z)
    out = {"nominal_sample_us": best_us(lambda: nom.sample(3000.0), 5000, repeat),
           "command_and_rate_us": best_us(lambda: g.command_and_rate(*args), 500, repeat)}
    # Section 4.3: the controller's inertia differs from the planned one, so the momentum
    # target carries the offset D(t) of zpm_models.target (docs/conventions.md)
    case43 = load_scenario("4.3").case(Strategy.RTAC)
    out["target_basis_ms"] = 1e-3 * best_us(lambda: MomentumTargetBasis(nom), 1, repeat)
    basis = MomentumTargetBasis(nom)
    out["target_offset_ms"] = 1e-3 * best_us(lambda: basis.offset(case43.J_ctrl), 5, repeat)
    offset = basis.offset(case43.J_ctrl)
    out["target_eval_real_us"] = best_us(lambda: offset(3000.0), 5000, repeat)
    out["target_eval_complex_us"] = best_us(lambda: offset(3000.0 + 1e-20j), 5000, repeat)
    g43 = GuidanceController.from_mission(case43.mission, nom, Strategy.RTAC,
                                          J_ctrl=case43.J_ctrl)
    out["command_and_rate_43_us"] = best_us(lambda: g43.command_and_rate(*args), 500, repeat)
    # the same law and rate as the guidance FMU runs it: traced, forward mode
    xs = (x.sigma_BO.tolist(), x.omega_BI_B.tolist(), x.h_cmg_B.tolist(), z.tolist(),
          z.tolist())
    for key, ctrl in (("rate_program_us", g), ("rate_program_43_us", g43)):
        prog = ctrl.rate_program()
        out[key] = best_us(lambda prog=prog: prog(3000.0, *xs), 2000, repeat)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="best of N batches (default 5)")
    ap.add_argument("--json", type=Path, help="write the figures to this file")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        built = {p.stem: p for p in build_all(dest=Path(tmp)).values()}
        built["ZpmEnvironmentC"] = build_c(Path(tmp), ["zpm_environment"], validate=False)[
            "zpm_environment"]
        fmus = {name: fmu_calls(built[name], args.repeat) for name in FMUS}
    lib = library_calls(args.repeat)
    for name, figs in fmus.items():
        print(f"{name:16s} " + "  ".join(f"{k} {v:.3g}" for k, v in figs.items()))
    print("library          " + "  ".join(f"{k} {v:.3g}" for k, v in lib.items()))
    if args.json:
        doc = {"command": "benchmarks/bench_calls.py", "repeat": args.repeat, "step_s": H,
               "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d"),
               "machine": f"{platform.machine()}, {os.cpu_count()} cores, load average "
                          f"{os.getloadavg()[0]:.1f} at the start",
               "fmus": fmus, "library": lib}
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(doc, indent=2) + "\n")
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
