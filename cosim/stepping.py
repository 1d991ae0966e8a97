"""The master's stepping algorithm: fixed communication steps on an integer grid.

Each macro step ``[t_k, t_k + h]``, ``t_k = t0 + k h`` (never ``t += h``):

1. *Resolve* the communication point ``t_k``: components are visited in dependency order
   (:attr:`~cosim.wiring.Wiring.resolve_order`); each gets its ``point`` inputs from its
   sources' outputs at ``t_k``.
2. *Record* the chosen variables at ``t_k`` (every ``record.every`` steps and at the end).
3. *Step* the components in :attr:`~cosim.wiring.Wiring.step_order`; just before a
   component steps it gets its ``after-step`` inputs (values its sources produced over this
   step, e.g. a mean rate).

The transfers are raw FMI calls on preallocated ctypes buffers, resolved once per run, so
a step costs only the FMI calls themselves.
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Callable
from typing import Any

from . import signals
from .recording import Recorder
from .slaves import check_log, fail
from .ssp import SSPError
from .wiring import Transfer, Wiring

__all__ = ["grid_steps", "run_steps"]

_CTYPES = {"Real": ctypes.c_double, "Integer": ctypes.c_int, "Boolean": ctypes.c_int}


def grid_steps(t0: float, tf: float, h: float | None) -> int:
    """The number of steps of size ``h`` [s] from ``t0`` to ``tf``; they must fit exactly
    (to 1e-9 relative), as on the grid ``t_k = t0 + k h``."""
    if h is None or not (math.isfinite(h) and h > 0.0):
        raise SSPError(f"step_size = {h!r} s: must be positive and finite")
    if not tf > t0:
        raise SSPError(f"stop_time = {tf!r} s must be after the start time {t0!r} s")
    n = round((tf - t0) / h)
    if n < 1 or abs(t0 + n * h - tf) > 1e-9 * max(1.0, abs(tf)):
        raise SSPError(f"stop_time - start_time = {tf - t0!r} s is not a whole number of "
                       f"steps of {h!r} s")
    return n


def _raw(w: Wiring, tr: Transfer) -> tuple[Any, ...]:
    """A transfer as raw FMI calls on preallocated buffers (no per-step conversions)."""
    src, dst = w.comps[tr.source], w.comps[tr.target]
    n = len(tr.src_vrs)
    return (src, dst, getattr(src.slave.dll, f"fmi2Get{tr.type}"), src.slave.component,
            (ctypes.c_uint * n)(*tr.src_vrs), getattr(dst.slave.dll, f"fmi2Set{tr.type}"),
            dst.slave.component, (ctypes.c_uint * n)(*tr.dst_vrs), n, (_CTYPES[tr.type] * n)())


def _move(transfers: list[tuple[Any, ...]], t: float) -> None:
    for src, dst, get, sc, svr, set_, dc, dvr, n, buf in transfers:
        if get(sc, svr, n, buf) > 1:  # above fmi2Warning
            raise fail(src, t, "reading outputs", "status > fmi2Warning")
        if set_(dc, dvr, n, buf) > 1:
            raise fail(dst, t, f"setting inputs from {src.name}", "status > fmi2Warning")
        if dst.log.errors:  # PythonFMU reports a rejected value only in the log's status
            check_log(dst, t)


def run_steps(w: Wiring, t0: float, h: float, n_steps: int, record: Recorder,
              progress: Callable[[float], None] | None = None) -> None:
    """Advance every component of ``w`` from ``t0`` by ``n_steps`` steps of ``h``."""
    resolve = [_raw(w, tr) for n in w.resolve_order for tr in w.point if tr.target == n]
    stepping = [(w.comps[n], [_raw(w, tr) for tr in w.after if tr.target == n],
                 w.comps[n].slave.dll.fmi2DoStep, w.comps[n].slave.component)
                for n in w.step_order]
    every = record.every
    interrupted = signals._pending  # a list filled by the signal handler (cosim.signals)
    for k in range(n_steps + 1):
        if interrupted:
            signals.check()
        t = t0 + k * h
        _move(resolve, t)
        if k % every == 0 or k == n_steps:
            record.sample(t)
        if k == n_steps:
            break
        for comp, after, do_step, c in stepping:
            if after:
                _move(after, t)
            if do_step(c, t, h, 1) > 1:  # above fmi2Warning
                raise fail(comp, t, f"doStep(h = {h:g} s)", "status > fmi2Warning")
        if progress is not None:
            progress(t + h)
