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

import numpy as np

from .frames import omega_OI_O
from .mrp import T_times, cross, dcm
from .vec3 import sub, xyz

__all__ = [
    "H_O_dot",
    "cmg_momentum_dot",
    "omega_dot",
    "rhs_full",
    "rhs_total_momentum",
    "sigma_dot",
    "total_momentum_B",
    "total_momentum_O",
]


def sigma_dot(sigma_BO: np.ndarray, omega_BI_B: np.ndarray, n: float) -> np.ndarray:
    """Eq. 2: ``sigma_dot = T(sigma) (omega - omega_o)``, ``omega_o = -n [BO][:, 1]``."""
    c1, c2, c3 = dcm(sigma_BO)[:, 1].tolist()
    w_o = (-n * c1, -n * c2, -n * c3)
    return np.array(T_times(xyz(sigma_BO), sub(xyz(omega_BI_B), w_o)))


def omega_dot(omega_BI_B: np.ndarray, J: np.ndarray, tau_env_B: np.ndarray, u_B: np.ndarray,
              J_inv: np.ndarray | None = None) -> np.ndarray:
    """Eq. 3: ``omega_dot = J^-1 (tau_e - u - omega x (J omega))``."""
    rhs = tau_env_B - u_B - cross(omega_BI_B, J @ omega_BI_B)
    return (J_inv @ rhs) if J_inv is not None else np.linalg.solve(J, rhs)


def cmg_momentum_dot(h_cmg_B: np.ndarray, omega_BI_B: np.ndarray, u_B: np.ndarray) -> np.ndarray:
    """Eq. 4: ``h_dot = u - omega x h`` (body-frame derivative of the CMG momentum)."""
    return u_B - cross(omega_BI_B, h_cmg_B)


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
    """Plant in total-momentum form: ``y = [sigma_BO, H_B]``.

    ``omega = J^-1 (H_B - h_c)``, ``sigma_dot`` from Eq. 2 and
    ``H_dot_B = tau_e - omega x H_B`` (sum of Eq. 3 and 4).
    """
    s, H = y[0:3], y[3:6]
    w = J_inv @ (H - h_cmg_B)
    return np.concatenate((sigma_dot(s, w, n), tau_env_B - cross(w, H)))
