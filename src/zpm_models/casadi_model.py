"""Symbolic (CasADi) twins of the numpy physics of zpm_models, for the planner.

Only this module and :mod:`zpm_models.planner` import CasADi. Every function mirrors a numpy
function of :mod:`zpm_models.mrp`, :mod:`zpm_models.dynamics` or
:mod:`zpm_models.environment` term by term; ``tests/test_planner.py`` evaluates both at
random points so that the two never drift apart.

The functions accept CasADi ``SX``/``MX`` column vectors (3x1) and return the same type.

* :func:`dcm` is ``R_o^b = [BO]`` of the MRP (Schaub and Junkins), :func:`T_matrix` the
  kinematic matrix of Eq. 2.
* :func:`sigma_dot` is Eq. 2, :func:`omega_dot` Eq. 3, :func:`h_dot` Eq. 4.
* :func:`tau_env_B` is the modelled environmental torque (gravity gradient + aerodynamic
  drag in a rotating atmosphere) in body components; :func:`tau_env_O` the same in orbit
  components, the ``tau_e^o`` of Eq. 8 and 14.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from .environment import EnvironmentModel

__all__ = [
    "T_matrix",
    "dcm",
    "env_torque_functions",
    "h_dot",
    "omega_dot",
    "sigma_dot",
    "skew",
    "tau_env_B",
    "tau_env_O",
]

Sym = Any  # ca.SX | ca.MX


def skew(v: Sym) -> Sym:
    """Cross-product matrix ``[v x]``."""
    return ca.vertcat(
        ca.horzcat(0, -v[2], v[1]),
        ca.horzcat(v[2], 0, -v[0]),
        ca.horzcat(-v[1], v[0], 0),
    )


def dcm(sigma: Sym) -> Sym:
    """``R_o^b = [BO] = I + (8 [s x]^2 - 4 (1 - s^2) [s x]) / (1 + s^2)^2``."""
    s2 = ca.dot(sigma, sigma)
    S = skew(sigma)
    return ca.DM.eye(3) + (8 * (S @ S) - 4 * (1 - s2) * S) / (1 + s2) ** 2


def T_matrix(sigma: Sym) -> Sym:
    """Kinematic matrix of Eq. 2, ``T = 1/4 [(1 - s^2) I + 2 [s x] + 2 s s^T]``."""
    s2 = ca.dot(sigma, sigma)
    return 0.25 * ((1 - s2) * ca.DM.eye(3) + 2 * skew(sigma) + 2 * (sigma @ sigma.T))


def sigma_dot(sigma: Sym, omega_BI_B: Sym, n: float) -> Sym:
    """Eq. 2: ``sigma_dot = T(sigma) (omega - R_o^b [0, -n, 0])``."""
    omega_o = dcm(sigma) @ ca.DM([0.0, -n, 0.0])
    return T_matrix(sigma) @ (omega_BI_B - omega_o)


def omega_dot(omega_BI_B: Sym, J: np.ndarray, tau_B: Sym, u_B: Sym) -> Sym:
    """Eq. 3: ``omega_dot = J^-1 (tau_e - u - omega x (J omega))``."""
    Jd = ca.DM(np.asarray(J, float))
    Jinv = ca.DM(np.linalg.inv(np.asarray(J, float)))
    return Jinv @ (tau_B - u_B - ca.cross(omega_BI_B, Jd @ omega_BI_B))


def h_dot(h_cmg_B: Sym, omega_BI_B: Sym, u_B: Sym) -> Sym:
    """Eq. 4: ``h_dot = u - omega x h_c``."""
    return u_B - ca.cross(omega_BI_B, h_cmg_B)


def _relative_wind_O(env: EnvironmentModel, t: Sym) -> Sym:
    r = env.orbit_radius
    v = ca.vertcat(env.n * r, 0, 0)
    if env.rotating_atmosphere:
        u = env.arg_latitude0 + env.n * (t - env.t0)
        we_r = env.earth_rate * r
        v = v - we_r * ca.vertcat(np.cos(env.inclination), ca.cos(u) * np.sin(env.inclination),
                                  0)
    return v


def tau_env_B(env: EnvironmentModel, sigma: Sym, t: Sym) -> Sym:
    """Gravity gradient + aerodynamic torque [Nm], body frame (``EnvironmentModel.modelled_B``).

    ``tau_gg = 3 n^2 z x (J z)`` with ``z = R_o^b [0, 0, 1]``; ``tau_a = r_cp x F`` with
    ``F = -1/2 rho Cd A |v_rel| v_rel`` and the rotating-atmosphere wind of ``env``.
    """
    C = dcm(sigma)
    z = C[:, 2]
    J = ca.DM(np.asarray(env.J_B, float))
    gg = 3.0 * env.n**2 * ca.cross(z, J @ z)
    v_B = C @ _relative_wind_O(env, t)
    q = 0.5 * env.density * env.drag_coefficient * env.area
    F = -q * ca.norm_2(v_B) * v_B
    aero = ca.cross(ca.DM(np.asarray(env.r_cp_B, float)), F)
    return gg + aero


def tau_env_O(env: EnvironmentModel, sigma: Sym, t: Sym) -> Sym:
    """``tau_e^o = R_o^b(sigma)^T tau_e`` [Nm] (Eq. 8, 14; ``EnvironmentModel.modelled_O``)."""
    return dcm(sigma).T @ tau_env_B(env, sigma, t)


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
