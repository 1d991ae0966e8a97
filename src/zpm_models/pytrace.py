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

:class:`Dual` carries a traced value and its directional derivative (forward-mode
automatic differentiation): a kernel called on duals records, beside its own operations,
those of its derivative along the chosen direction, so one straight-line function returns a
law and its exact rate (the guidance's ``u_cmd_dot_B``, :meth:`GuidanceController.rate_program
<zpm_models.guidance.GuidanceController.rate_program>`). Products and sums with an exact
zero or one are not written (``x * 1.0`` is ``x``; a derivative that is the constant zero
stays out of the code).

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

__all__ = ["Dual", "Recorder", "Traced", "compile_kernel", "flatten", "is_traced"]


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
        if isinstance(x, Dual):
            raise TypeError(f"{x.name}: a dual number in a float operation (use its .v, .d)")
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
        """A line calling ``f`` (run on floats at run time) on ``args``; on duals, ``f``'s
        value and its derivative by the chain rule (:data:`_DERIVATIVES`)."""
        if any(isinstance(a, Dual) for a in args):
            rule = _DERIVATIVES.get(f)
            if rule is None:
                raise TypeError(f"{getattr(f, '__name__', f)!r}: no derivative rule for a "
                                "dual argument")
            vals = [a.v if isinstance(a, Dual) else a for a in args]
            ders = [a.d if isinstance(a, Dual) else 0.0 for a in args]
            y = self.call(f, *vals)
            return Dual(y, rule(self, y, vals, ders))
        return self.emit(self.bind(f) + "(" + ", ".join("{}" for _ in args) + ")", *args)

    def select(self, cond: Traced, a: Any, b: Any) -> Traced:
        """``a if cond else b`` (both already computed, as in the kernel); of duals, the
        value and the derivative of the branch taken."""
        if isinstance(a, Dual) or isinstance(b, Dual):
            a, b = Dual.lift(a), Dual.lift(b)
            return Dual(self.select(cond, a.v, b.v), self.select(cond, a.d, b.d))
        if a is b:
            return a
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


def _is_const(x: Any, c: float) -> bool:
    """``x`` is the number ``c`` at trace time (not a traced value)."""
    return isinstance(x, float | int) and not isinstance(x, bool) and x == c


def _plus(a: Any, b: Any) -> Any:
    if _is_const(b, 0.0):
        return a
    return b if _is_const(a, 0.0) else a + b


def _minus(a: Any, b: Any) -> Any:
    if _is_const(b, 0.0):
        return a
    return -b if _is_const(a, 0.0) else a - b


def _times(a: Any, b: Any) -> Any:
    if _is_const(a, 0.0) or _is_const(b, 0.0):
        return 0.0
    if _is_const(a, 1.0):
        return b
    return a if _is_const(b, 1.0) else a * b


class Dual(Traced):
    """``v + d eps`` with ``eps^2 = 0``: a value and its derivative along one direction, each
    a :class:`Traced` value or a Python number. Arithmetic and the elementary functions
    (through :meth:`Recorder.call`) follow the chain rule; comparisons compare values."""

    __slots__ = ("d", "v")

    def __init__(self, v: Any, d: Any = 0.0) -> None:
        rec = next((x.rec for x in (v, d) if isinstance(x, Traced)), None)
        super().__init__(f"dual({getattr(v, 'name', v)}, {getattr(d, 'name', d)})", rec)
        self.v = v
        self.d = d

    @staticmethod
    def lift(x: Any) -> Dual:
        """``x`` as a dual: itself, or a value of derivative zero."""
        return x if isinstance(x, Dual) else Dual(x, 0.0)

    def __add__(self, o: Any) -> Dual:
        o = Dual.lift(o)
        return Dual(_plus(self.v, o.v), _plus(self.d, o.d))

    def __radd__(self, o: Any) -> Dual:
        o = Dual.lift(o)
        return Dual(_plus(o.v, self.v), _plus(o.d, self.d))

    def __sub__(self, o: Any) -> Dual:
        o = Dual.lift(o)
        return Dual(_minus(self.v, o.v), _minus(self.d, o.d))

    def __rsub__(self, o: Any) -> Dual:
        return Dual.lift(o).__sub__(self)

    def __mul__(self, o: Any) -> Dual:
        o = Dual.lift(o)
        return Dual(_times(self.v, o.v), _plus(_times(self.d, o.v), _times(self.v, o.d)))

    def __rmul__(self, o: Any) -> Dual:
        return Dual.lift(o).__mul__(self)

    def __truediv__(self, o: Any) -> Dual:
        o = Dual.lift(o)
        q = self.v / o.v
        if _is_const(o.d, 0.0):
            return Dual(q, 0.0 if _is_const(self.d, 0.0) else self.d / o.v)
        return Dual(q, _minus(self.d, _times(q, o.d)) / o.v)  # (a' - q b') / b

    def __rtruediv__(self, o: Any) -> Dual:
        return Dual.lift(o).__truediv__(self)

    def __pow__(self, p: Any) -> Dual:
        if isinstance(p, Traced):
            raise TypeError(f"{self.name} ** {p.name}: only a constant exponent is supported")
        y = self.v ** p
        if _is_const(self.d, 0.0):
            return Dual(y, 0.0)
        if _is_const(p, 2):  # 2 v v'
            return Dual(y, _times(2.0 * self.v, self.d))
        return Dual(y, _times(p * self.v ** (p - 1), self.d))

    def __rpow__(self, o: Any) -> Dual:
        raise TypeError(f"{o!r} ** {self.name}: a dual exponent is not supported")

    def __neg__(self) -> Dual:
        return Dual(-self.v, 0.0 if _is_const(self.d, 0.0) else -self.d)

    def __pos__(self) -> Dual:
        return self

    def __abs__(self) -> Dual:
        if _is_const(self.d, 0.0):
            return Dual(abs(self.v), 0.0)
        neg = self.v < 0.0
        return Dual(abs(self.v), self.rec.select(neg, -self.d, self.d))

    def __gt__(self, o: Any) -> Any:
        return self.v > Dual.lift(o).v

    def __ge__(self, o: Any) -> Any:
        return self.v >= Dual.lift(o).v

    def __lt__(self, o: Any) -> Any:
        return self.v < Dual.lift(o).v

    def __le__(self, o: Any) -> Any:
        return self.v <= Dual.lift(o).v


def _d_norm3(rec: Recorder, y: Any, v: list[Any], d: list[Any]) -> Any:
    return _plus(_plus(_times(v[0], d[0]), _times(v[1], d[1])), _times(v[2], d[2])) / y


def _d_atan2(rec: Recorder, y: Any, v: list[Any], d: list[Any]) -> Any:
    (yv, xv), (yd, xd) = v, d
    return _minus(_times(xv, yd), _times(yv, xd)) / (xv * xv + yv * yv)


# f -> derivative of y = f(*v) along d: the functions the kernels call through
# zpm_models.elementary
_DERIVATIVES: dict[Any, Callable[[Recorder, Any, list[Any], list[Any]], Any]] = {
    math.sqrt: lambda rec, y, v, d: _times(0.5 / y, d[0]),
    math.sin: lambda rec, y, v, d: _times(rec.call(math.cos, v[0]), d[0]),
    math.cos: lambda rec, y, v, d: _times(-rec.call(math.sin, v[0]), d[0]),
    math.exp: lambda rec, y, v, d: _times(y, d[0]),
    math.atan2: _d_atan2,
}


def _register_norm3() -> None:
    from .elementary import norm3

    _DERIVATIVES[norm3] = _d_norm3


_register_norm3()
