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

import cmath
import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .mission import MissionData, MissionDataError
from .mrp import dcm
from .vec3 import Mat, Vec, add, cross, dot, mv, rows, scale, xyz

__all__ = ["EnvironmentModel", "disturbance_profile"]


def disturbance_profile(t: float, t0: float, tf: float) -> float:
    """Scalar shape of Eq. 33: ``(2 s)^6 (2 s - 2)^6``, ``s = (t - t0)/(tf - t0)``; 1 at mid."""
    s = (t - t0) / (tf - t0)
    return (2.0 * s) ** 6 * (2.0 * s - 2.0) ** 6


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
    def _J_rows(self) -> Mat:
        return rows(self.J_B)

    @cached_property
    def _r_cp(self) -> Vec:
        return xyz(self.r_cp_B)

    def _gg(self, C: Mat) -> Vec:
        z = (C[0][2], C[1][2], C[2][2])
        return scale(3.0 * self.n**2, cross(z, mv(self._J_rows, z)))

    def _wind_O(self, t: float) -> Vec:
        r = self.orbit_radius
        if not self.rotating_atmosphere:
            return self.n * r, 0.0, 0.0
        u = self.arg_latitude0 + self.n * (t - self.t0)
        cos_u = cmath.cos(u) if isinstance(u, complex) else math.cos(u)  # complex step
        we_r = self.earth_rate * r
        return (self.n * r - we_r * math.cos(self.inclination),
                -we_r * cos_u * math.sin(self.inclination), 0.0)

    def _drag(self, C: Mat, t: float) -> Vec:
        v_B = mv(C, self._wind_O(t))
        q = 0.5 * self.density * self.drag_coefficient * self.area
        return scale(-q * dot(v_B, v_B) ** 0.5, v_B)  # not abs(): analytic for complex steps

    def _modelled(self, C: Mat, t: float) -> Vec:
        return add(self._gg(C), cross(self._r_cp, self._drag(C, t)))

    def gravity_gradient_B(self, sigma_BO: np.ndarray, C_BO: np.ndarray | None = None
                           ) -> np.ndarray:
        """``tau_gg = 3 n^2 z x (J z)`` [Nm], body frame."""
        return np.array(self._gg(rows(dcm(sigma_BO) if C_BO is None else C_BO)))

    def relative_wind_O(self, t: float) -> np.ndarray:
        """Velocity of the station relative to the air [m/s], orbit frame."""
        return np.array(self._wind_O(t))

    def drag_force_B(self, sigma_BO: np.ndarray, t: float, C_BO: np.ndarray | None = None
                     ) -> np.ndarray:
        """Drag force [N] in body components."""
        return np.array(self._drag(rows(dcm(sigma_BO) if C_BO is None else C_BO), t))

    def aero_B(self, sigma_BO: np.ndarray, t: float, C_BO: np.ndarray | None = None
               ) -> np.ndarray:
        """Aerodynamic torque ``r_cp x F`` [Nm], body frame."""
        C = rows(dcm(sigma_BO) if C_BO is None else C_BO)
        return np.array(cross(self._r_cp, self._drag(C, t)))

    def disturbance_B(self, t: float) -> np.ndarray:
        """Eq. 33 disturbance [Nm], body frame."""
        return self.v_d_B * disturbance_profile(t, self.t0, self.tf)

    # ------------------------------------------------------------------ totals
    def modelled_B(self, sigma_BO: np.ndarray, t: float, C_BO: np.ndarray | None = None
                   ) -> np.ndarray:
        """Gravity gradient + aerodynamic torque: the model of planner and guidance."""
        return np.array(self._modelled(rows(dcm(sigma_BO) if C_BO is None else C_BO), t))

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
