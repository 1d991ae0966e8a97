"""Benchmark: the C FMUs generated from the kernels (``zpm build --backend c``) beside the
Python FMUs, through our master (FMI backend, fmpy), in one run.

Section 4.1 (RTAC, 6000 s) at the communication step ``--step`` (default 1 s): for the four
Python FMUs, the four C FMUs and the mixed system (C plant and guidance), the CPU per
communication step, and per FMU the CPU of its doStep and of its get/set calls (a
feedthrough FMU computes its outputs on the first get after a set), the rest being the master
(transfers, recording, the loop);
and the largest difference of the C terminal state from the Python one.

Usage: .venv/bin/python benchmarks/bench_cfmu.py [--step 1.0] [--repeat 2]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np

from cosim.cgen.build import build_c
from cosim.fmu_build import build_all
from cosim.master import Master
from cosim.scenario import load_scenario
from cosim.zpm_system import zpm_system
from zpm_models.nominal import load_default_nominal

COMPONENT = {"plant": "zpm_plant", "environment": "zpm_environment", "cmg": "zpm_cmg",
             "guidance": "zpm_guidance"}
FINAL = ["plant.sigma_BO", "plant.omega_BI_B", "cmg.h_cmg_B"]


class _TimedDll:
    """An FMU's ctypes library whose fmi2DoStep and fmi2Get*/fmi2Set* count CPU seconds
    into ``spent[(component, "doStep" | "get/set")]`` (the master binds these functions)."""

    def __init__(self, dll, name: str, spent: Counter) -> None:
        self._dll, self._name, self._spent = dll, name, spent

    def __getattr__(self, attr: str):
        f = getattr(self._dll, attr)
        if not attr.startswith(("fmi2DoStep", "fmi2Get", "fmi2Set")):
            return f
        key = (self._name, "doStep" if attr == "fmi2DoStep" else "get/set")
        spent = self._spent

        def timed(*a):
            c = time.process_time()
            try:
                return f(*a)
            finally:
                spent[key] += time.process_time() - c
        return timed


def _run(system, fmu_files: dict[str, Path], repeat: int) -> tuple[float, Counter, dict]:
    """Best CPU seconds of ``repeat`` plain runs, then one instrumented run's breakdown."""
    best, final = float("inf"), {}
    spent: Counter = Counter()
    with Master(system, backend="fmi", fmu_files=fmu_files) as m:
        for _ in range(repeat):
            m.initialize()
            c = time.process_time()
            res = m.run(record=FINAL, record_every=10**6)
            cpu = time.process_time() - c
            if cpu < best:
                best, final = cpu, {k: v[-1] for k, v in res.data.items()}
        plain = {name: comp.slave.dll for name, comp in m.comps.items()}
        for name, comp in m.comps.items():
            comp.slave.dll = _TimedDll(plain[name], name, spent)
        m.initialize()
        c = time.process_time()
        m.run(record=FINAL, record_every=10**6)
        spent["total"] = time.process_time() - c
        for name, comp in m.comps.items():
            comp.slave.dll = plain[name]
    return best, spent, final


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--step", type=float, default=1.0, help="communication step [s]")
    ap.add_argument("--repeat", type=int, default=2, help="runs per system (best kept)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench_cfmu_") as tmp:
        build_all(dest=Path(tmp) / "py", names=list(COMPONENT.values()))
        c = build_c(dest=Path(tmp) / "c", names=list(COMPONENT.values()))
        case = load_scenario("4.1").case("rtac")
        system = zpm_system(case, load_default_nominal(), fmu_dir=(Path(tmp) / "py"),
                            step_size=args.step)
        n = round((case.mission.tf - case.mission.t0) / args.step)
        cfiles = {k: c[v] for k, v in COMPONENT.items()}
        rows = {}
        for label, files in (("Python FMUs", {}), ("C FMUs", cfiles),
                             ("mixed (C plant, guidance)",
                              {k: cfiles[k] for k in ("plant", "guidance")})):
            rows[label] = _run(system, files, args.repeat)
    print(f"Section 4.1 RTAC, {n} steps of {args.step:g} s through cosim.master (fmpy), "
          f"best of {args.repeat}")
    print(f"{'system':28s} {'us/step':>9s} " + " ".join(
        f"{k + ' step':>14s} {k + ' get/set':>14s}" for k in COMPONENT) + f" {'master':>9s}")
    for label, (cpu, spent, _) in rows.items():
        per = {k: v / n * 1e6 for k, v in spent.items() if k != "total"}
        master = spent["total"] / n * 1e6 - sum(per.values())
        print(f"{label:28s} {cpu / n * 1e6:9.1f} " + " ".join(
            f"{per.get((k, 'doStep'), 0):14.1f} {per.get((k, 'get/set'), 0):14.1f}"
            for k in COMPONENT) + f" {master:9.1f}")
    print("(us/step: best plain run; the per-FMU columns and the master's rest: one "
          "instrumented run, each call's Python wrapper included)")
    ref = rows["Python FMUs"][2]
    py_cpu = rows["Python FMUs"][0]
    for label in list(rows)[1:]:
        cpu, _, fin = rows[label]
        diff = max(float(np.abs(fin[k] - ref[k]) / max(abs(ref[k]), 1e-300)) for k in ref)
        print(f"{label}: {py_cpu / cpu:.1f}x faster per step than the Python FMUs; terminal "
              f"state within {diff:.1e} relative")


if __name__ == "__main__":
    main()
