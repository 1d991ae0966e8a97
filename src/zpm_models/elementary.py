"""Elementary functions chosen from the argument's type, so that one kernel runs on three
kinds of number:

* ``float`` (and ``int``, numpy scalars): :mod:`math`, the FMU hot path;
* ``complex``: :mod:`cmath`, for exact derivatives by complex step (``f'(x) =
  Im f(x + i h) / h``); comparisons use the real part;
* numpy arrays: numpy's ufuncs, element by element, to evaluate a kernel at many points
  at once (``NominalTrajectory.sample_many``);
* CasADi ``SX``/``MX``/``DM``: :mod:`casadi`, for planning and code generation. CasADi is
  imported only when a symbol is met, so the FMUs never load it;
* :class:`~zpm_models.pytrace.Traced`: a record of the float operations, compiled to
  straight-line Python for the FMUs' hot path (:mod:`zpm_models.pytrace`).

The kernels of :mod:`zpm_models` call these functions (and :mod:`zpm_models.vec3`) instead of
:mod:`math`, and express every data-dependent branch with :func:`if_else` and the comparison
and logic functions here, which a symbolic trace can follow: with a Python ``bool`` condition
:func:`if_else` returns one of its (already computed) arguments, with a symbolic one it
returns ``casadi.if_else``. Both arguments are always evaluated, so a branch that must not
divide by zero guards its denominator itself.
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["Traced", "atan2", "cos", "exp", "fabs", "fmax", "ge", "gt", "if_else", "is_symbolic",
           "logic_and", "logic_or", "norm3", "sin", "sqrt"]

_REAL = (float, int)
_SAFE_LO, _SAFE_HI = 1e-290, 1e290  # x^2 + y^2 + z^2 neither under- nor overflows here


def _casadi() -> Any:
    import casadi

    return casadi


class Traced:
    """A value in a trace (:mod:`zpm_models.pytrace`): the name of a local variable of the
    generated code; ``rec`` is its ``pytrace.Recorder``."""

    __slots__ = ("name", "rec")

    def __init__(self, name: str, rec: Any) -> None:
        self.name = name
        self.rec = rec

    def __neg__(self) -> Traced:
        return self.rec.emit("-{}", self)

    def __pos__(self) -> Traced:
        return self.rec.emit("+{}", self)

    def __abs__(self) -> Traced:
        return self.rec.emit("abs({})", self)

    def __bool__(self) -> bool:
        raise TypeError(f"{self.name}: a traced value has no truth value; branch with "
                        "zpm_models.elementary.if_else")

    def __repr__(self) -> str:
        return f"Traced({self.name})"


def _traced_op(op: str, reflected: bool) -> Callable[[Traced, Any], Traced]:
    # one line per operation, operands in the expression's order (``2.0 - t``: reflected);
    # == stays identity: the kernels compare data only through gt/ge
    if reflected:
        return lambda self, o: self.rec.emit(f"{{}} {op} {{}}", o, self)
    return lambda self, o: self.rec.emit(f"{{}} {op} {{}}", self, o)


for _name, _op in (("add", "+"), ("sub", "-"), ("mul", "*"), ("truediv", "/"), ("pow", "**")):
    setattr(Traced, f"__{_name}__", _traced_op(_op, False))
    setattr(Traced, f"__r{_name}__", _traced_op(_op, True))
for _name, _op in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<=")):
    setattr(Traced, f"__{_name}__", _traced_op(_op, False))


def is_symbolic(x: Any) -> bool:
    """True for a CasADi expression (``SX``, ``MX``, ``DM``)."""
    return type(x).__module__.startswith("casadi")


def _unary(name: str, doc: str) -> Callable[[Any], Any]:
    """The function ``name`` of math, cmath, numpy or casadi, chosen by the argument's type."""
    real, cplx, arr = getattr(math, name), getattr(cmath, name), getattr(np, name)

    def f(x: Any) -> Any:
        if isinstance(x, _REAL):
            return real(x)
        if isinstance(x, complex):
            return cplx(x)
        if isinstance(x, np.ndarray):
            return arr(x)
        if isinstance(x, Traced):
            return x.rec.call(real, x)
        return getattr(_casadi(), name)(x)

    f.__name__ = f.__qualname__ = name
    f.__doc__ = doc
    return f


sqrt = _unary("sqrt", "Square root (principal branch for complex).")
sin = _unary("sin", "Sine.")
cos = _unary("cos", "Cosine.")
exp = _unary("exp", "Exponential.")


