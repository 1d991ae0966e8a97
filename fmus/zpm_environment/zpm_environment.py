"""ZpmEnvironment: environmental torques on the station (Section 4, Eq. 33), body frame.

Stateless: the outputs are functions of the inputs ``sigma_BO``, ``omega_BI_B`` and of the
FMU's own time ``t`` (the current communication point), recomputed whenever an input is set
or a step is taken (direct feedthrough):

    tau_gg   = 3 n^2 z x (J z),  z = [BO] [0, 0, 1]^T
    tau_aero = r_cp x F,  F = -1/2 rho Cd A |v| v,  v = [BO] v_rel_O(t)
    tau_dist = v_d (2 s)^6 (2 s - 2)^6,  s = (t - t0) / (tf - t0)        (Eq. 33)

and their time derivative along the motion, ``tau_env_dot_B`` (d[BO]/dt = -[omega_BO x][BO]),
so that a master can ramp or extrapolate the torque over a step. Scalar Python; the same
formulas as zpm_models.environment (checked in tests/fmus).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

from fmu_common import ZpmSlave

from zpm_models.interfaces import ENVIRONMENT
from zpm_models.mission import paper_mission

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

    def initialize(self) -> None:
        v = self._v
        n = v[self.vr_n]
        r = (v[self.vr_mu] / (n * n)) ** (1.0 / 3.0)
        we = v[self.vr_we] if v[self.vr_rot] else 0.0
        inc = v[self.vr_inc]
        q = 0.5 * v[self.vr_rho] * v[self.vr_cd] * v[self.vr_area]
        # [J11 J12 J13 J22 J23 J33, 3n^2, q, rcp(3), vx, we r sin i, u0, n, t0, tf, vd(3)]
        self._p = ([float(v[i]) for i in self.vr_J]
                   + [3.0 * n * n, q] + list(v[self.vr_rcp:self.vr_rcp + 3])
                   + [n * r - we * r * math.cos(inc), we * r * math.sin(inc),
                      v[self.vr_u0], n, v[self.vr_t0], v[self.vr_tf]]
                   + list(v[self.vr_vd:self.vr_vd + 3]))
        self._dirty = True

    def step(self, t: float, h: float) -> None:
        pass  # stateless: time advances in ZpmSlave.do_step, outputs are lazy

    def evaluate(self) -> None:
        if not self._p:
            return
        v = self._v
        (j11, j12, j13, j22, j23, j33, g3, q, r1, r2, r3, vx, wrs, u0, n, t0, tf,
         d1, d2, d3) = self._p
        s1, s2, s3 = v[self.vr_sigma:self.vr_sigma + 3]
        w1, w2, w3 = v[self.vr_omega:self.vr_omega + 3]
        t = self._time
        # [BO] = I + k (8 (s s^T - s^2 I) - 4 (1 - s^2) [s x]), k = 1 / (1 + s^2)^2
        ss = s1 * s1 + s2 * s2 + s3 * s3
        k = 1.0 / ((1.0 + ss) * (1.0 + ss))
        k8 = 8.0 * k
        m4 = 4.0 * k * (1.0 - ss)
        c11 = 1.0 + k8 * (s1 * s1 - ss)
        c22 = 1.0 + k8 * (s2 * s2 - ss)
        c33 = 1.0 + k8 * (s3 * s3 - ss)
        c12 = k8 * s1 * s2 + m4 * s3
        c21 = k8 * s1 * s2 - m4 * s3
        c13 = k8 * s1 * s3 - m4 * s2
        c31 = k8 * s1 * s3 + m4 * s2
        c23 = k8 * s2 * s3 + m4 * s1
        c32 = k8 * s2 * s3 - m4 * s1
        # gravity gradient, z = third column
        z1, z2, z3 = c13, c23, c33
        y1 = j11 * z1 + j12 * z2 + j13 * z3
        y2 = j12 * z1 + j22 * z2 + j23 * z3
        y3 = j13 * z1 + j23 * z2 + j33 * z3
        gg1 = g3 * (z2 * y3 - z3 * y2)
        gg2 = g3 * (z3 * y1 - z1 * y3)
        gg3 = g3 * (z1 * y2 - z2 * y1)
        # aerodynamics: v_O = [vx, -we r sin i cos u, 0], v_B = [BO] v_O
        u = u0 + n * (t - t0)
        vy = -wrs * math.cos(u)
        vyd = wrs * n * math.sin(u)
        b1 = c11 * vx + c12 * vy
        b2 = c21 * vx + c22 * vy
        b3 = c31 * vx + c32 * vy
        vn = math.sqrt(b1 * b1 + b2 * b2 + b3 * b3)
        f1, f2, f3 = -q * vn * b1, -q * vn * b2, -q * vn * b3
        a1 = r2 * f3 - r3 * f2
        a2 = r3 * f1 - r1 * f3
        a3 = r1 * f2 - r2 * f1
        # disturbance, Eq. 33
        T = tf - t0
        s = (t - t0) / T
        p = (2.0 * s) ** 6 * (2.0 * s - 2.0) ** 6
        gs = 4.0 * s * s - 4.0 * s
        pd = 6.0 * gs ** 5 * (8.0 * s - 4.0) / T
        # rates: omega_BO = omega - omega_o, omega_o = -n [BO] e_y
        o1, o2, o3 = w1 + n * c12, w2 + n * c22, w3 + n * c32
        zd1 = -(o2 * z3 - o3 * z2)
        zd2 = -(o3 * z1 - o1 * z3)
        zd3 = -(o1 * z2 - o2 * z1)
        x1 = j11 * zd1 + j12 * zd2 + j13 * zd3
        x2 = j12 * zd1 + j22 * zd2 + j23 * zd3
        x3 = j13 * zd1 + j23 * zd2 + j33 * zd3
        ggd1 = g3 * ((zd2 * y3 - zd3 * y2) + (z2 * x3 - z3 * x2))
        ggd2 = g3 * ((zd3 * y1 - zd1 * y3) + (z3 * x1 - z1 * x3))
        ggd3 = g3 * ((zd1 * y2 - zd2 * y1) + (z1 * x2 - z2 * x1))
        bd1 = -(o2 * b3 - o3 * b2) + c12 * vyd
        bd2 = -(o3 * b1 - o1 * b3) + c22 * vyd
        bd3 = -(o1 * b2 - o2 * b1) + c32 * vyd
        vvd = (b1 * bd1 + b2 * bd2 + b3 * bd3) / vn if vn > 0.0 else 0.0
        fd1 = -q * (vn * bd1 + vvd * b1)
        fd2 = -q * (vn * bd2 + vvd * b2)
        fd3 = -q * (vn * bd3 + vvd * b3)
        dist1, dist2, dist3 = d1 * p, d2 * p, d3 * p
        td1 = ggd1 + (r2 * fd3 - r3 * fd2) + d1 * pd
        td2 = ggd2 + (r3 * fd1 - r1 * fd3) + d2 * pd
        td3 = ggd3 + (r1 * fd2 - r2 * fd1) + d3 * pd
        chk = gg1 + gg2 + gg3 + a1 + a2 + a3 + dist1 + dist2 + dist3 + td1 + td2 + td3
        if chk - chk != 0.0:  # keep the last valid outputs; the next doStep is refused
            self.error("outputs", f"torque not finite at t = {t!r} s for sigma_BO = "
                                  f"{[s1, s2, s3]}, omega_BI_B = {[w1, w2, w3]}")
            return
        self._errors.pop("outputs", None)
        i = self.vr_gg
        v[i:i + 3] = [gg1, gg2, gg3]
        i = self.vr_aero
        v[i:i + 3] = [a1, a2, a3]
        i = self.vr_dist
        v[i:i + 3] = [dist1, dist2, dist3]
        i = self.vr_mod
        v[i:i + 3] = [gg1 + a1, gg2 + a2, gg3 + a3]
        i = self.vr_tau
        v[i:i + 3] = [gg1 + a1 + dist1, gg2 + a2 + dist2, gg3 + a3 + dist3]
        i = self.vr_taud
        v[i:i + 3] = [td1, td2, td3]
