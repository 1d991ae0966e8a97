"""ZpmEnvironment: environmental torques on the station (Section 4, Eq. 33), body frame.

Stateless: the outputs are functions of the inputs ``sigma_BO``, ``omega_BI_B`` and of the
FMU's own time ``t`` (the current communication point), recomputed whenever an input is set
or a step is taken (direct feedthrough):

    tau_gg   = 3 n^2 z x (J z),  z = [BO] [0, 0, 1]^T
    tau_aero = r_cp x F,  F = -1/2 rho Cd A |v| v,  v = [BO] v_rel_O(t)
    tau_dist = v_d (2 s)^6 (2 s - 2)^6,  s = (t - t0) / (tf - t0)        (Eq. 33)

and their time derivative along the motion, ``tau_env_dot_B`` (d[BO]/dt = -[omega_BO x][BO]),
so that a master can ramp or extrapolate the torque over a step. The kernels of
zpm_models.environment (``environment_torques_kernel``, ``environment_rate_kernel``), traced
once into one straight-line Python function (``zpm_models.pytrace``; bit for bit).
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
from zpm_models.pytrace import compile_kernel
from zpm_models.vec3 import add

_M = paper_mission()


def _params(p: Any) -> EnvParams:
    """The EnvParams of the kernels from their flat form (the FMU state): J (6), n, q,
    r_cp (3), r, omega_E, cos i, sin i, u0, t0, tf, v_d (3)."""
    j11, j12, j13, j22, j23, j33 = p[0:6]
    return EnvParams(p[6], ((j11, j12, j13), (j12, j22, j23), (j13, j23, j33)), p[7],
                     tuple(p[8:11]), *p[11:18], tuple(p[18:21]))


# the outputs of _torques, in its order (declared consecutively)
_OUTPUT_NAMES = ("tau_env_B", "tau_gg_B", "tau_aero_B", "tau_dist_B", "tau_modelled_B",
                 "tau_env_dot_B")


def _torques(s1: Any, s2: Any, s3: Any, w1: Any, w2: Any, w3: Any, t: Any, *p: Any
             ) -> tuple[Any, ...]:
    """Total torque, gg, aero, disturbance, modelled (gg + aero) and the rate of the total
    [Nm, Nm/s] (:data:`_OUTPUT_NAMES`)."""
    P = _params(p)
    C = dcm_rows((s1, s2, s3))
    gg, aero, dist = environment_torques_kernel(C, t, P)
    mod = add(gg, aero)
    return add(mod, dist), gg, aero, dist, mod, environment_rate_kernel(C, (w1, w2, w3), t, P)


_TORQUES = compile_kernel(_torques, 28, "environment_torques")  # traced once per process


class ZpmEnvironment(ZpmSlave):
    """Gravity-gradient, aerodynamic and disturbance torques of the ZPM mission."""

    description = ("ZPM environment: gravity-gradient, aerodynamic (rotating atmosphere) and "
                   "Eq. 33 disturbance torques in body frame, and their rate")
    STATE_ATTRS: ClassVar[tuple[str, ...]] = ("_p",)

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.declare(ENVIRONMENT, _M)  # zpm_models.interfaces: the variable table
        self._outs = self.output_slice(_OUTPUT_NAMES)
        self._p: list[float] = []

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

    def step(self, t: float, h: float) -> None:
        pass  # stateless: time advances in ZpmSlave.do_step, outputs are lazy

    def evaluate(self) -> None:
        if not self._p:
            return
        v = self._v
        t = self._time
        o = _TORQUES(*v[self.vr_sigma:self.vr_sigma + 3], *v[self.vr_omega:self.vr_omega + 3],
                     t, *self._p)
        chk = o[0] + o[1] + o[2] + o[15] + o[16] + o[17]  # the total and its rate
        if chk - chk != 0.0:  # keep the last valid outputs; the next doStep is refused
            self.error("outputs", f"torque not finite at t = {t!r} s for sigma_BO = "
                                  f"{v[self.vr_sigma:self.vr_sigma + 3]}, omega_BI_B = "
                                  f"{v[self.vr_omega:self.vr_omega + 3]}")
            return
        self._errors.pop("outputs", None)
        v[self._outs] = o
