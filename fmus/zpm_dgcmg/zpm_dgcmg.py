"""ZpmDgcmg: four double-gimbal CMGs with a singularity-robust steering law (ISS-like).

A drop-in replacement for ZpmCmg: every variable of ZpmCmg, with the same name, causality,
unit and value reference, plus the gimbal angles and rates, the singularity measure, the
torque error and the gimbal-rate flag. The physics is zpm_models.dgcmg.DGCMGArray:

    h = h_w sum_i s_i(alpha_i, beta_i)                    array momentum, body frame
    h_dot_cmd = limit(u_cmd - omega x h)                  Eq. 4 with Eq. 5-6 (as ZpmCmg)
    delta_dot = A_n^T (A_n A_n^T + lambda I)^-1 h_dot_cmd / h_w,  lambda = l0 exp(-mu m)
    |delta_dot_j| <= gimbal_rate_max (uniform scaling)
    u = A delta_dot + omega x h                           delivered torque

State: the eight gimbal angles, integrated with fixed-step RK4 (sub-steps of at most
``max_internal_step``; the inputs extrapolated over the step as in ZpmCmg, linearly or, with
``extrapolation_order = 2``, quadratically with the curvature from the change of the input
rates since the previous step; whether h is on the envelope is decided once per sub-step).
The initial angles realise ``h0_cmg_B`` (minimum-norm Newton from a well-conditioned
configuration, DGCMGArray.gimbal_angles_for).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
from cmg_interface import input_curvature
from fmu_common import ZpmSlave

from zpm_models.cmg import envelope_radius
from zpm_models.dgcmg import DGCMGArray, command_kernel, momentum_kernel
from zpm_models.interfaces import DGCMG
from zpm_models.mission import paper_mission

_M = paper_mission()
_D = DGCMGArray()


class ZpmDgcmg(ZpmSlave):
    """Double-gimbal CMG array, singularity-robust inverse steering."""

    description = ("ZPM CMG array of four double-gimbal CMGs (ISS-like, about 4880 Nms each) "
                   "with gimbal-rate limits and a singularity-robust inverse steering law; "
                   "the interface of ZpmCmg plus gimbal angles and singularity measure")
    STATE_ATTRS: ClassVar[tuple[str, ...]] = ("_delta", "_ok", "_p", "_hmax", "_dt_max",
                                              "_prev", "_curv", "_order")

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        # ZpmCmg's variables (same value references) and the double-gimbal extras
        self.declare(DGCMG, _M, array=_D)
        self._delta: list[float] = [0.0] * 8
        self._ok = False
        self._array = _D
        self._p: tuple[float, ...] = _D.kernel_params()
        self._hmax = _D.h_max
        self._dt_max = 1.0
        self._prev: list[float] = []  # [h_step, u_cmd_dot(3), omega_dot(3)] of the last step
        self._curv: list[float] = [0.0] * 6  # half curvatures of u_cmd, omega this step
        self._order = 2

    def validate_parameters(self) -> list[str]:
        msgs = super().validate_parameters()  # the mission's: |h0_cmg_B| <= h_max
        v = self._v
        h0 = np.array(v[self.vr_h0:self.vr_h0 + 3])
        hn = float(np.linalg.norm(h0))
        cap = min(v[self.vr_hmax], 4.0 * v[self.vr_hw])
        if msgs:
            return msgs
        if hn > cap:
            return [f"h0_cmg_B = {h0.tolist()!r} rejected: its norm {hn!r} must be <= "
                    f"min(h_max, 4 h_wheel) = {cap!r} N.m.s"]
        return []

    def initialize(self) -> None:
        v = self._v
        self._array = DGCMGArray(h_wheel=v[self.vr_hw], gimbal_rate_max=v[self.vr_gmax],
                                 sr_lambda0=v[self.vr_l0], sr_mu=v[self.vr_mu],
                                 h_max=v[self.vr_hmax], hdot_max=v[self.vr_hdmax])
        h0 = np.array(v[self.vr_h0:self.vr_h0 + 3])
        try:
            d = self._array.gimbal_angles_for(h0)
        except ValueError as exc:
            self.error("h0_cmg_B", f"h0_cmg_B = {h0.tolist()!r} rejected: {exc}")
            return
        self._delta = d.tolist()
        self._p = self._array.kernel_params()
        self._hmax = self._array.h_max
        self._dt_max = v[self.vr_dtmax]
        self._order = int(v[self.vr_order])
        self._prev = []
        self._curv = [0.0] * 6
        self._ok = True
        self._outputs(0.0, self._delta)

    def _on_envelope(self, d: list[float]) -> bool:
        h1, h2, h3 = momentum_kernel(self._p, d)
        return h1 * h1 + h2 * h2 + h3 * h3 >= envelope_radius(self._hmax) ** 2

    def step(self, t: float, h: float) -> None:
        if not self._ok:
            raise RuntimeError("no valid initial gimbal configuration")
        v = self._v
        p = self._p
        u1, u2, u3 = v[self.vr_u:self.vr_u + 3]
        ud1, ud2, ud3 = v[self.vr_ud:self.vr_ud + 3]
        w1, w2, w3 = v[self.vr_w:self.vr_w + 3]
        wd1, wd2, wd3 = v[self.vr_wd:self.vr_wd + 3]
        q = input_curvature((ud1, ud2, ud3, wd1, wd2, wd3), self._prev, self._order)
        self._curv = q
        uq1, uq2, uq3, wq1, wq2, wq3 = q

        def f(d: list[float], c: float, sat: bool) -> list[float]:
            cc = c * c
            return command_kernel(
                p, d, (u1 + c * ud1 + cc * uq1, u2 + c * ud2 + cc * uq2, u3 + c * ud3 + cc * uq3),
                (w1 + c * wd1 + cc * wq1, w2 + c * wd2 + cc * wq2, w3 + c * wd3 + cc * wq3),
                sat)[0]

        h_old = momentum_kernel(p, self._delta)
        d = self.rk4(f, list(self._delta), h, self._dt_max, mode=self._on_envelope)
        chk = sum(d)
        if chk - chk != 0.0:  # NaN or overflow: refuse the step, keep state and outputs
            raise FloatingPointError(f"gimbal angles not finite after the step: {d} "
                                     "(inputs too large)")
        d = [math.remainder(x, 2.0 * math.pi) for x in d]  # angles in [-pi, pi]
        h_new = momentum_kernel(p, d)
        self._delta = d
        self._prev = [h, ud1, ud2, ud3, wd1, wd2, wd3]
        i = self.vr_hdm
        v[i:i + 3] = [(a - b) / h for a, b in zip(h_new, h_old, strict=True)]
        self._outputs(h, d)

    def _outputs(self, c: float, d: list[float]) -> None:
        """Momentum, delivered rate and torque, flags and gimbal data at offset c."""
        v = self._v
        q = self._curv if c > 0.0 else [0.0] * 6
        cc = c * c
        u = [x + c * y + cc * z for x, y, z in zip(v[self.vr_u:self.vr_u + 3],
                                                   v[self.vr_ud:self.vr_ud + 3], q[:3],
                                                   strict=True)]
        w = [x + c * y + cc * z for x, y, z in zip(v[self.vr_w:self.vr_w + 3],
                                                   v[self.vr_wd:self.vr_wd + 3], q[3:],
                                                   strict=True)]
        dd, r = command_kernel(self._p, d, u, w, self._on_envelope(d))
        h1, h2, h3, hd1, hd2, hd3, ub1, ub2, ub3, m, _lam, env, rate, grate = r
        i = self.vr_h
        v[i:i + 3] = [h1, h2, h3]
        i = self.vr_hd
        v[i:i + 3] = [hd1, hd2, hd3]
        i = self.vr_uB
        v[i:i + 3] = [ub1, ub2, ub3]
        i = self.vr_err
        v[i:i + 3] = [ub1 - u[0], ub2 - u[1], ub3 - u[2]]
        v[self.vr_env] = env
        v[self.vr_rate] = rate
        v[self.vr_grate] = grate
        v[self.vr_hn] = math.sqrt(h1 * h1 + h2 * h2 + h3 * h3)
        v[self.vr_m] = m
        for k in range(4):
            v[self.vr_al[k]] = d[k]
            v[self.vr_be[k]] = d[4 + k]
            v[self.vr_ald[k]] = dd[k]
            v[self.vr_bed[k]] = dd[4 + k]
