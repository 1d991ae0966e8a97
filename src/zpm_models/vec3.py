"""3-vector algebra on plain Python numbers, for the per-step hot path of the guidance.

Vectors are 3-tuples, matrices are three rows (``M.tolist()``); entries may be real or
complex (the complex step of ``GuidanceController.command_and_rate``). On three elements
Python arithmetic is several times faster than numpy's per-call overhead, which dominated
the co-simulation step (see benchmarks/bench_cosim.py). Frames are the caller's: these are
component operations only.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["Mat", "Vec", "add", "cross", "dot", "lin", "mtv", "mv", "rows", "scale", "sub",
           "xyz"]

Vec = tuple[Any, Any, Any]
Mat = Any  # three rows of three numbers


def xyz(v: Any) -> Vec:
    """The components of a 3-vector (array, list or tuple) as Python numbers."""
    if isinstance(v, np.ndarray):
        a, b, c = v.tolist()
        return a, b, c
    return v[0], v[1], v[2]


def rows(M: Any) -> Mat:
    """A 3x3 matrix as rows of Python numbers."""
    return M.tolist() if isinstance(M, np.ndarray) else M


def mv(M: Mat, v: Vec) -> Vec:
    """``M v``."""
    (a, b, c), (d, e, f), (g, h, i) = M
    x, y, z = v
    return a * x + b * y + c * z, d * x + e * y + f * z, g * x + h * y + i * z


def mtv(M: Mat, v: Vec) -> Vec:
    """``M^T v``."""
    (a, b, c), (d, e, f), (g, h, i) = M
    x, y, z = v
    return a * x + d * y + g * z, b * x + e * y + h * z, c * x + f * y + i * z


def cross(a: Vec, b: Vec) -> Vec:
    """``a x b``."""
    a1, a2, a3 = a
    b1, b2, b3 = b
    return a2 * b3 - a3 * b2, a3 * b1 - a1 * b3, a1 * b2 - a2 * b1


def dot(a: Vec, b: Vec) -> Any:
    """``a . b`` (no conjugation: analytic in complex arguments)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def add(a: Vec, b: Vec) -> Vec:
    """``a + b``."""
    return a[0] + b[0], a[1] + b[1], a[2] + b[2]


def sub(a: Vec, b: Vec) -> Vec:
    """``a - b``."""
    return a[0] - b[0], a[1] - b[1], a[2] - b[2]


def scale(k: Any, a: Vec) -> Vec:
    """``k a``."""
    return k * a[0], k * a[1], k * a[2]


def lin(p: Any, a: Vec, q: Any, b: Vec) -> Vec:
    """``p a + q b``."""
    return p * a[0] + q * b[0], p * a[1] + q * b[1], p * a[2] + q * b[2]
