"""Straight-line Python from a trace of a kernel: the kernels' float hot path without calls.

A kernel of :mod:`zpm_models` called on :class:`Traced` arguments records every arithmetic
operation, comparison, elementary function and ``if_else`` it performs, in order, as one line
of Python each (``t12 = t7 * t3``); :class:`Recorder` keeps the lines and turns them into a
function with :meth:`Recorder.compile`, after dropping the lines no output needs, writing
a repeated line once and a value used once into its user's expression. The generated code
performs on floats exactly the operations the kernel performs, in the same order and with
the same constants (``repr`` round-trips), so its results are the kernel's bit for bit
(tests/test_kernels.py); only the Python overhead goes (function calls, tuple packing,
attribute look-ups, type dispatch in :mod:`zpm_models.elementary`). The plant, CMG and
environment FMUs use it for their RK4 stages and outputs (``fmu_common.rk4_program``,
:func:`compile_kernel`), traced once per instantiation (a few ms).

Rules a traced kernel follows anyway (they are the kernels' rules for CasADi): no truth value
of a data-dependent quantity (branch with :func:`~zpm_models.elementary.if_else`), no
division that only a branch protects. Parameters passed as Python numbers are constants of
the trace (folded at trace time, exactly as they would be computed at run time).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterable, Sequence
from typing import Any

from .elementary import Traced

_MAX_DEPTH = 40  # of inlined parentheses (CPython's parser allows 200)

__all__ = ["Recorder", "Traced", "compile_kernel", "flatten", "is_traced"]


def is_traced(x: Any) -> bool:
    """True for a :class:`Traced` value."""
    return isinstance(x, Traced)


def flatten(x: Any) -> list[Any]:
    """The leaves of nested tuples/lists (a kernel's outputs) in order."""
    if isinstance(x, tuple | list):
        return [y for item in x for y in flatten(item)]
    return [x]


class Recorder:
    """The lines of one trace and the names they define."""

    def __init__(self, prefix: str = "t", scope: dict[str, Any] | None = None) -> None:
        self.lines: list[tuple[str, str, tuple[str, ...]]] = []  # (target, code, uses)
        self.scope: dict[str, Any] = {} if scope is None else scope
        self.prefix = prefix  # of the names this recorder defines
        self._consts: dict[int, str] = {}
        self._seen: dict[str, str] = {}  # code -> name: pure lines, computed once
        self._k = 0

    def var(self, name: str) -> Traced:
        """An input of the generated code (a parameter or a local set before the trace)."""
        return Traced(name, self)

    def _src(self, x: Any) -> tuple[str, tuple[str, ...]]:
        if isinstance(x, Traced):
            if x.rec is not self:
                raise ValueError(f"{x.name}: traced by another recorder")
            return x.name, (x.name,)
        if isinstance(x, bool | int) or (isinstance(x, float) and math.isfinite(x)):
            r = repr(x)
            return (f"({r})" if r.startswith("-") else r), ()  # -2.0 ** t is -(2.0 ** t)
        if isinstance(x, float | complex):  # inf, nan: bound by name
            return self.bind(x), ()
        raise TypeError(f"cannot trace a constant of type {type(x).__name__}: {x!r}")

    def bind(self, obj: Any) -> str:
        """Name of ``obj`` (a function or constant) in the generated code's globals."""
        key = id(obj)
        if key not in self._consts:
            name = f"_{self.prefix}g{len(self._consts)}"
            self._consts[key] = name
            self.scope[name] = obj
        return self._consts[key]

    def emit(self, fmt: str, *args: Any) -> Traced:
        """A new line ``t = fmt.format(args)``; returns ``t``. A line equal to an earlier one
        is not repeated (every line is a pure function of its operands: same bits)."""
        srcs = [self._src(a) for a in args]
        code = fmt.format(*(s for s, _ in srcs))
        name = self._seen.get(code)
        if name is None:
            name = self._seen[code] = f"{self.prefix}{self._k}"
            self._k += 1
            self.lines.append((name, code, tuple(u for _, us in srcs for u in us)))
        return Traced(name, self)

    def call(self, f: Callable[..., Any], *args: Any) -> Traced:
        """A line calling ``f`` (run on floats at run time) on ``args``."""
        return self.emit(self.bind(f) + "(" + ", ".join("{}" for _ in args) + ")", *args)

    def select(self, cond: Traced, a: Any, b: Any) -> Traced:
        """``a if cond else b`` (both already computed, as in the kernel)."""
        return self.emit("{} if {} else {}", a, cond, b)

    def src(self, x: Any) -> str:
        """Source text of a traced value or constant."""
        return self._src(x)[0]

    def body(self, outputs: Iterable[Any], keep: Iterable[str] = ()) -> list[str]:
        """The lines needed for ``outputs`` (and the names in ``keep``), in order; a value
        used once is written into its user's expression (in parentheses: the same
        operations in the same order, minus a store and a load), up to a nesting depth."""
        need = {x.name for x in outputs if isinstance(x, Traced)} | set(keep)
        kept = []
        for line in reversed(self.lines):
            if line[0] in need:
                need.update(line[2])
                kept.append(line)
        kept.reverse()
        uses: dict[str, int] = {}
        for _, _, us in kept:
            for u in us:
                uses[u] = uses.get(u, 0) + 1
        pinned = {x.name for x in outputs if isinstance(x, Traced)} | set(keep)
        inline: dict[str, tuple[str, int]] = {}  # name -> (expression, nesting depth)
        out: list[str] = []
        for target, code, us in kept:
            depth = 0
            for u in set(us) & inline.keys():
                expr, d = inline.pop(u)
                code = re.sub(rf"\b{u}\b", lambda _m, e=expr: f"({e})", code)
                depth = max(depth, d + 1)
            if uses.get(target) == 1 and target not in pinned and depth < _MAX_DEPTH:
                inline[target] = (code, depth)
            else:
                out.append(f"{target} = {code}")
        return out

    def compile(self, name: str, params: Sequence[str], body: Sequence[str],
                returns: str) -> Callable[..., Any]:
        """``def name(*params): body; return returns`` in this recorder's scope."""
        src = "\n    ".join([f"def {name}({', '.join(params)}):", *body, f"return {returns}"])
        exec(compile(src, f"<traced {name}>", "exec"), self.scope)
        fn = self.scope[name]
        fn.source = src
        return fn


def compile_kernel(f: Callable[..., Any], n_args: int, name: str = "kernel"
                   ) -> Callable[..., tuple[Any, ...]]:
    """``f`` (flat float arguments, nested tuple result) as one generated function of
    ``n_args`` floats returning the flat tuple of its outputs, bit for bit ``f``'s."""
    rec = Recorder()
    xs = [rec.var(f"x{i}") for i in range(n_args)]
    out = flatten(f(*xs))
    return rec.compile(name, [x.name for x in xs], rec.body(out),
                       "(" + "".join(rec.src(o) + ", " for o in out) + ")")
