"""Run an exported ``.ssp`` under masters we did not write: fmpy.ssp and DNV's libcosim.

Both are non-iterative Jacobi masters with values held over the step (zero-order hold):

* :func:`run_fmpy_ssp` — ``fmpy.ssp.simulation.simulate_ssp``. Every connector starts at
  0.0; each macro step, every FMU sets its inputs from the connector values of the previous
  step, steps, then publishes its outputs. It ignores the SSD's ParameterBindings: the
  parameters are passed as an explicit ``ParameterSet`` built from them
  (:func:`fmpy_parameter_set`).
* :func:`run_libcosim` — ``libcosimpy`` (``CosimExecution.from_ssp_file``), libcosim's
  ``fixed_step_algorithm``. It applies the SSD's ParameterBindings itself and propagates the
  initial outputs to the inputs during initialization (consistent start values), then steps
  all FMUs from the values of the previous communication point. libcosim counts time in
  integer nanoseconds: :func:`to_nanoseconds` converts seconds with an explicit check
  (libcosimpy's own ``int(step_size)`` turns a step of 0.5 s into 0 ns and libcosim fails).

Both return ``{"time": t, "comp.var": values}`` (arrays over the recorded times; by default
only the final time). A vector name ``comp.v`` whose ``v[1]``..``v[3]`` exist gives an
``(N, 3)`` array. The ``after-step`` annotation of our SSD is ignored by both (it is ours).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .ssp import SystemDescription, read_ssd
from .stepping import grid_steps

__all__ = [
    "fmpy_parameter_set",
    "fmpy_start_compensation",
    "run_fmpy_ssp",
    "run_libcosim",
    "to_nanoseconds",
]

_V = ("[1]", "[2]", "[3]")


# ----------------------------------------------------------------------------- helpers
def _expand(outputs: Sequence[str], available: set[str]) -> dict[str, list[str]]:
    """Requested name -> the scalar names it stands for (a vector -> its 3 elements)."""
    out: dict[str, list[str]] = {}
    for name in outputs:
        if name in available:
            out[name] = [name]
        elif all(name + i in available for i in _V):
            out[name] = [name + i for i in _V]
        else:
            raise KeyError(f"{name!r}: no such variable (expected 'component.variable' of a "
                           "declared connector)")
    return out


def _collect(expanded: dict[str, list[str]], rows: dict[str, np.ndarray], time: np.ndarray
             ) -> dict[str, np.ndarray]:
    res: dict[str, np.ndarray] = {"time": np.asarray(time, dtype=float)}
    for name, scalars in expanded.items():
        cols = [np.asarray(rows[s], dtype=float) for s in scalars]
        res[name] = cols[0] if len(cols) == 1 else np.stack(cols, axis=1)
    return res


# ----------------------------------------------------------------------------- fmpy.ssp
def fmpy_parameter_set(system: SystemDescription,
                       overrides: dict[str, dict[str, float | int | bool]] | None = None
                       ) -> Any:
    """An fmpy ``ParameterSet`` with the SSD's ParameterBindings of every component.

    fmpy's ``set_parameters`` applies a parameter to a component when its name starts with
    the component's path, so each name is ``<component>.<variable>``. Values keep their
    Python type (fmpy's own reader would give strings, and ``"false" != 0.0`` is true).
    """
    from fmpy.ssp.ssd import Parameter, ParameterSet

    names = [c.name for c in system.components]
    for a in names:
        for b in names:
            if a != b and b.startswith(a):
                raise ValueError(f"component names {a!r} and {b!r}: fmpy.ssp would apply "
                                 f"the parameters of {a!r} to {b!r} (prefix match)")
    overrides = overrides or {}
    params = []
    for c in system.components:
        values = {**c.parameters, **overrides.get(c.name, {})}
        for pname, value in values.items():
            typ = ("Boolean" if isinstance(value, bool) else
                   "Integer" if isinstance(value, int) else "Real")
            params.append(Parameter(name=f"{c.name}.{pname}", type=typ, value=value))
    return ParameterSet(name="zpm", parameters=params)


def fmpy_start_compensation(system: SystemDescription) -> dict[str, dict[str, float]]:
    """Plant parameters that give the right initial total momentum under fmpy.ssp.

    fmpy.ssp starts every connector at 0.0, so at the plant's first ``doStep`` its input
    ``h_cmg_B`` is 0, not the CMG's initial momentum ``h0``, and the plant fixes
    ``H_B(t0) = J omega0_BI_B + h_cmg_B = J omega0_BI_B``: 6.5e3 Nms short for Section 4.1,
    forever (only the environment torque changes H). Passing
    ``omega0_BI_B + J^-1 h0`` instead gives ``H_B(t0) = J omega0_BI_B + h0`` exactly; during
    the first step the plant then sees ``omega = omega0 + J^-1 h0`` (the CMG momentum is
    still 0 at its input), an O(h) attitude error like the scheme's one-step lag. Not for a
    master with consistent start values (ours, libcosim).
    """
    plant = system.component("plant").parameters
    cmg = system.component("cmg").parameters
    J = np.empty((3, 3))
    for i, j in ((1, 1), (1, 2), (1, 3), (2, 2), (2, 3), (3, 3)):
        J[i - 1, j - 1] = J[j - 1, i - 1] = float(plant[f"J_B[{i},{j}]"])
    h0 = np.array([float(cmg[f"h0_cmg_B{i}"]) for i in _V])
    w0 = np.array([float(plant[f"omega0_BI_B{i}"]) for i in _V])
    w = w0 + np.linalg.solve(J, h0)
    return {"plant": {f"omega0_BI_B{i}": float(w[k]) for k, i in enumerate(_V)}}


def run_fmpy_ssp(ssp_path: str | Path, stop_time: float, step_size: float,
                 outputs: Sequence[str], series: bool = False,
                 compensate_start: bool = True) -> dict[str, np.ndarray]:
    """Simulate the ``.ssp`` with ``fmpy.ssp.simulate_ssp`` from its start time to
    ``stop_time`` with a fixed ``step_size`` [s].

    The parameters are the SSD's ParameterBindings (:func:`fmpy_parameter_set`); with
    ``compensate_start`` (default) the plant's initial rate is shifted so that the total
    momentum starts right despite fmpy's zero start values (:func:`fmpy_start_compensation`).
    Returns the values after the last step (``series``: after every step; fmpy records no
    value at the start time).
    """
    from fmpy.ssp.simulation import simulate_ssp

    ssp_path = Path(ssp_path)
    system = read_ssd(ssp_path)
    start = system.start_time
    n = grid_steps(start, stop_time, step_size)  # the master's grid, the same checks
    # fmpy advances with ``time += step_size`` while ``time < stop_time``: count its steps
    # first (with h = 0.1 it would make one step too many)
    t, steps = start, 0
    while t < stop_time and steps <= n:
        t += step_size
        steps += 1
    if steps != n:
        raise ValueError(f"step_size = {step_size!r} s: fmpy.ssp's float time accumulation "
                         f"would make {steps} steps to {stop_time!r} s, not {n}; use a step "
                         "that is exact in binary (e.g. 0.5, 0.25, 0.125)")
    overrides = fmpy_start_compensation(system) if compensate_start else None
    pset = fmpy_parameter_set(system, overrides)
    rows = simulate_ssp(str(ssp_path), start_time=start, stop_time=stop_time,
                        step_size=step_size, parameter_set=pset)
    # fmpy advances with time += step_size and records each row at the step's start time
    # with the outputs after the step
    if rows.shape[0] != n:
        raise RuntimeError(f"fmpy.ssp made {rows.shape[0]} steps of {step_size} s, expected "
                           f"{n} (to {stop_time} s)")
    expanded = _expand(outputs, set(rows.dtype.names or ()) - {"time"})
    time = start + step_size * np.arange(1, n + 1)
    sel = slice(None) if series else slice(-1, None)
    cols = {s: rows[s][sel] for ss in expanded.values() for s in ss}
    return _collect(expanded, cols, time[sel])


# ----------------------------------------------------------------------------- libcosim
def to_nanoseconds(seconds: float, what: str = "time", positive: bool = False) -> int:
    """``seconds`` as an integer number of nanoseconds, for libcosim.

    Raises ``ValueError`` naming ``what`` if the value is not finite, is not a whole number
    of nanoseconds (after rounding off float noise), or, with ``positive``, rounds to 0 or
    less: libcosimpy itself would pass ``int(0.5) = 0`` to libcosim.
    """
    if isinstance(seconds, bool) or not isinstance(seconds, int | float | np.floating |
                                                   np.integer):
        raise TypeError(f"{what} = {seconds!r}: expected a number of seconds")
    x = float(seconds)
    if not math.isfinite(x):
        raise ValueError(f"{what} = {seconds!r} s: not finite")
    ns = x * 1e9
    k = round(ns)
    if positive and k <= 0:
        raise ValueError(f"{what} = {seconds!r} s rounds to {k} ns; libcosim needs a positive "
                         "whole number of nanoseconds")
    if abs(ns - k) > 1e-3 + 1e-12 * abs(ns):
        raise ValueError(f"{what} = {seconds!r} s is not a whole number of nanoseconds "
                         f"({ns!r} ns); libcosim counts time in integer nanoseconds")
    return int(k)


def run_libcosim(ssp_path: str | Path, stop_time: float, step_size: float,
                 outputs: Sequence[str], series: bool = False,
                 log_level: str = "WARNING") -> dict[str, np.ndarray]:
    """Simulate the ``.ssp`` with libcosim (``libcosimpy``) from its start time to
    ``stop_time`` with the fixed step ``step_size`` [s] (libcosim's fixed-step algorithm).

    Times are converted with :func:`to_nanoseconds` (the step must be a positive whole
    number of nanoseconds; start and stop whole numbers of them, the horizon whole steps).
    Returns the values at ``stop_time`` (``series``: at every communication point after
    the start; stepping one step at a time from Python).
    """
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    ssp_path = Path(ssp_path)
    system = read_ssd(ssp_path)
    start_ns, stop_ns, step_ns = _grid_ns(system.start_time, stop_time, step_size)
    n = (stop_ns - start_ns) // step_ns
    log_output_level(CosimLogLevel[log_level])
    # libcosim reads the .ssp archive itself (and applies its ParameterBindings)
    ex = CosimExecution.from_ssp_file(str(ssp_path), step_size=step_ns)
    try:
        obs = CosimObserver.create_last_value()
        if not ex.add_observer(obs):
            raise RuntimeError("libcosim: could not add the observer")
        index = {info.name.decode(): info.index for info in ex.slave_infos()}
        variables: dict[str, tuple[int, int, int]] = {}
        for comp, i in index.items():
            for v in ex.slave_variables(i):
                variables[f"{comp}.{v.name.decode()}"] = (i, v.reference, v.type)
        expanded = _expand(outputs, set(variables))
        scalars = [s for ss in expanded.values() for s in ss]

        def read() -> list[float]:
            vals = []
            for s in scalars:
                i, vr, typ = variables[s]
                if typ == CosimVariableType.REAL.value:
                    vals.append(float(obs.last_real_values(i, [vr])[0]))
                elif typ == CosimVariableType.INTEGER.value:
                    vals.append(float(obs.last_integer_values(i, [vr])[0]))
                elif typ == CosimVariableType.BOOLEAN.value:
                    vals.append(float(obs.last_boolean_values(i, [vr])[0]))
                else:
                    raise TypeError(f"{s}: libcosim variable type {typ} not supported")
            return vals

        samples: list[list[float]] = []
        times: list[int] = []
        if series:
            if not ex.step(1):  # the first step also initializes the execution
                raise RuntimeError(_libcosim_error("step 1"))
            # the observer holds no value before initialization; record from t0 + h
            times.append(ex.status().current_time)
            samples.append(read())
            for k in range(1, n):
                if not ex.step(1):
                    raise RuntimeError(_libcosim_error(f"step {k + 1}"))
                times.append(ex.status().current_time)
                samples.append(read())
        else:
            if not ex.simulate_until(stop_ns):
                raise RuntimeError(_libcosim_error(f"simulate_until({stop_ns} ns)"))
            times.append(ex.status().current_time)
            samples.append(read())
        if times[-1] != stop_ns:
            raise RuntimeError(f"libcosim stopped at {times[-1]} ns, expected {stop_ns} ns")
    finally:
        del ex  # frees the FMU instances now, not at some later garbage collection
    table = np.array(samples, dtype=float)
    cols = {s: table[:, j] for j, s in enumerate(scalars)}
    return _collect(expanded, cols, np.array(times, dtype=float) * 1e-9)


def _grid_ns(start_time: float, stop_time: float, step_size: float) -> tuple[int, int, int]:
    """Start, stop and step in whole nanoseconds (libcosim's time), checked."""
    start_ns = to_nanoseconds(start_time, "start_time")
    stop_ns = to_nanoseconds(stop_time, "stop_time")
    step_ns = to_nanoseconds(step_size, "step_size", positive=True)
    if stop_ns <= start_ns:
        raise ValueError(f"stop_time = {stop_time!r} s must be after the start time "
                         f"{start_time!r} s")
    if (stop_ns - start_ns) % step_ns:
        raise ValueError(f"stop_time - start_time = {(stop_ns - start_ns)} ns is not a whole "
                         f"number of steps of {step_ns} ns (step_size = {step_size!r} s)")
    return start_ns, stop_ns, step_ns


def _libcosim_error(what: str) -> str:
    from libcosimpy._internal import get_last_error_message

    return f"libcosim: {what} failed: {get_last_error_message()}"
