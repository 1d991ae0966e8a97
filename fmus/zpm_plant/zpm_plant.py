"""ZpmPlant: the space station's attitude and total angular momentum (Eq. 2, 3 + 4, 7).

States ``y = [sigma_BO, H_B]`` with ``omega_BI_B = J^-1 (H_B - h_cmg_B)``:

    sigma_dot = T(sigma) (omega - [BO](sigma) [0, -n, 0])          (Eq. 2)
    H_B_dot   = tau_env_B - omega x H_B                             (sum of Eq. 3 and 4)

The CMG momentum enters as an input ramped linearly over the step,
``h_cmg_B(t_k + s) = h_cmg_B + s h_cmg_dot_B``, and so does the environmental torque,
``tau(t_k + s) = tau_env_B + s tau_env_dot_B``. Because the CMG only moves momentum between
itself and the station, the plant conserves total (inertial) angular momentum whatever the
CMG does; only tau_env_B changes it. Fixed-step RK4 (``ZpmSlave.rk4``), sub-stepped to at
most ``max_internal_step``, on the scalar kernel ``zpm_models.dynamics.plant_rhs_kernel``; the
MRP is switched to its shadow set whenever ``|sigma| > 1``. See readme.md for the variable
table.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from fmu_common import ZpmSlave

from zpm_models.dynamics import plant_rhs_kernel
from zpm_models.frames import dcm_OI_rows
from zpm_models.interfaces import PLANT
from zpm_models.mission import paper_mission
from zpm_models.mrp import dcm_rows, short_set_kernel
from zpm_models.vec3 import Mat, cross, mtv, mv, sub, xyz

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
        self._y[0:3] = short_set_kernel(xyz(v[self.vr_sigma0:self.vr_sigma0 + 3]))[0]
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
    def _J_inv(self) -> Mat:
        a11, a12, a13, a22, a23, a33 = self._Ji
        return (a11, a12, a13), (a12, a22, a23), (a13, a23, a33)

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
        Ji = self._J_inv()
        n = self._n

        def f(y: list[float], c: float, _: Any) -> tuple[float, ...]:
            # h_cmg and tau ramped over the step, then Eq. 2 and H_dot = tau - omega x H
            hc = (h1 + (b1 + g1 * c) * c, h2 + (b2 + g2 * c) * c, h3 + (b3 + g3 * c) * c)
            sd, Hd, _w = plant_rhs_kernel((y[0], y[1], y[2]), (y[3], y[4], y[5]), hc,
                                          (q1 + qd1 * c, q2 + qd2 * c, q3 + qd3 * c), Ji, n)
            return sd + Hd

        def short_set(y: list[float]) -> list[float]:
            s, switched = short_set_kernel((y[0], y[1], y[2]))
            if switched:  # shadow set: the same attitude with |sigma| < 1
                self._nshadow += 1
                return [*s, y[3], y[4], y[5]]
            return y

        y = self.rk4(f, self._y, h, self._dt_max, after=short_set)
        chk = sum(y)
        if chk - chk != 0.0:  # NaN or overflow: refuse the step, keep state and outputs
            raise FloatingPointError(f"state not finite after the step: sigma_BO = {y[0:3]}, "
                                     f"H_B = {y[3:6]} (inputs too large)")
        self._y = y
        # the rate at the step end: the ramp's slope there
        self._outputs((h1 + hd1 * h, h2 + hd2 * h, h3 + hd3 * h),
                      (b1 + 2.0 * g1 * h, b2 + 2.0 * g2 * h, b3 + 2.0 * g3 * h),
                      (q1 + qd1 * h, q2 + qd2 * h, q3 + qd3 * h), t + h)

    def _outputs(self, hc: Any, hd: Any, tau: Any, t: float | None = None) -> None:
        """Outputs at the communication point from the state and the CMG momentum ``hc``."""
        v = self._v
        y = self._y
        s, H = (y[0], y[1], y[2]), (y[3], y[4], y[5])
        Ji = self._J_inv()
        w = mv(Ji, sub(H, xyz(hc)))
        H_O = mtv(dcm_rows(s), H)  # Eq. 8
        OI = dcm_OI_rows(self._time if t is None else t, self._n, self._t0)
        i = self.vr_sigma
        v[i:i + 3] = s
        i = self.vr_omega
        v[i:i + 3] = w
        i = self.vr_omegad  # omega_dot = J^-1 (tau - omega x H - h_dot)
        v[i:i + 3] = mv(Ji, sub(sub(xyz(tau), cross(w, H)), xyz(hd)))
        i = self.vr_H
        v[i:i + 3] = H
        i = self.vr_HO
        v[i:i + 3] = H_O
        i = self.vr_HI
        v[i:i + 3] = mtv(OI, H_O)
        i = self.vr_hend
        v[i:i + 3] = [float(hc[0]), float(hc[1]), float(hc[2])]
