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
a step costs only the FMI calls themselves; reads are merged, one get per source into one
buffer that the sets read through offsets (:func:`_merged`).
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


class _Get(tuple):
    """Read all the outputs of one source a phase needs into one buffer (one FMI call)."""


def _get_op(w: Wiring, source: str, typ: str, vrs: list[int]) -> _Get:
    src = w.comps[source]
    n = len(vrs)
    return _Get((src, getattr(src.slave.dll, f"fmi2Get{typ}"), src.slave.component,
                 (ctypes.c_uint * n)(*vrs), n, (_CTYPES[typ] * n)()))


def _set_op(w: Wiring, tr: Transfer, dst_vrs: list[int], view: Any) -> tuple[Any, ...]:
    src, dst = w.comps[tr.source], w.comps[tr.target]
    n = len(dst_vrs)
    return (src, dst, getattr(dst.slave.dll, f"fmi2Set{tr.type}"), dst.slave.component,
            (ctypes.c_uint * n)(*dst_vrs), n, view)


def _merged(w: Wiring, transfers: list[Transfer]) -> list[tuple[Any, ...]]:
    """The transfers of one phase, in their order, as FMI calls with merged reads: one get
    per source (and type) into a buffer, each set from its slice of that buffer (a ctypes
    view, no copy). A source is read again only after one of its own inputs was set since
    its last read (its outputs may depend on them), so every set sends exactly the values
    the one-get-per-transfer sequence would."""
    union: dict[tuple[str, str], list[int]] = {}
    for tr in transfers:
        vrs = union.setdefault((tr.source, tr.type), [])
        vrs.extend(v for v in tr.src_vrs if v not in vrs)
    gets = {key: _get_op(w, *key, vrs) for key, vrs in union.items()}
    ops: list[tuple[Any, ...]] = []
    fresh: set[tuple[str, str]] = set()
    for tr in transfers:
        key = (tr.source, tr.type)
        pos = [union[key].index(v) for v in tr.src_vrs]
        order = sorted(range(len(pos)), key=pos.__getitem__)
        p0 = pos[order[0]]
        if [pos[i] for i in order] == list(range(p0, p0 + len(pos))):  # a run of the buffer
            if key not in fresh:
                ops.append(gets[key])
                fresh.add(key)
            get = gets[key]
            view = (_CTYPES[tr.type] * len(pos)).from_buffer(get[5], p0 * ctypes.sizeof(
                _CTYPES[tr.type]))
            ops.append(_set_op(w, tr, [tr.dst_vrs[i] for i in order], view))
        else:  # repeated or scattered references: a read of its own
            own = _get_op(w, tr.source, tr.type, tr.src_vrs)
            ops += [own, _set_op(w, tr, tr.dst_vrs, own[5])]
        fresh = {k for k in fresh if k[0] != tr.target}
    return ops


def _move(ops: list[tuple[Any, ...]], t: float) -> None:
    for op in ops:
        if type(op) is _Get:
            src, get, sc, svr, n, buf = op
            if get(sc, svr, n, buf) > 1:  # above fmi2Warning
                raise fail(src, t, "reading outputs", "status > fmi2Warning")
        else:
            src, dst, set_, dc, dvr, n, buf = op
            if set_(dc, dvr, n, buf) > 1:
                raise fail(dst, t, f"setting inputs from {src.name}", "status > fmi2Warning")
            if dst.log.errors:  # PythonFMU reports a rejected value only in the log's status
                check_log(dst, t)


def run_steps(w: Wiring, t0: float, h: float, n_steps: int, record: Recorder,
              progress: Callable[[float], None] | None = None) -> None:
    """Advance every component of ``w`` from ``t0`` by ``n_steps`` steps of ``h``."""
    resolve = _merged(w, [tr for n in w.resolve_order for tr in w.point if tr.target == n])
    stepping = [(w.comps[n], _merged(w, [tr for tr in w.after if tr.target == n]),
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