def atan2(y: Any, x: Any) -> Any:
    """Four-quadrant arctangent. Complex arguments get its first-order expansion
    ``atan2(Re y, Re x) + i (Re x Im y - Re y Im x) / (Re x^2 + Re y^2)``, all a complex step
    with a tiny imaginary part needs."""
    if isinstance(y, _REAL) and isinstance(x, _REAL):
        return math.atan2(y, x)
    if isinstance(y, complex) or isinstance(x, complex):
        yc, xc = complex(y), complex(x)
        d = (xc.real * yc.imag - yc.real * xc.imag) / (xc.real ** 2 + yc.real ** 2)
        return complex(math.atan2(yc.real, xc.real), d)
    if isinstance(y, np.ndarray) or isinstance(x, np.ndarray):
        return np.arctan2(y, x)
    if isinstance(y, Traced) or isinstance(x, Traced):
        return (y if isinstance(y, Traced) else x).rec.call(math.atan2, y, x)
    return _casadi().atan2(y, x)


def fabs(x: Any) -> Any:
    """Absolute value; for complex the analytic ``x sign(Re x)`` (complex step), not the
    modulus."""
    if isinstance(x, _REAL):
        return abs(x)
    if isinstance(x, complex):
        return -x if x.real < 0.0 else x
    if isinstance(x, np.ndarray):
        return np.abs(x)
    if isinstance(x, Traced):
        return abs(x)
    return _casadi().fabs(x)


def gt(a: Any, b: Any) -> Any:
    """``a > b`` (real parts for complex; symbolic for CasADi)."""
    try:
        return a > b
    except TypeError:  # complex
        return complex(a).real > complex(b).real


def ge(a: Any, b: Any) -> Any:
    """``a >= b`` (real parts for complex; symbolic for CasADi)."""
    try:
        return a >= b
    except TypeError:  # complex
        return complex(a).real >= complex(b).real


def _logic(a: Any, b: Any, absorbing: bool, name: str) -> Any:
    if a is absorbing or b is absorbing:  # identity tests first: the float hot path
        return absorbing
    if a is (not absorbing) and b is (not absorbing):
        return not absorbing
    if is_symbolic(a) or is_symbolic(b):
        return getattr(_casadi(), name)(a, b)
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return getattr(np, name.replace("logic_", "logical_"))(a, b)
    if isinstance(a, Traced) or isinstance(b, Traced):  # operands are Python bools at run time
        op = " or " if absorbing else " and "
        return (a if isinstance(a, Traced) else b).rec.emit("({}" + op + "{})", a, b)
    return absorbing if absorbing in (bool(a), bool(b)) else not absorbing


def logic_and(a: Any, b: Any) -> Any:
    """``a and b`` of two conditions (Python or numpy bools, or CasADi expressions)."""
    return _logic(a, b, False, "logic_and")


def logic_or(a: Any, b: Any) -> Any:
    """``a or b`` of two conditions (Python or numpy bools, or CasADi expressions)."""
    return _logic(a, b, True, "logic_or")


def if_else(cond: Any, a: Any, b: Any) -> Any:
    """``a if cond else b``; ``a`` and ``b`` may be numbers or tuples of numbers.

    A Python (or numpy) bool selects without arithmetic, so the result is ``a`` or ``b`` bit
    for bit; a boolean array gives ``numpy.where`` and a CasADi condition ``casadi.if_else``,
    element by element for tuples."""
    if cond is True:
        return a
    if isinstance(cond, np.ndarray) and cond.ndim:
        if isinstance(a, tuple):
            return tuple(np.where(cond, x, y) for x, y in zip(a, b, strict=True))
        return np.where(cond, a, b)
    if isinstance(cond, Traced):
        if isinstance(a, tuple):
            return tuple(cond.rec.select(cond, x, y) for x, y in zip(a, b, strict=True))
        return cond.rec.select(cond, a, b)
    if cond is False or not is_symbolic(cond):
        return a if cond else b
    ca = _casadi()
    if isinstance(a, tuple):
        return tuple(ca.if_else(cond, x, y) for x, y in zip(a, b, strict=True))
    return ca.if_else(cond, a, b)


def fmax(a: Any, b: Any) -> Any:
    """``max(a, b)`` (by real part for complex)."""
    if is_symbolic(a) or is_symbolic(b):
        return _casadi().fmax(a, b)
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.fmax(a, b)
    if isinstance(a, Traced) or isinstance(b, Traced):
        rec = (a if isinstance(a, Traced) else b).rec
        return rec.select(a >= b, a, b)
    return a if ge(a, b) else b


def norm3(x: Any, y: Any, z: Any) -> Any:
    """``sqrt(x^2 + y^2 + z^2)`` that neither overflows nor underflows for floats.

    In the usual range the plain formula (bit for bit what the models computed before);
    outside it ``math.hypot``, which scales first: a 1e155 vector has norm 1.7e155, not inf
    (issue 15 item 6). Complex: the analytic ``sqrt(x x + y y + z z)`` (no conjugation, for
    the complex step); arrays and symbols: the plain formula."""
    s = x * x + y * y + z * z
    if isinstance(s, _REAL):
        if _SAFE_LO < s < _SAFE_HI or s == 0.0:
            return math.sqrt(s)
        return math.hypot(x, y, z)
    if isinstance(s, Traced):  # this function on the floats at run time (s is dropped)
        return s.rec.call(norm3, x, y, z)
    return sqrt(s)
