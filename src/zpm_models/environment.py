"""Environmental torques on the station: gravity gradient, aerodynamic drag, disturbance.

* Gravity gradient: ``tau_gg = 3 n^2 z x (J z)`` with ``z = R_o^b [0, 0, 1]`` the nadir
  direction in body components.
* Aerodynamics (Section 4): drag ``F = -1/2 rho Cd A |v_rel| v_rel`` on a constant area,
  applied at the fixed centre of pressure: ``tau_a = r_cp x F``. ``v_rel`` is the velocity
  of the station relative to the air. For a rotating atmosphere the air moves with
  ``omega_E x r``; in orbit components, with argument of latitude ``u = u0 + n (t - t0)``
  and inclination ``i``, that is ``omega_E r [cos i, cos u sin i, 0]``. The station moves at
  ``[n r, 0, 0]``.
* Disturbance of Eq. 33, in body components, unknown to planner and guidance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, NamedTuple

import numpy as np

from .elementary import atan2, cos, gt, if_else, norm3, sin
from .mission import MissionData, MissionDataError
from .mrp import dcm
from .vec3 import Mat, Vec, add, cross, mv, rows, scale, xyz

__all__ = ["EnvParams", "EnvironmentModel", "aero_torque_kernel", "disturbance_kernel",
           "disturbance_profile", "disturbance_profile_rate", "drag_force_kernel",
           "environment_rate_kernel", "environment_torques_kernel", "gravity_gradient_kernel",
           "modelled_torque_kernel", "relative_wind_kernel"]


class EnvParams(NamedTuple):
    """The constants of the environment kernels (SI; floats, or CasADi symbols)."""

    n: Any  # [rad/s] orbit rate
    J_B: Mat  # [kg m2] inertia of the gravity-gradient model, rows
    q: Any  # [kg/m] 1/2 rho Cd A
    r_cp_B: Vec  # [m] centre of pressure
    orbit_radius: Any  # [m]
    earth_rate: Any  # [rad/s] omega_E of the co-rotating air; 0: air at rest (inertial)
    cos_i: Any  # cos and sin of the inclination
    sin_i: Any
    arg_latitude0: Any  # [rad] argument of latitude at t0
    t0: Any  # [s] maneuver start and end (Eq. 33)
    tf: Any
    v_d_B: Vec  # [Nm] amplitude of the Eq. 33 disturbance


# ---------------------------------------------------------------- kernels (3-tuples)
def disturbance_profile(t: Any, t0: Any, tf: Any) -> Any:
    """Scalar shape of Eq. 33: ``(2 s)^6 (2 s - 2)^6``, ``s = (t - t0)/(tf - t0)``; 1 at mid."""
    s = (t - t0) / (tf - t0)
    return (2.0 * s) ** 6 * (2.0 * s - 2.0) ** 6


def disturbance_profile_rate(t: Any, t0: Any, tf: Any) -> Any:
    """Time derivative of :func:`disturbance_profile`: with ``g = (2 s)(2 s - 2) = 4 s^2 -
    4 s``, ``d g^6 / dt = 6 g^5 (8 s - 4) / (tf - t0)``."""
    T = tf - t0
    s = (t - t0) / T
    return 6.0 * (4.0 * s * s - 4.0 * s) ** 5 * (8.0 * s - 4.0) / T


def disturbance_kernel(t: Any, p: EnvParams) -> Vec:
    """Eq. 33 disturbance ``v_d (2 s)^6 (2 s - 2)^6`` [Nm], body frame."""
    return scale(disturbance_profile(t, p.t0, p.tf), p.v_d_B)


def gravity_gradient_kernel(C: Mat, n: Any, J_B: Mat) -> Vec:
    """``tau_gg = 3 n^2 z x (J z)`` [Nm], ``z = [BO] [0, 0, 1]`` (third column of ``C``)."""
    z1, z2, z3 = C[0][2], C[1][2], C[2][2]
    (j11, j12, j13), (j21, j22, j23), (j31, j32, j33) = J_B
    y1 = j11 * z1 + j12 * z2 + j13 * z3  # written out: the FMU hot path
    y2 = j21 * z1 + j22 * z2 + j23 * z3
    y3 = j31 * z1 + j32 * z2 + j33 * z3
    g = 3.0 * n**2
    return g * (z2 * y3 - z3 * y2), g * (z3 * y1 - z1 * y3), g * (z1 * y2 - z2 * y1)


def relative_wind_kernel(t: Any, p: EnvParams) -> Vec:
    """Velocity of the station relative to the air [m/s], orbit frame:
    ``[n r, 0, 0] - omega_E r [cos i, cos u sin i, 0]``, ``u = u0 + n (t - t0)``."""
    r = p.orbit_radius
    u = p.arg_latitude0 + p.n * (t - p.t0)
    we_r = p.earth_rate * r
    return p.n * r - we_r * p.cos_i, -we_r * cos(u) * p.sin_i, 0.0


def drag_force_kernel(C: Mat, t: Any, p: EnvParams) -> Vec:
    """Drag ``F = -1/2 rho Cd A |v| v`` [N] in body components, ``v = [BO] v_rel_O``."""
    vx, vy, _ = relative_wind_kernel(t, p)  # no z component
    b1 = C[0][0] * vx + C[0][1] * vy
    b2 = C[1][0] * vx + C[1][1] * vy
    b3 = C[2][0] * vx + C[2][1] * vy
    k = -p.q * norm3(b1, b2, b3)
    return k * b1, k * b2, k * b3


def aero_torque_kernel(C: Mat, t: Any, p: EnvParams) -> Vec:
    """Aerodynamic torque ``r_cp x F`` [Nm], body frame."""
    f1, f2, f3 = drag_force_kernel(C, t, p)
    r1, r2, r3 = p.r_cp_B
    return r2 * f3 - r3 * f2, r3 * f1 - r1 * f3, r1 * f2 - r2 * f1


def modelled_torque_kernel(C: Mat, t: Any, p: EnvParams) -> Vec:
    """Gravity gradient + aerodynamic torque [Nm], body frame: the ``tau_e`` that planner and
    guidance model (Eq. 8, 14 take it in orbit components); no Eq. 33 disturbance."""
    return add(gravity_gradient_kernel(C, p.n, p.J_B), aero_torque_kernel(C, t, p))


def environment_torques_kernel(C: Mat, t: Any, p: EnvParams) -> tuple[Vec, Vec, Vec]:
    """``(tau_gg_B, tau_aero_B, tau_dist_B)`` [Nm] at attitude ``C = [BO]`` and time t."""
    return (gravity_gradient_kernel(C, p.n, p.J_B), aero_torque_kernel(C, t, p),
            disturbance_kernel(t, p))


def environment_rate_kernel(C: Mat, omega_BI_B: Vec, t: Any, p: EnvParams) -> Vec:
    """``d tau_env_B / dt`` [Nm/s] along the motion: the rate of gg + aero + Eq. 33 with
    ``d[BO]/dt = -[omega_BO x] [BO]``, ``omega_BO = omega - omega_o`` (Eq. 2), and the time
    dependence of the wind and of the disturbance (tests check it against the complex step
    of :func:`environment_torques_kernel`)."""
    n = p.n
    c11, c12, c13 = C[0]
    c21, c22, c23 = C[1]
    c31, c32, c33 = C[2]
    o1, o2, o3 = omega_BI_B[0] + n * c12, omega_BI_B[1] + n * c22, omega_BI_B[2] + n * c32
    # gravity gradient: z_dot = -omega_BO x z, tau_gg_dot = 3 n^2 (z_dot x J z + z x J z_dot)
    z1, z2, z3 = c13, c23, c33
    zd1, zd2, zd3 = -(o2 * z3 - o3 * z2), -(o3 * z1 - o1 * z3), -(o1 * z2 - o2 * z1)
    y1, y2, y3 = mv(p.J_B, (z1, z2, z3))
    x1, x2, x3 = mv(p.J_B, (zd1, zd2, zd3))
    g = 3.0 * n**2
    ggd = (g * ((zd2 * y3 - zd3 * y2) + (z2 * x3 - z3 * x2)),
           g * ((zd3 * y1 - zd1 * y3) + (z3 * x1 - z1 * x3)),
           g * ((zd1 * y2 - zd2 * y1) + (z1 * x2 - z2 * x1)))
    # drag: v_B = [BO] v_O, v_B_dot = -omega_BO x v_B + [BO] v_O_dot
    vx, vy, _ = relative_wind_kernel(t, p)
    vyd = p.earth_rate * p.orbit_radius * n * sin(p.arg_latitude0 + n * (t - p.t0)) * p.sin_i
    b1, b2, b3 = c11 * vx + c12 * vy, c21 * vx + c22 * vy, c31 * vx + c32 * vy
    bd1 = -(o2 * b3 - o3 * b2) + c12 * vyd
    bd2 = -(o3 * b1 - o1 * b3) + c22 * vyd
    bd3 = -(o1 * b2 - o2 * b1) + c32 * vyd
    vn = norm3(b1, b2, b3)
    moving = gt(vn, 0.0)
    vnd = if_else(moving, (b1 * bd1 + b2 * bd2 + b3 * bd3) / if_else(moving, vn, 1.0), 0.0)
    q = -p.q
    fd = (q * (vn * bd1 + vnd * b1), q * (vn * bd2 + vnd * b2), q * (vn * bd3 + vnd * b3))
    pd = disturbance_profile_rate(t, p.t0, p.tf)
    return add(add(ggd, cross(p.r_cp_B, fd)), scale(pd, p.v_d_B))


def _on_arrays(kernel: Any, doc: str) -> Any:
    """A method of :class:`EnvironmentModel`: ``kernel(C, t, params)`` at ``sigma_BO`` (or
    the given ``C_BO = [BO]``) and time ``t`` [s], as an array."""

    def method(self: EnvironmentModel, sigma_BO: np.ndarray, t: float,
               C_BO: np.ndarray | None = None) -> np.ndarray:
        return np.array(kernel(self._C(sigma_BO, C_BO), t, self.params))

    method.__name__ = method.__qualname__ = kernel.__name__.replace("_kernel", "")
    method.__doc__ = doc
    return method


@dataclass(frozen=True)
class EnvironmentModel:
    """Environmental torque model; frozen so that the controller's and the truth model's
    copies cannot drift apart by accident.

    Use :meth:`from_mission` rather than the constructor.
    """

    n: float
    J_B: np.ndarray
    area: float
    drag_coefficient: float
    density: float
    r_cp_B: np.ndarray
    rotating_atmosphere: bool
    earth_rate: float
    inclination: float
    arg_latitude0: float
    orbit_radius: float
    t0: float
    tf: float
    v_d_B: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @classmethod
    def from_mission(cls, mission: MissionData, inertia_B: np.ndarray | None = None,
                     v_d_B: np.ndarray | None = None,
                     rotating_atmosphere: bool | None = None) -> EnvironmentModel:
        """Model of ``mission``; ``inertia_B`` overrides J (e.g. the actual 1.1 J of 4.3),
        ``v_d_B`` [Nm] switches on the disturbance of Eq. 33."""
        J = np.array(mission.inertia_B if inertia_B is None else inertia_B, dtype=float)
        if J.shape != (3, 3):
            raise MissionDataError(f"inertia_B: expected shape (3, 3), got {J.shape}")
        vd = np.zeros(3) if v_d_B is None else np.array(v_d_B, dtype=float)
        if vd.shape != (3,) or not np.all(np.isfinite(vd)):
            raise MissionDataError(f"v_d_B: expected 3 finite numbers [Nm], got {v_d_B!r}")
        a = mission.aero
        return cls(
            n=mission.orbit_rate, J_B=J, area=a.area, drag_coefficient=a.drag_coefficient,
            density=a.density, r_cp_B=np.array(a.r_cp_B), earth_rate=a.earth_rate,
            rotating_atmosphere=(a.rotating_atmosphere if rotating_atmosphere is None
                                 else rotating_atmosphere),
            inclination=a.inclination, arg_latitude0=a.arg_latitude0,
            orbit_radius=mission.orbit_radius, t0=mission.t0, tf=mission.tf, v_d_B=vd)

    # ------------------------------------------------------------------ pieces
    @cached_property
    def params(self) -> EnvParams:
        """The constants of the kernels."""
        return EnvParams(
            n=self.n, J_B=rows(self.J_B), q=0.5 * self.density * self.drag_coefficient * self.area,
            r_cp_B=xyz(self.r_cp_B), orbit_radius=self.orbit_radius,
            earth_rate=self.earth_rate if self.rotating_atmosphere else 0.0,
            cos_i=math.cos(self.inclination), sin_i=math.sin(self.inclination),
            arg_latitude0=self.arg_latitude0, t0=self.t0, tf=self.tf, v_d_B=xyz(self.v_d_B))

    def _modelled(self, C: Mat, t: float) -> Vec:
        return modelled_torque_kernel(C, t, self.params)

    @staticmethod
    def _C(sigma_BO: np.ndarray, C_BO: np.ndarray | None) -> Mat:
        """``[BO]`` as rows: the given one, or that of ``sigma_BO``."""
        return rows(dcm(sigma_BO) if C_BO is None else C_BO)

    def gravity_gradient_B(self, sigma_BO: np.ndarray, C_BO: np.ndarray | None = None
                           ) -> np.ndarray:
        """``tau_gg = 3 n^2 z x (J z)`` [Nm], body frame."""
        return np.array(gravity_gradient_kernel(self._C(sigma_BO, C_BO), self.n,
                                                self.params.J_B))

    def relative_wind_O(self, t: float) -> np.ndarray:
        """Velocity of the station relative to the air [m/s], orbit frame."""
        return np.array(relative_wind_kernel(t, self.params))

    drag_force_B = _on_arrays(drag_force_kernel, "Drag force [N] in body components.")
    aero_B = _on_arrays(aero_torque_kernel, "Aerodynamic torque ``r_cp x F`` [Nm], body frame.")

    def disturbance_B(self, t: float) -> np.ndarray:
        """Eq. 33 disturbance [Nm], body frame."""
        return np.array(disturbance_kernel(t, self.params))

    # ------------------------------------------------------------------ totals
    modelled_B = _on_arrays(modelled_torque_kernel, "Gravity gradient + aerodynamic torque "
                            "[Nm], body frame: the model of planner and guidance.")

    def total_B(self, sigma_BO: np.ndarray, t: float, C_BO: np.ndarray | None = None
                ) -> np.ndarray:
        """All environmental torque [Nm], body frame, including the Eq. 33 disturbance."""
        return self.modelled_B(sigma_BO, t, C_BO) + self.disturbance_B(t)

    def parts_B(self, sigma_BO: np.ndarray, t: float) -> dict[str, np.ndarray]:
        """The three parts and their sum: ``gg``, ``aero``, ``dist``, ``total``."""
        C = dcm(sigma_BO)
        gg = self.gravity_gradient_B(sigma_BO, C)
        aero = self.aero_B(sigma_BO, t, C)
        dist = self.disturbance_B(t)
        return {"gg": gg, "aero": aero, "dist": dist, "total": gg + aero + dist}

    def modelled_O(self, sigma_BO: np.ndarray, t: float) -> np.ndarray:
        """``tau_e^o``: gravity gradient + aero in orbit components (Eq. 8, 14)."""
        return dcm(sigma_BO).T @ self.modelled_B(sigma_BO, t)

    # ------------------------------------------------------------------ from the kernels' view
    @classmethod
    def from_params(cls, p: EnvParams) -> EnvironmentModel:
        """The model whose kernels read exactly ``p`` (floats or CasADi symbols: the C
        guidance traces its controller's model on the constants of a nominal segment).

        ``p`` folds some fields: here ``area = drag_coefficient = 1``, ``density = 2 q``
        (their product is what the model uses), ``rotating_atmosphere`` true with the
        effective ``earth_rate`` of ``p`` and ``inclination = atan2(sin_i, cos_i)``.
        """
        model = cls(n=p.n, J_B=p.J_B, area=1.0, drag_coefficient=1.0, density=2.0 * p.q,
                    r_cp_B=p.r_cp_B, rotating_atmosphere=True, earth_rate=p.earth_rate,
                    inclination=atan2(p.sin_i, p.cos_i), arg_latitude0=p.arg_latitude0,
                    orbit_radius=p.orbit_radius, t0=p.t0, tf=p.tf, v_d_B=p.v_d_B)
        model.__dict__["params"] = p  # the kernels' constants as given, not recomputed
        return model
