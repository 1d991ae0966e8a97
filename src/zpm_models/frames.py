"""Frames b (body), o (LVLH orbit) and i (inertial) of Section 2.

* o: z toward the Earth's centre, x along the orbital velocity, y = z x x, opposite to the
  orbit normal. It rotates at ``omega_OI_O = [0, -n, 0]`` (Eq. 2, 8).
* i: the orbit frame at t0, fixed in inertial space.

So ``[OI](t)`` is a rotation about the common y axis by angle ``-n (t - t0)``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .elementary import cos, sin
from .mrp import dcm
from .vec3 import Mat

__all__ = ["dcm_OI", "dcm_OI_rows", "omega_OI_B", "omega_OI_O", "to_inertial"]


def omega_OI_O(n: float) -> np.ndarray:
    """Orbit-frame angular velocity in orbit components, ``[0, -n, 0]`` [rad/s] (Eq. 8)."""
    return np.array([0.0, -n, 0.0])


def omega_OI_B(sigma_BO: np.ndarray, n: float) -> np.ndarray:
    """``omega_o = R_o^b(sigma) [0, -n, 0]`` of Eq. 2: orbit rate in body components."""
    return dcm(sigma_BO) @ omega_OI_O(n)


def dcm_OI_rows(t: Any, n: Any, t0: Any = 0.0) -> Mat:
    """Kernel of :func:`dcm_OI`: the rows of ``[OI](t)``, a rotation about y by
    ``-n (t - t0)``."""
    a = -n * (t - t0)
    c, s = cos(a), sin(a)
    return (c, 0.0, -s), (0.0, 1.0, 0.0), (s, 0.0, c)


def dcm_OI(t: float, n: float, t0: float = 0.0) -> np.ndarray:
    """``[OI](t)``: maps inertial components to orbit components.

    Satisfies ``d[OI]/dt = -[omega_OI_O x] [OI]`` with ``omega_OI_O = [0, -n, 0]``.
    """
    return np.array(dcm_OI_rows(t, n, t0))


def to_inertial(v_B: np.ndarray, sigma_BO: np.ndarray, t: float, n: float,
                t0: float = 0.0) -> np.ndarray:
    """Inertial components of a body-frame vector: ``v_I = [OI]^T [BO]^T v_B``."""
    return dcm_OI(t, n, t0).T @ (dcm(sigma_BO).T @ np.asarray(v_B, dtype=float))
