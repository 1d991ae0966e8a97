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
a step costs only the FMI calls themselves; transfers are merged: one get per source into
a buffer, one set per target, and a source is read again within a phase only when inputs
set since that its outputs depend on (:func:`_merged`).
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

__all__ = ["direct_dependencies", "grid_steps", "run_steps"]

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
    """Read outputs of one source into a buffer (one FMI call)."""


class _Copy(tuple):
    """Copy a slice of a source's buffer into a target's input buffer (no FMI call)."""


def _bare(slave: Any, name: str) -> tuple[Callable[..., int], Any, Any]:
    """``(function, instance, int -> size_t)`` for calling ``name`` of ``slave``'s library.

    fmpy's function objects check and convert every argument against their ``argtypes``
    (a good part of a transfer's cost, 15 calls a step); the same function as a bare
    pointer (``restype`` int, no ``argtypes``) takes the ctypes objects the op holds as
    they are: the instance as a ``c_void_p``, the count as a ``c_size_t``. A slave without
    a C library (the Python backend) keeps its callables."""
    fn = getattr(slave.dll, name)
    if not isinstance(fn, ctypes._CFuncPtr):
        return fn, slave.component, int
    bare = ctypes.CFUNCTYPE(ctypes.c_int)(ctypes.cast(fn, ctypes.c_void_p).value)
    return bare, ctypes.c_void_p(slave.component), ctypes.c_size_t


def _get_op(w: Wiring, source: str, typ: str, vrs: list[int], buf: Any = None) -> _Get:
    src = w.comps[source]
    n = len(vrs)
    fn, inst, size = _bare(src.slave, f"fmi2Get{typ}")
    return _Get((src, fn, inst, (ctypes.c_uint * n)(*vrs), n,
                 (_CTYPES[typ] * n)() if buf is None else buf, size(n)))


def _set_op(w: Wiring, trs: list[Transfer], dst_vrs: list[int], buf: Any) -> tuple[Any, ...]:
    dst = w.comps[trs[0].target]
    n = len(dst_vrs)
    fn, inst, size = _bare(dst.slave, f"fmi2Set{trs[0].type}")
    return (", ".join(dict.fromkeys(tr.source for tr in trs)), dst, fn, inst,
            (ctypes.c_uint * n)(*dst_vrs), n, size(n), buf)


def _view(buf: Any, typ: str, start: int, n: int) -> Any:
    """``buf[start:start + n]`` as a ctypes array sharing its memory."""
    return (_CTYPES[typ] * n).from_buffer(buf, start * ctypes.sizeof(_CTYPES[typ]))


def _groups(transfers: list[Transfer]) -> list[list[Transfer]]:
    """Consecutive transfers into the same target (and type): one set each. A component
    that feeds itself keeps one set per transfer (its later reads follow its own sets)."""
    out: list[list[Transfer]] = []
    for tr in transfers:
        g = out[-1] if out else None
        if g and (g[0].target, g[0].type) == (tr.target, tr.type) and \
                tr.source != tr.target and g[0].source != g[0].target:
            g.append(tr)
        else:
            out.append([tr])
    return out


def direct_dependencies(md: Any) -> dict[int, frozenset[int] | None]:
    """Output value reference -> the value references of the inputs it depends on directly
    (``ModelStructure/Outputs``); None where the model description lists none (the output
    may then depend on every input, FMI 2.0 section 2.2.8)."""
    return {u.variable.valueReference: None if u.dependencies is None else
            frozenset(v.valueReference for v in u.dependencies) for u in md.outputs}


def _reads_depend_on(deps: dict[int, frozenset[int] | None], reads: list[int],
                     inputs: set[int]) -> bool:
    """Whether any of ``reads`` may change when ``inputs`` are set (a variable that is no
    declared output is assumed to)."""
    for vr in reads:
        d = deps.get(vr)
        if d is None or not d.isdisjoint(inputs):
            return True
    return False


def _merged(w: Wiring, transfers: list[Transfer]) -> list[tuple[Any, ...]]:
    """The transfers of one phase, in their order, as few FMI calls: one get per source (and
    type) into a buffer, one set per target from its own input buffer, filled from the
    sources' buffers by memory copies (a lone transfer sets straight from a view of its
    source's buffer). A source is read again only after one of its own inputs was set since
    its last read that one of the values read depends on directly, as its model description
    declares (:func:`direct_dependencies`), so every input gets exactly the value the
    one-get-and-set-per-transfer sequence gives it."""
    union: dict[tuple[str, str], list[int]] = {}
    for tr in transfers:
        vrs = union.setdefault((tr.source, tr.type), [])
        vrs.extend(v for v in tr.src_vrs if v not in vrs)
    gets = {key: _get_op(w, *key, vrs) for key, vrs in union.items()}
    ops: list[tuple[Any, ...]] = []
    fresh: set[tuple[str, str]] = set()
    for group in _groups(transfers):
        typ = group[0].type
        size = ctypes.sizeof(_CTYPES[typ])
        inbuf = (_CTYPES[typ] * sum(len(tr.dst_vrs) for tr in group))()
        dst_vrs: list[int] = []
        for tr in group:
            key = (tr.source, typ)
            pos = [union[key].index(v) for v in tr.src_vrs]
            order = sorted(range(len(pos)), key=pos.__getitem__)
            p0, n, at = pos[order[0]], len(pos), len(dst_vrs)
            if [pos[i] for i in order] == list(range(p0, p0 + n)):  # a run of the buffer
                if key not in fresh:
                    ops.append(gets[key])
                    fresh.add(key)
                src_buf = gets[key][5]
                if len(group) == 1:
                    inbuf = _view(src_buf, typ, p0, n)
                else:
                    # byte views of both buffers: a slice assignment copies in C, without
                    # the foreign call of ctypes.memmove
                    ops.append(_Copy((memoryview(inbuf).cast("B")[at * size:(at + n) * size],
                                      memoryview(src_buf).cast("B")[p0 * size:(p0 + n) * size])))
                dst_vrs += [tr.dst_vrs[i] for i in order]
            else:  # repeated or scattered references: a read of its own, into place
                ops.append(_get_op(w, tr.source, typ, tr.src_vrs, _view(inbuf, typ, at, n)))
                dst_vrs += tr.dst_vrs
        ops.append(_set_op(w, group, dst_vrs, inbuf))
        target, inputs = group[0].target, set(dst_vrs)
        if any(k[0] == target for k in fresh):
            deps = direct_dependencies(w.comps[target].md)
            fresh = {k for k in fresh
                     if k[0] != target or not _reads_depend_on(deps, union[k], inputs)}
    return ops


def _move(ops: list[tuple[Any, ...]], t: float) -> None:
    for op in ops:
        kind = type(op)
        if kind is _Copy:
            op[0][:] = op[1]
        elif kind is _Get:
            src, get, sc, svr, _, buf, n = op
            if get(sc, svr, n, buf) > 1:  # above fmi2Warning
                raise fail(src, t, "reading outputs", "status > fmi2Warning")
        else:
            names, dst, set_, dc, dvr, _, n, buf = op
            if set_(dc, dvr, n, buf) > 1:
                raise fail(dst, t, f"setting inputs from {names}", "status > fmi2Warning")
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
