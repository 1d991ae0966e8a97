"""The planner's model: the kernels of zpm_models traced on CasADi symbols.

Nothing here writes an equation. Each function takes CasADi ``SX``/``MX`` 3x1 columns, hands
their components to the kernel of :mod:`zpm_models.mrp`, :mod:`zpm_models.dynamics` or
:mod:`zpm_models.environment` (which pick CasADi's elementary functions through
:mod:`zpm_models.elementary`) and stacks the result, so planner, truth model and FMUs share
one copy of Eq. 2-8 and of the environment torques. Only this module and
:mod:`zpm_models.planner` import CasADi.

* :func:`dcm` is ``R_o^b = [BO]`` of the MRP (:func:`~zpm_models.mrp.dcm_rows`),
  :func:`T_matrix` the kinematic matrix of Eq. 2 (:func:`~zpm_models.mrp.T_times`).
* :func:`sigma_dot` is Eq. 2, :func:`omega_dot` Eq. 3, :func:`h_dot` Eq. 4.
* :func:`tau_env_B` is the modelled environmental torque (gravity gradient + aerodynamic
  drag in a rotating atmosphere) in body components; :func:`tau_env_O` the same in orbit
  components, the ``tau_e^o`` of Eq. 8 and 14.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from .dynamics import h_dot_kernel, omega_dot_kernel, sigma_dot_kernel
from .environment import EnvironmentModel, modelled_torque_kernel
from .mrp import T_times, dcm_rows
from .vec3 import Vec, mtv, rows

__all__ = [
    "T_matrix",
    "dcm",
    "env_torque_functions",
    "h_dot",
    "omega_dot",
    "sigma_dot",
    "tau_env_B",
    "tau_env_O",
]

Sym = Any  # ca.SX | ca.MX


def _xyz(v: Sym) -> Vec:
    return v[0], v[1], v[2]


def _col(x: Vec) -> Sym:
    return ca.vertcat(*x)


def _mat(M: Any) -> Sym:
    return ca.vertcat(*(ca.horzcat(*r) for r in M))


def dcm(sigma: Sym) -> Sym:
    """``R_o^b = [BO]`` of the MRP ``sigma`` (3x3)."""
    return _mat(dcm_rows(_xyz(sigma)))


def T_matrix(sigma: Sym) -> Sym:
    """Kinematic matrix ``T(sigma)`` of Eq. 2 (3x3), column by column from ``T e_k``."""
    s = _xyz(sigma)
    return ca.horzcat(*(_col(T_times(s, e)) for e in np.eye(3).tolist()))


def sigma_dot(sigma: Sym, omega_BI_B: Sym, n: float) -> Sym:
    """Eq. 2: ``sigma_dot = T(sigma) (omega - R_o^b [0, -n, 0])``."""
    return _col(sigma_dot_kernel(_xyz(sigma), _xyz(omega_BI_B), n))


def omega_dot(omega_BI_B: Sym, J: np.ndarray, tau_B: Sym, u_B: Sym) -> Sym:
    """Eq. 3: ``omega_dot = J^-1 (tau_e - u - omega x (J omega))``."""
    J = np.asarray(J, float)
    return _col(omega_dot_kernel(_xyz(omega_BI_B), rows(J), rows(np.linalg.inv(J)),
                                 _xyz(tau_B), _xyz(u_B)))


def h_dot(h_cmg_B: Sym, omega_BI_B: Sym, u_B: Sym) -> Sym:
    """Eq. 4: ``h_dot = u - omega x h_c``."""
    return _col(h_dot_kernel(_xyz(h_cmg_B), _xyz(omega_BI_B), _xyz(u_B)))


def tau_env_B(env: EnvironmentModel, sigma: Sym, t: Sym) -> Sym:
    """Gravity gradient + aerodynamic torque [Nm], body frame (``EnvironmentModel.modelled_B``,
    :func:`~zpm_models.environment.modelled_torque_kernel`)."""
    return _col(modelled_torque_kernel(dcm_rows(_xyz(sigma)), t, env.params))


def tau_env_O(env: EnvironmentModel, sigma: Sym, t: Sym) -> Sym:
    """``tau_e^o = R_o^b(sigma)^T tau_e`` [Nm] (Eq. 8, 14; ``EnvironmentModel.modelled_O``)."""
    C = dcm_rows(_xyz(sigma))
    return _col(mtv(C, modelled_torque_kernel(C, t, env.params)))


def env_torque_functions(env: EnvironmentModel) -> dict[str, ca.Function]:
    """CasADi functions of ``tau_e^o`` and its exact derivatives along a trajectory.

    With ``tau_e^o(sigma, t)`` (Eq. 14) and ``C = d tau_e^o / d sigma``, the total time
    derivatives along ``sigma(t)`` are built with symbolic Jacobians, including the explicit
    time dependence of the rotating atmosphere:

    * ``C_dot = sum_k dC/dsigma_k sigma_dot_k + dC/dt``
    * ``C_ddot = d/dt C_dot`` (uses ``sigma_ddot``), ``C_dddot = d/dt C_ddot`` (uses the
      third derivative ``sigma_dddot``).

    Returns
    -------
    dict
        ``tau_O(sigma, t)``, ``tau_B(sigma, t)``, ``C(sigma, t)``,
        ``C_dot(sigma, sigma_dot, t)``, ``C_ddot(sigma, sigma_dot, sigma_ddot, t)``,
        ``C_dddot(sigma, sigma_dot, sigma_ddot, sigma_dddot, t)``; matrices 3x3.
    """
    s = ca.SX.sym("sigma", 3)
    s1 = ca.SX.sym("sigma_dot", 3)
    s2 = ca.SX.sym("sigma_ddot", 3)
    s3 = ca.SX.sym("sigma_dddot", 3)
    t = ca.SX.sym("t")
    tau_O = tau_env_O(env, s, t)
    C = ca.jacobian(tau_O, s)

    def ddt(M: Sym, args: list[tuple[Sym, Sym]]) -> Sym:
        # Total derivative as one forward directional derivative (jtimes) along
        # (t, sigma, sigma_dot, ...) -> (1, sigma_dot, sigma_ddot, ...).
        x = ca.vertcat(t, *[a for a, _ in args])
        xd = ca.vertcat(1, *[b for _, b in args])
        return ca.reshape(ca.jtimes(ca.vec(M), x, xd), 3, 3)

    C1 = ddt(C, [(s, s1)])
    C2 = ddt(C1, [(s, s1), (s1, s2)])
    C3 = ddt(C2, [(s, s1), (s1, s2), (s2, s3)])
    opts = {"cse": True}
    return {
        "tau_O": ca.Function("tau_O", [s, t], [tau_O], opts),
        "tau_B": ca.Function("tau_B", [s, t], [tau_env_B(env, s, t)], opts),
        "C": ca.Function("C", [s, t], [C], opts),
        "C_dot": ca.Function("C_dot", [s, s1, t], [C1], opts),
        "C_ddot": ca.Function("C_ddot", [s, s1, s2, t], [C2], opts),
        "C_dddot": ca.Function("C_dddot", [s, s1, s2, s3, t], [C3], opts),
    }
