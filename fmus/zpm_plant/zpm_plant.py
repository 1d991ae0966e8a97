"""ZpmPlant: the space station's attitude and total angular momentum (Eq. 2, 3 + 4, 7).

States ``y = [sigma_BO, H_B]`` with ``omega_BI_B = J^-1 (H_B - h_cmg_B)``:

    sigma_dot = T(sigma) (omega - [BO](sigma) [0, -n, 0])          (Eq. 2)
    H_B_dot   = tau_env_B - omega x H_B                             (sum of Eq. 3 and 4)

The CMG momentum enters as an input ramped linearly over the step,
``h_cmg_B(t_k + s) = h_cmg_B + s h_cmg_dot_B``, and so does the environmental torque,
``tau(t_k + s) = tau_env_B + s tau_env_dot_B``. Because the CMG only moves momentum between
itself and the station, the plant conserves total (inertial) angular momentum whatever the
CMG does; only tau_env_B changes it. Fixed-step RK4, sub-stepped to at most
``max_internal_step``, in scalar Python; the MRP is switched to its shadow set whenever
``|sigma| > 1``. See readme.md for the variable table.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
from fmu_common import ZpmSlave

from zpm_models.interfaces import PLANT
from zpm_models.mission import paper_mission

_M = paper_mission()


class ZpmPlant(ZpmSlave):
    """Spacecraft plant of the robust-tracking ZPM (Zhang et al., Section 2)."""

    description = ("ZPM space-station plant: MRP attitude sigma_BO and total angular momentum "
                   "H_B, CMG momentum and environment torque as ramped inputs")
    STATE_ATTRS: ClassVar[tuple[str, ...]] = (
        "_y", "_Ji", "_started", "_n", "_t0", "_dt_max", "_nshadow")

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.declare(PLANT, _M)  # zpm_models.interfaces: the variable table
        self._y: list[float] = [0.0] * 6
        self._Ji: list[float] = [0.0] * 6
        self._started = False
        self._n = _M.orbit_rate
        self._t0 = _M.t0
        self._dt_max = 1.0
        self._nshadow = 0

    # ------------------------------------------------------------------ initialization
    def _J(self) -> np.ndarray:
        a, b, c, d, e, f = (self._v[i] for i in self.vr_J)
        return np.array([[a, b, c], [b, d, e], [c, e, f]])

    def initialize(self) -> None:
        v = self._v
        Ji = np.linalg.inv(self._J())
        self._Ji = [float(Ji[0, 0]), float(Ji[0, 1]), float(Ji[0, 2]),
                    float(Ji[1, 1]), float(Ji[1, 2]), float(Ji[2, 2])]
        self._n = v[self.vr_n]
        self._t0 = v[self.vr_t0]
        self._dt_max = v[self.vr_dtmax]
        s1, s2, s3 = v[self.vr_sigma0:self.vr_sigma0 + 3]
        ss = s1 * s1 + s2 * s2 + s3 * s3
        if ss > 1.0:
            s1, s2, s3 = -s1 / ss, -s2 / ss, -s3 / ss
        self._y[0:3] = [s1, s2, s3]
        self._started = False
        self._init_momentum()
        self._outputs(v[self.vr_h:self.vr_h + 3], v[self.vr_hd:self.vr_hd + 3],
                      v[self.vr_tau:self.vr_tau + 3])

    def _init_momentum(self) -> None:
        """H_B(t_start) = J omega0 + h_cmg_B (the input as it is now)."""
        v = self._v
        J = self._J()
        w0 = np.array(v[self.vr_omega0:self.vr_omega0 + 3])
        H = J @ w0 + np.array(v[self.vr_h:self.vr_h + 3])
        self._y[3:6] = [float(H[0]), float(H[1]), float(H[2])]

    # ------------------------------------------------------------------ step
    def step(self, t: float, h: float) -> None:
        v = self._v
        if not self._started:  # the master may have set h_cmg_B after initialization
            self._init_momentum()
            self._started = True
        h1, h2, h3 = v[self.vr_h:self.vr_h + 3]
        hd1, hd2, hd3 = v[self.vr_hd:self.vr_hd + 3]
        if v[self.vr_quad]:
            b1, b2, b3 = v[self.vr_hd0:self.vr_hd0 + 3]
            g1, g2, g3 = (hd1 - b1) / h, (hd2 - b2) / h, (hd3 - b3) / h
        else:
            b1, b2, b3 = hd1, hd2, hd3
            g1 = g2 = g3 = 0.0
        q1, q2, q3 = v[self.vr_tau:self.vr_tau + 3]
        qd1, qd2, qd3 = v[self.vr_taud:self.vr_taud + 3]
        a11, a12, a13, a22, a23, a33 = self._Ji
        n = self._n
        y = self._y
        s1, s2, s3, H1, H2, H3 = y

        def f(s1: float, s2: float, s3: float, H1: float, H2: float, H3: float,
              c: float) -> tuple[float, float, float, float, float, float]:
            # omega = J^-1 (H - h(c))
            e1 = H1 - h1 - (b1 + g1 * c) * c
            e2 = H2 - h2 - (b2 + g2 * c) * c
            e3 = H3 - h3 - (b3 + g3 * c) * c
            w1 = a11 * e1 + a12 * e2 + a13 * e3
            w2 = a12 * e1 + a22 * e2 + a23 * e3
            w3 = a13 * e1 + a23 * e2 + a33 * e3
            # omega_BO = omega - omega_o, omega_o = -n [BO] e_y (second column of [BO])
            ss = s1 * s1 + s2 * s2 + s3 * s3
            m = 1.0 - ss
            k = 1.0 / ((1.0 + ss) * (1.0 + ss))
            p1 = w1 + n * (k * (8.0 * s2 * s1 + 4.0 * m * s3))
            p2 = w2 + n * (1.0 + k * (8.0 * (s2 * s2 - ss)))
            p3 = w3 + n * (k * (8.0 * s2 * s3 - 4.0 * m * s1))
            # sigma_dot = 1/4 [(1 - s^2) p + 2 s x p + 2 s (s . p)]
            sp2 = 2.0 * (s1 * p1 + s2 * p2 + s3 * p3)
            sd1 = 0.25 * (m * p1 + 2.0 * (s2 * p3 - s3 * p2) + sp2 * s1)
            sd2 = 0.25 * (m * p2 + 2.0 * (s3 * p1 - s1 * p3) + sp2 * s2)
            sd3 = 0.25 * (m * p3 + 2.0 * (s1 * p2 - s2 * p1) + sp2 * s3)
            # H_dot = tau(c) - omega x H
            return (sd1, sd2, sd3,
                    q1 + qd1 * c - (w2 * H3 - w3 * H2),
                    q2 + qd2 * c - (w3 * H1 - w1 * H3),
                    q3 + qd3 * c - (w1 * H2 - w2 * H1))

        nsub = max(1, math.ceil(h / self._dt_max - 1e-9))
        dt = h / nsub
        half = 0.5 * dt
        for j in range(nsub):
            c0 = j * dt
            k1 = f(s1, s2, s3, H1, H2, H3, c0)
            k2 = f(s1 + half * k1[0], s2 + half * k1[1], s3 + half * k1[2],
                   H1 + half * k1[3], H2 + half * k1[4], H3 + half * k1[5], c0 + half)
            k3 = f(s1 + half * k2[0], s2 + half * k2[1], s3 + half * k2[2],
                   H1 + half * k2[3], H2 + half * k2[4], H3 + half * k2[5], c0 + half)
            k4 = f(s1 + dt * k3[0], s2 + dt * k3[1], s3 + dt * k3[2],
                   H1 + dt * k3[3], H2 + dt * k3[4], H3 + dt * k3[5], c0 + dt)
            w = dt / 6.0
            s1 += w * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
            s2 += w * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
            s3 += w * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2])
            H1 += w * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3])
            H2 += w * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4])
            H3 += w * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5])
            ss = s1 * s1 + s2 * s2 + s3 * s3
            if ss > 1.0:  # shadow set: the same attitude with |sigma| < 1
                s1, s2, s3 = -s1 / ss, -s2 / ss, -s3 / ss
                self._nshadow += 1
        chk = s1 + s2 + s3 + H1 + H2 + H3
        if chk - chk != 0.0:  # NaN or overflow: refuse the step, keep state and outputs
            raise FloatingPointError(f"state not finite after the step: sigma_BO = "
                                     f"{[s1, s2, s3]}, H_B = {[H1, H2, H3]} (inputs too large)")
        self._y = [s1, s2, s3, H1, H2, H3]
        # the rate at the step end: the ramp's slope there
        self._outputs((h1 + hd1 * h, h2 + hd2 * h, h3 + hd3 * h),
                      (b1 + 2.0 * g1 * h, b2 + 2.0 * g2 * h, b3 + 2.0 * g3 * h),
                      (q1 + qd1 * h, q2 + qd2 * h, q3 + qd3 * h), t + h)

    def _outputs(self, hc: Any, hd: Any, tau: Any, t: float | None = None) -> None:
        """Outputs at the communication point from the state and the CMG momentum ``hc``."""
        v = self._v
        s1, s2, s3, H1, H2, H3 = self._y
        a11, a12, a13, a22, a23, a33 = self._Ji
        e1, e2, e3 = H1 - hc[0], H2 - hc[1], H3 - hc[2]
        w1 = a11 * e1 + a12 * e2 + a13 * e3
        w2 = a12 * e1 + a22 * e2 + a23 * e3
        w3 = a13 * e1 + a23 * e2 + a33 * e3
        # omega_dot = J^-1 (tau - omega x H - h_dot)
        g1 = tau[0] - (w2 * H3 - w3 * H2) - hd[0]
        g2 = tau[1] - (w3 * H1 - w1 * H3) - hd[1]
        g3 = tau[2] - (w1 * H2 - w2 * H1) - hd[2]
        # H_O = [BO]^T H = H + k (8 s x (s x H) + 4 (1 - s^2) s x H)
        ss = s1 * s1 + s2 * s2 + s3 * s3
        k = 1.0 / ((1.0 + ss) * (1.0 + ss))
        m4 = 4.0 * (1.0 - ss)
        c1 = s2 * H3 - s3 * H2
        c2 = s3 * H1 - s1 * H3
        c3 = s1 * H2 - s2 * H1
        sH = s1 * H1 + s2 * H2 + s3 * H3
        O1 = H1 + k * (8.0 * (s1 * sH - ss * H1) + m4 * c1)
        O2 = H2 + k * (8.0 * (s2 * sH - ss * H2) + m4 * c2)
        O3 = H3 + k * (8.0 * (s3 * sH - ss * H3) + m4 * c3)
        # H_I = [OI]^T H_O, [OI] a rotation about y by -n (t - t0)
        a = -self._n * ((self._time if t is None else t) - self._t0)
        ca, sa = math.cos(a), math.sin(a)
        i = self.vr_sigma
        v[i:i + 3] = [s1, s2, s3]
        i = self.vr_omega
        v[i:i + 3] = [w1, w2, w3]
        i = self.vr_omegad
        v[i:i + 3] = [a11 * g1 + a12 * g2 + a13 * g3, a12 * g1 + a22 * g2 + a23 * g3,
                      a13 * g1 + a23 * g2 + a33 * g3]
        i = self.vr_H
        v[i:i + 3] = [H1, H2, H3]
        i = self.vr_HO
        v[i:i + 3] = [O1, O2, O3]
        i = self.vr_HI
        v[i:i + 3] = [ca * O1 + sa * O3, O2, -sa * O1 + ca * O3]
        i = self.vr_hend
        v[i:i + 3] = [float(hc[0]), float(hc[1]), float(hc[2])]
