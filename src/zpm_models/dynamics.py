"""Rigid-body and CMG equations of motion, Section 2.

Sign of u (Eq. 3-4): ``u`` is the torque the station applies to the CMG array, so the array
exerts ``-u`` on the station: ``J omega_dot = tau_e - u - omega x J omega`` and
``h_dot = u - omega x h``. Their sum gives ``H_dot_B = tau_e - omega x H_B`` (no dependence on
u): the CMGs only exchange momentum.

State vectors of this module's right-hand sides:

* ``x = [sigma_BO, omega_BI_B, h_cmg_B]`` (Eq. 2-4), control ``u_B``;
* ``y = [sigma_BO, H_B]`` with ``omega = J^-1 (H_B - h_cmg_B)``: the total-momentum form used
  by the plant FMU, which conserves momentum whatever the CMG does.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .frames import omega_OI_O
from .mrp import T_times, cross, dcm, dcm_rows
from .vec3 import Mat, Vec, mv, rows, sub, xyz
from .vec3 import cross as cross3

__all__ = [
    "H_O_dot",
    "cmg_momentum_dot",
    "h_dot_kernel",
    "omega_dot",
    "omega_dot_kernel",
    "plant_rhs_kernel",
    "rhs_full",
    "rhs_total_momentum",
    "sigma_dot",
    "sigma_dot_kernel",
    "total_momentum_B",
    "total_momentum_O",
]


# ---------------------------------------------------------------- kernels (3-tuples)
# Floats, complex numbers or CasADi symbols (zpm_models.elementary); matrices are rows.
def sigma_dot_kernel(s: Vec, w: Vec, n: Any) -> Vec:
    """Eq. 2: ``sigma_dot = T(sigma) (omega - omega_o)``, ``omega_o = -n [BO][:, 1]``."""
    (_, c1, _), (_, c2, _), (_, c3, _) = dcm_rows(s)
    return T_times(s, (w[0] - -n * c1, w[1] - -n * c2, w[2] - -n * c3))


def omega_dot_kernel(w: Vec, J: Mat, J_inv: Mat, tau_env_B: Vec, u_B: Vec) -> Vec:
    """Eq. 3: ``omega_dot = J^-1 (tau_e - u - omega x (J omega))``."""
    return mv(J_inv, sub(sub(tau_env_B, u_B), cross3(w, mv(J, w))))


def h_dot_kernel(h_cmg_B: Vec, w: Vec, u_B: Vec) -> Vec:
    """Eq. 4: ``h_dot = u - omega x h`` (body-frame derivative of the CMG momentum)."""
    return sub(u_B, cross3(w, h_cmg_B))


def plant_rhs_kernel(s: Vec, H_B: Vec, h_cmg_B: Vec, tau_env_B: Vec, J_inv: Mat, n: Any
                     ) -> tuple[Vec, Vec, Vec]:
    """The plant in total-momentum form: ``(sigma_dot, H_B_dot, omega_BI_B)``.

    ``omega = J^-1 (H_B - h_c)`` (Eq. 7), ``sigma_dot`` from Eq. 2 and
    ``H_dot_B = tau_e - omega x H_B`` (the sum of Eq. 3 and 4: the CMG only moves momentum).
    """
    (a11, a12, a13), (a21, a22, a23), (a31, a32, a33) = J_inv
    H1, H2, H3 = H_B
    e1, e2, e3 = H1 - h_cmg_B[0], H2 - h_cmg_B[1], H3 - h_cmg_B[2]
    w1 = a11 * e1 + a12 * e2 + a13 * e3
    w2 = a21 * e1 + a22 * e2 + a23 * e3
    w3 = a31 * e1 + a32 * e2 + a33 * e3
    w = (w1, w2, w3)
    return (sigma_dot_kernel(s, w, n),
            (tau_env_B[0] - (w2 * H3 - w3 * H2), tau_env_B[1] - (w3 * H1 - w1 * H3),
             tau_env_B[2] - (w1 * H2 - w2 * H1)), w)


# ---------------------------------------------------------------- numpy forms
def sigma_dot(sigma_BO: np.ndarray, omega_BI_B: np.ndarray, n: float) -> np.ndarray:
    """Eq. 2 on arrays (:func:`sigma_dot_kernel`)."""
    return np.array(sigma_dot_kernel(xyz(sigma_BO), xyz(omega_BI_B), n))


def omega_dot(omega_BI_B: np.ndarray, J: np.ndarray, tau_env_B: np.ndarray, u_B: np.ndarray,
              J_inv: np.ndarray | None = None) -> np.ndarray:
    """Eq. 3 on arrays (:func:`omega_dot_kernel`)."""
    J_inv = np.linalg.inv(J) if J_inv is None else J_inv
    return np.array(omega_dot_kernel(xyz(omega_BI_B), rows(J), rows(J_inv), xyz(tau_env_B),
                                     xyz(u_B)))


def cmg_momentum_dot(h_cmg_B: np.ndarray, omega_BI_B: np.ndarray, u_B: np.ndarray) -> np.ndarray:
    """Eq. 4 on arrays (:func:`h_dot_kernel`)."""
    return np.array(h_dot_kernel(xyz(h_cmg_B), xyz(omega_BI_B), xyz(u_B)))


def total_momentum_B(omega_BI_B: np.ndarray, h_cmg_B: np.ndarray, J: np.ndarray) -> np.ndarray:
    """Eq. 7: ``H = h_c + J omega`` in body components [Nms]."""
    return h_cmg_B + J @ omega_BI_B


def total_momentum_O(sigma_BO: np.ndarray, omega_BI_B: np.ndarray, h_cmg_B: np.ndarray,
                     J: np.ndarray) -> np.ndarray:
    """``H^o = R_o^b^T H``: total momentum in orbit components [Nms] (Eq. 8, 13)."""
    return dcm(sigma_BO).T @ total_momentum_B(omega_BI_B, h_cmg_B, J)


def H_O_dot(H_O: np.ndarray, tau_env_O: np.ndarray, n: float) -> np.ndarray:
    """Eq. 8: ``H^o_dot = -[omega_o^o x] H^o + tau_e^o``."""
    return -cross(omega_OI_O(n), H_O) + tau_env_O


def rhs_full(x: np.ndarray, u_B: np.ndarray, tau_env_B: np.ndarray, J: np.ndarray, n: float,
             J_inv: np.ndarray | None = None) -> np.ndarray:
    """Eq. 2-4 stacked: ``x = [sigma_BO, omega_BI_B, h_cmg_B]``."""
    s, w, h = x[0:3], x[3:6], x[6:9]
    return np.concatenate((sigma_dot(s, w, n), omega_dot(w, J, tau_env_B, u_B, J_inv),
                           cmg_momentum_dot(h, w, u_B)))


def rhs_total_momentum(y: np.ndarray, h_cmg_B: np.ndarray, tau_env_B: np.ndarray,
                       J_inv: np.ndarray, n: float) -> np.ndarray:
    """Plant in total-momentum form on arrays, ``y = [sigma_BO, H_B]``
    (:func:`plant_rhs_kernel`)."""
    sd, Hd, _ = plant_rhs_kernel(xyz(y[0:3]), xyz(y[3:6]), xyz(h_cmg_B), xyz(tau_env_B),
                                 rows(J_inv), n)
    return np.array((*sd, *Hd))
