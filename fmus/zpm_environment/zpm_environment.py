"""ZpmEnvironment: environmental torques on the station (Section 4, Eq. 33), body frame.

Stateless: the outputs are functions of the inputs ``sigma_BO``, ``omega_BI_B`` and of the
FMU's own time ``t`` (the current communication point), recomputed whenever an input is set
or a step is taken (direct feedthrough):

    tau_gg   = 3 n^2 z x (J z),  z = [BO] [0, 0, 1]^T
    tau_aero = r_cp x F,  F = -1/2 rho Cd A |v| v,  v = [BO] v_rel_O(t)
    tau_dist = v_d (2 s)^6 (2 s - 2)^6,  s = (t - t0) / (tf - t0)        (Eq. 33)

and their time derivative along the motion, ``tau_env_dot_B`` (d[BO]/dt = -[omega_BO x][BO]),
so that a master can ramp or extrapolate the torque over a step. The kernels of
zpm_models.environment (``environment_torques_kernel``, ``environment_rate_kernel``).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
from fmu_common import ZpmSlave
from pythonfmu.default_experiment import DefaultExperiment

from zpm_models.environment import (
    EnvParams,
    environment_rate_kernel,
    environment_torques_kernel,
)
from zpm_models.mission import paper_mission
from zpm_models.mrp import dcm_rows
from zpm_models.vec3 import add, xyz

_M = paper_mission()
_J = _M.inertia_B
_A = _M.aero


class ZpmEnvironment(ZpmSlave):
    """Gravity-gradient, aerodynamic and disturbance torques of the ZPM mission."""

    description = ("ZPM environment: gravity-gradient, aerodynamic (rotating atmosphere) and "
                   "Eq. 33 disturbance torques in body frame, and their rate")
    author = "zpm-cosim"
    version = "0.1.0"
    license = "MIT"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=6000.0, step_size=0.25)
    STATE_ATTRS: ClassVar[tuple[str, ...]] = ("_p",)

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        r, v3 = self.real, self.vec3
        self.vr_J = [r(f"J_B[{i},{j}]", "parameter", _J[i - 1, j - 1], "kg.m2",
                       f"inertia J of the station in the gravity-gradient model, entry ({i},{j}) "
                       "(J symmetric)", lo=(0.0 if i == j else -math.inf), lo_open=(i == j))
                     for i, j in ((1, 1), (1, 2), (1, 3), (2, 2), (2, 3), (3, 3))]
        self.vr_n = r("orbit_rate", "parameter", _M.orbit_rate, "rad/s",
                      "orbit rate n of the circular orbit", lo=0.0, hi=0.1, lo_open=True)
        self.vr_area = r("area", "parameter", _A.area, "m2", "constant projected area A",
                         lo=0.0)
        self.vr_cd = r("drag_coefficient", "parameter", _A.drag_coefficient, "1",
                       "drag coefficient Cd", lo=0.0)
        self.vr_rho = r("density", "parameter", _A.density, "kg/m3",
                        "atmospheric density rho", lo=0.0)
        self.vr_rcp = v3("r_cp_B", "parameter", _A.r_cp_B, "m",
                         "centre of pressure relative to the centre of mass, body frame")
        self.vr_rot = self.boolean("rotating_atmosphere", "parameter", _A.rotating_atmosphere,
                                   "true: the air co-rotates with the Earth (omega_E x r); "
                                   "false: the air is at rest in the inertial frame")
        self.vr_we = r("earth_rate", "parameter", _A.earth_rate, "rad/s",
                       "Earth rotation rate omega_E", lo=0.0, hi=1e-3)
        self.vr_inc = r("inclination", "parameter", _A.inclination, "rad",
                        "orbit inclination i", lo=0.0, hi=math.pi)
        self.vr_u0 = r("arg_latitude0", "parameter", _A.arg_latitude0, "rad",
                       "argument of latitude u0 at t0", lo=-2 * math.pi, hi=2 * math.pi)
        self.vr_mu = r("earth_mu", "parameter", _A.earth_mu, "m3/s2",
                       "Earth's gravitational parameter; orbit radius r = (mu / n^2)^(1/3)",
                       lo=0.0, lo_open=True)
        self.vr_t0 = r("t0", "parameter", _M.t0, "s",
                       "maneuver start (argument of latitude u0, disturbance profile)")
        self.vr_tf = r("tf", "parameter", _M.tf, "s", "maneuver end (disturbance profile)")
        self.vr_vd = v3("v_d_B", "parameter", (0.0, 0.0, 0.0), "N.m",
                        "amplitude v_d of the Eq. 33 disturbance, body frame (1.5 Nm each in "
                        "Section 4.2)")
        self.vr_sigma = v3("sigma_BO", "input", _M.boundary.sigma0_BO, "1",
                           "MRP of b relative to o at which the torque is evaluated")
        self.vr_omega = v3("omega_BI_B", "input", _M.boundary.omega0_BI_B, "rad/s",
                           "inertial angular velocity of b, body frame (only for "
                           "tau_env_dot_B)")
        sig = self.vec3_names("sigma_BO")
        both = sig + self.vec3_names("omega_BI_B")
        self.vr_tau = v3("tau_env_B", "output", (0, 0, 0), "N.m",
                         "total environmental torque gg + aero + dist, body frame",
                         depends=sig)
        self.vr_gg = v3("tau_gg_B", "output", (0, 0, 0), "N.m",
                        "gravity-gradient torque, body frame", depends=sig)
        self.vr_aero = v3("tau_aero_B", "output", (0, 0, 0), "N.m",
                          "aerodynamic torque, body frame", depends=sig)
        self.vr_dist = v3("tau_dist_B", "output", (0, 0, 0), "N.m",
                          "Eq. 33 disturbance torque, body frame", depends=())
        self.vr_mod = v3("tau_modelled_B", "output", (0, 0, 0), "N.m",
                         "gg + aero: the torque model of planner and guidance, body frame",
                         depends=sig)
        self.vr_taud = v3("tau_env_dot_B", "output", (0, 0, 0), "N.m/s",
                          "time derivative of tau_env_B along the motion (sigma_BO, "
                          "omega_BI_B, t), body frame", depends=both)
        self._p: list[float] = []
        self._params_of: list[float] | None = None
        self._env: EnvParams | None = None

    def validate_parameters(self) -> list[str]:
        v = self._v
        msgs = []
        a, b, c, d, e, f = (v[i] for i in self.vr_J)
        J = np.array([[a, b, c], [b, d, e], [c, e, f]])
        w = np.linalg.eigvalsh(J)
        if w[0] <= 0.0:
            msgs.append(f"J_B = {J.tolist()} rejected: must be positive definite, "
                        f"eigenvalues {w.tolist()} kg.m2")
        if v[self.vr_tf] <= v[self.vr_t0]:
            msgs.append(f"tf = {v[self.vr_tf]!r} rejected: must be > t0 = {v[self.vr_t0]!r} s")
        return msgs

    def initialize(self) -> None:
        v = self._v
        n = v[self.vr_n]
        inc = v[self.vr_inc]
        # the EnvParams of the kernels, flat (FMU state): J (6), n, q, r_cp (3), r, omega_E,
        # cos i, sin i, u0, t0, tf, v_d (3)
        self._p = ([float(v[i]) for i in self.vr_J]
                   + [n, 0.5 * v[self.vr_rho] * v[self.vr_cd] * v[self.vr_area]]
                   + list(v[self.vr_rcp:self.vr_rcp + 3])
                   + [(v[self.vr_mu] / (n * n)) ** (1.0 / 3.0),
                      v[self.vr_we] if v[self.vr_rot] else 0.0, math.cos(inc), math.sin(inc),
                      v[self.vr_u0], v[self.vr_t0], v[self.vr_tf]]
                   + list(v[self.vr_vd:self.vr_vd + 3]))
        self._dirty = True

    def _kernel_params(self) -> EnvParams:
        p = self._p
        if self._params_of is not p:  # rebuilt after initialize or setFMUstate
            j11, j12, j13, j22, j23, j33 = p[0:6]
            self._env = EnvParams(p[6], ((j11, j12, j13), (j12, j22, j23), (j13, j23, j33)),
                                  p[7], tuple(p[8:11]), *p[11:18], tuple(p[18:21]))
            self._params_of = p
        return self._env

    def step(self, t: float, h: float) -> None:
        pass  # stateless: time advances in ZpmSlave.do_step, outputs are lazy

    def evaluate(self) -> None:
        if not self._p:
            return
        v = self._v
        s = xyz(v[self.vr_sigma:self.vr_sigma + 3])
        w = xyz(v[self.vr_omega:self.vr_omega + 3])
        t = self._time
        p = self._kernel_params()
        C = dcm_rows(s)
        gg, aero, dist = environment_torques_kernel(C, t, p)
        rate = environment_rate_kernel(C, w, t, p)
        mod = add(gg, aero)
        tau = add(mod, dist)
        chk = sum(tau) + sum(rate)
        if chk - chk != 0.0:  # keep the last valid outputs; the next doStep is refused
            self.error("outputs", f"torque not finite at t = {t!r} s for sigma_BO = "
                                  f"{list(s)}, omega_BI_B = {list(w)}")
            return
        self._errors.pop("outputs", None)
        for vr, x in ((self.vr_gg, gg), (self.vr_aero, aero), (self.vr_dist, dist),
                      (self.vr_mod, mod), (self.vr_tau, tau), (self.vr_taud, rate)):
            v[vr:vr + 3] = x
