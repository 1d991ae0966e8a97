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

from fmu_common import ZpmSlave

from zpm_models.environment import (
    EnvParams,
    environment_rate_kernel,
    environment_torques_kernel,
)
from zpm_models.interfaces import ENVIRONMENT
from zpm_models.mission import paper_mission
from zpm_models.mrp import dcm_rows
from zpm_models.vec3 import add, xyz

_M = paper_mission()


class ZpmEnvironment(ZpmSlave):
    """Gravity-gradient, aerodynamic and disturbance torques of the ZPM mission."""

    description = ("ZPM environment: gravity-gradient, aerodynamic (rotating atmosphere) and "
                   "Eq. 33 disturbance torques in body frame, and their rate")
    STATE_ATTRS: ClassVar[tuple[str, ...]] = ("_p",)

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.declare(ENVIRONMENT, _M)  # zpm_models.interfaces: the variable table
        self._p: list[float] = []
        self._params_of: list[float] | None = None
        self._env: EnvParams | None = None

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
