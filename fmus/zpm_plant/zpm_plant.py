"""ZpmPlant: the space station's attitude and total angular momentum (Eq. 2, 3 + 4, 7).

States ``y = [sigma_BO, H_B]`` with ``omega_BI_B = J^-1 (H_B - h_cmg_B)``:

    sigma_dot = T(sigma) (omega - [BO](sigma) [0, -n, 0])          (Eq. 2)
    H_B_dot   = tau_env_B - omega x H_B                             (sum of Eq. 3 and 4)

The CMG momentum enters as an input ramped linearly over the step,
``h_cmg_B(t_k + s) = h_cmg_B + s h_cmg_dot_B``, and so does the environmental torque,
``tau(t_k + s) = tau_env_B + s tau_env_dot_B``. Because the CMG only moves momentum between
itself and the station, the plant conserves total (inertial) angular momentum whatever the
CMG does; only tau_env_B changes it. Fixed-step RK4 (``ZpmSlave.rk4_traced``), sub-stepped to
at most ``max_internal_step``, on the scalar kernel ``zpm_models.dynamics.plant_rhs_kernel``;
the MRP is switched to its shadow set whenever ``|sigma| > 1``. The stages and the outputs
are the kernels traced once into straight-line Python (``zpm_models.pytrace``), bit for bit
their float evaluation. See readme.md for the variable table.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from fmu_common import ZpmSlave, rk4_program

from zpm_models.dynamics import plant_rhs_kernel
from zpm_models.frames import dcm_OI_rows
from zpm_models.interfaces import PLANT
from zpm_models.mission import paper_mission
from zpm_models.mrp import dcm_rows, short_set_kernel
from zpm_models.pytrace import compile_kernel, flatten
from zpm_models.vec3 import Mat, Vec, cross, mtv, mv, sub, xyz

_M = paper_mission()


def _J_inv_rows(a11: Any, a12: Any, a13: Any, a22: Any, a23: Any, a33: Any) -> Mat:
    """The symmetric ``J^-1`` from its six distinct entries."""
    return (a11, a12, a13), (a12, a22, a23), (a13, a23, a33)


def _stage(y: Vec, c: Any, P: Any, _m: Any) -> tuple[Any, ...]:
    """RK4 stage: h_cmg and tau ramped over the step (``P`` = h, its two rates' start and
    slope, tau, tau_dot, J^-1, n), then Eq. 2 and ``H_dot = tau - omega x H``."""
    h1, h2, h3, b1, b2, b3, g1, g2, g3, q1, q2, q3, qd1, qd2, qd3 = P[:15]
    hc = (h1 + (b1 + g1 * c) * c, h2 + (b2 + g2 * c) * c, h3 + (b3 + g3 * c) * c)
    sd, Hd, _w = plant_rhs_kernel((y[0], y[1], y[2]), (y[3], y[4], y[5]), hc,
                                  (q1 + qd1 * c, q2 + qd2 * c, q3 + qd3 * c),
                                  _J_inv_rows(*P[15:21]), P[21])
    return sd + Hd


def _short_set(y: Vec, _P: Any) -> tuple[tuple[Any, ...], Any]:
    """The shadow set whenever ``|sigma| > 1`` (the same attitude), and whether it switched."""
    s, switched = short_set_kernel((y[0], y[1], y[2]))
    return (*s, y[3], y[4], y[5]), switched


# the outputs of _outputs_kernel, in its order (declared consecutively)
_OUTPUT_NAMES = ("sigma_BO", "omega_BI_B", "omega_dot_BI_B", "H_B", "H_O", "H_I",
                 "h_cmg_used_B")


def _outputs_kernel(s1: Any, s2: Any, s3: Any, H1: Any, H2: Any, H3: Any, c1: Any, c2: Any,
                    c3: Any, d1: Any, d2: Any, d3: Any, q1: Any, q2: Any, q3: Any, t: Any,
                    n: Any, t0: Any, *Ji: Any) -> tuple[Vec, ...]:
    """The outputs (:data:`_OUTPUT_NAMES`) from the state and the CMG momentum ``c``, its
    rate ``d`` and the torque ``q`` at time t: sigma, omega, omega_dot = J^-1 (tau - omega x H
    - h_dot), H_B, H_O (Eq. 8), H_I and the CMG momentum used."""
    J_inv = _J_inv_rows(*Ji)
    s, H = (s1, s2, s3), (H1, H2, H3)
    w = mv(J_inv, sub(H, (c1, c2, c3)))
    H_O = mtv(dcm_rows(s), H)
    return (s, w, mv(J_inv, sub(sub((q1, q2, q3), cross(w, H)), (d1, d2, d3))), H, H_O,
            mtv(dcm_OI_rows(t, n, t0), H_O), (c1, c2, c3))


def _step_outputs(y: Vec, P: Any) -> tuple[Any, ...]:
    """The outputs at the step end: the ramps' ends at offset ``h = P[25]`` (``P[22:25]``
    the input h_cmg_dot_B, ``P[26]`` the end time, ``P[27]`` t0)."""
    h = P[25]
    return flatten(_outputs_kernel(
        *y, P[0] + P[22] * h, P[1] + P[23] * h, P[2] + P[24] * h,
        P[3] + 2.0 * P[6] * h, P[4] + 2.0 * P[7] * h, P[5] + 2.0 * P[8] * h,
        P[9] + P[12] * h, P[10] + P[13] * h, P[11] + P[14] * h, P[26], P[21], P[27],
        *P[15:21]))


_LOOP = rk4_program(_stage, 6, 28, after=_short_set, outputs=_step_outputs)  # once per process
_OUTPUTS = compile_kernel(_outputs_kernel, 24, "plant_outputs")


class ZpmPlant(ZpmSlave):
    """Spacecraft plant of the robust-tracking ZPM (Zhang et al., Section 2)."""

    description = ("ZPM space-station plant: MRP attitude sigma_BO and total angular momentum "
                   "H_B, CMG momentum and environment torque as ramped inputs")
    STATE_ATTRS: ClassVar[tuple[str, ...]] = (
        "_y", "_Ji", "_started", "_n", "_t0", "_dt_max", "_nshadow")

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.declare(PLANT, _M)  # zpm_models.interfaces: the variable table
        self._outs = self.output_slice(_OUTPUT_NAMES)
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
        # the outputs at the step end (the ramps' ends, the rate: the ramp's slope there)
        # come from the same generated function (_step_outputs)
        y, nshadow, o = self.rk4_traced(
            _LOOP, self._y, (h1, h2, h3, b1, b2, b3, g1, g2, g3, q1, q2, q3, qd1, qd2, qd3,
                             *self._Ji, self._n, hd1, hd2, hd3, h, t + h, self._t0),
            h, self._dt_max)
        self._nshadow += nshadow
        chk = sum(y)
        if chk - chk != 0.0:  # NaN or overflow: refuse the step, keep state and outputs
            raise FloatingPointError(f"state not finite after the step: sigma_BO = {y[0:3]}, "
                                     f"H_B = {y[3:6]} (inputs too large)")
        self._y = y
        v[self._outs] = o

    def _outputs(self, hc: Any, hd: Any, tau: Any) -> None:
        """Outputs at the start time from the state and the CMG momentum ``hc``, its rate
        ``hd`` and the torque ``tau``."""
        self._v[self._outs] = _OUTPUTS(*self._y, *hc, *hd, *tau, self._time, self._n,
                                       self._t0, *self._Ji)
