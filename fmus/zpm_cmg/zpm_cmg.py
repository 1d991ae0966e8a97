"""ZpmCmg: the CMG array at momentum level (Eq. 4-6, Section 4: no steering law).

State ``h_cmg_B``. Over a step the inputs are extrapolated linearly,
``u_cmd(t_k + s) = u_cmd_B + s u_cmd_dot_B`` and ``omega(t_k + s) = omega_BI_B +
s omega_dot_BI_B``, and

    h_dot = limit(u_cmd - omega x h)                                   (Eq. 4)

is integrated with fixed-step RK4 (sub-steps of at most ``max_internal_step``; whether h is
on the envelope is decided at the start of each sub-step and kept for its four stages, as
``limit_cmg_torque(..., on_envelope=...)`` allows). ``limit`` is
zpm_models.cmg.limit_cmg_torque: on the envelope ``|h| >= h_max`` the outward radial part of
h_dot is removed (Eq. 5), then ``|h_dot|`` is scaled to at most ``hdot_max`` (Eq. 6). After a
sub-step that ends outside the envelope, h is projected radially back onto it. The delivered
torque is ``u = h_dot + omega x h``. Scalar Python; checked against the numpy function in
tests/fmus.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

from cmg_interface import input_curvature
from fmu_common import ZpmSlave

from zpm_models.interfaces import CMG
from zpm_models.mission import paper_mission

_M = paper_mission()
_ENVELOPE_TOL = 1e-12  # relative: |h| >= h_max (1 - tol) counts as on the envelope


class ZpmCmg(ZpmSlave):
    """CMG array with momentum envelope and rate limit."""

    description = ("ZPM CMG array at momentum level: h_dot = u_cmd - omega x h with the "
                   "momentum-envelope and rate limits of Eq. 5-6")
    STATE_ATTRS: ClassVar[tuple[str, ...]] = ("_h", "_hmax", "_hdmax", "_dt_max", "_prev",
                                              "_curv", "_order")

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.declare(CMG, _M)  # zpm_models.interfaces, shared with ZpmDgcmg
        self._h: list[float] = [0.0, 0.0, 0.0]
        self._hmax = _M.cmg.h_max
        self._hdmax = _M.cmg.hdot_max
        self._dt_max = 1.0
        self._prev: list[float] = []  # [h_step, u_cmd_dot(3), omega_dot(3)] of the last step
        self._curv: list[float] = [0.0] * 6  # half curvatures of u_cmd, omega this step
        self._order = 2

    def initialize(self) -> None:
        v = self._v
        self._h = list(v[self.vr_h0:self.vr_h0 + 3])
        self._hmax = v[self.vr_hmax]
        self._hdmax = v[self.vr_hdmax]
        self._dt_max = v[self.vr_dtmax]
        self._order = int(v[self.vr_order])
        self._prev = []
        self._curv = [0.0] * 6
        self._outputs(0.0, self._h)

    def step(self, t: float, h: float) -> None:
        v = self._v
        u1, u2, u3 = v[self.vr_u:self.vr_u + 3]
        ud1, ud2, ud3 = v[self.vr_ud:self.vr_ud + 3]
        w1, w2, w3 = v[self.vr_w:self.vr_w + 3]
        wd1, wd2, wd3 = v[self.vr_wd:self.vr_wd + 3]
        q = input_curvature((ud1, ud2, ud3, wd1, wd2, wd3), self._prev, self._order)
        self._curv = q
        uq1, uq2, uq3, wq1, wq2, wq3 = q
        hmax = self._hmax
        hsat2 = (hmax * (1.0 - _ENVELOPE_TOL)) ** 2
        hdmax = self._hdmax

        def f(x1: float, x2: float, x3: float, c: float, sat: bool
              ) -> tuple[float, float, float]:
            cc = c * c
            a1, a2, a3 = w1 + wd1 * c + wq1 * cc, w2 + wd2 * c + wq2 * cc, w3 + wd3 * c + wq3 * cc
            e1 = u1 + ud1 * c + uq1 * cc - (a2 * x3 - a3 * x2)
            e2 = u2 + ud2 * c + uq2 * cc - (a3 * x1 - a1 * x3)
            e3 = u3 + ud3 * c + uq3 * cc - (a1 * x2 - a2 * x1)
            if sat:
                hn = math.sqrt(x1 * x1 + x2 * x2 + x3 * x3)
                rad = (e1 * x1 + e2 * x2 + e3 * x3) / hn
                if rad > 0.0:
                    g = rad / hn
                    e1, e2, e3 = e1 - g * x1, e2 - g * x2, e3 - g * x3
            rate = math.sqrt(e1 * e1 + e2 * e2 + e3 * e3)
            if rate > hdmax:
                g = hdmax / rate
                e1, e2, e3 = e1 * g, e2 * g, e3 * g
            return e1, e2, e3

        x1, x2, x3 = self._h
        nsub = max(1, math.ceil(h / self._dt_max - 1e-9))
        dt = h / nsub
        half = 0.5 * dt
        for j in range(nsub):
            c0 = j * dt
            # on the envelope or not is decided once per sub-step (as an event-driven
            # integrator would): RK4 stage points straddle the sphere
            sat = x1 * x1 + x2 * x2 + x3 * x3 >= hsat2
            k1 = f(x1, x2, x3, c0, sat)
            k2 = f(x1 + half * k1[0], x2 + half * k1[1], x3 + half * k1[2], c0 + half, sat)
            k3 = f(x1 + half * k2[0], x2 + half * k2[1], x3 + half * k2[2], c0 + half, sat)
            k4 = f(x1 + dt * k3[0], x2 + dt * k3[1], x3 + dt * k3[2], c0 + dt, sat)
            w = dt / 6.0
            x1 += w * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
            x2 += w * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
            x3 += w * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2])
            hn = math.sqrt(x1 * x1 + x2 * x2 + x3 * x3)
            if hn > hmax:  # back onto the envelope
                g = hmax / hn
                x1, x2, x3 = x1 * g, x2 * g, x3 * g
        chk = x1 + x2 + x3
        if chk - chk != 0.0:  # NaN or overflow: refuse the step, keep state and outputs
            raise FloatingPointError(f"h_cmg_B not finite after the step: {[x1, x2, x3]} "
                                     "(inputs too large)")
        h_old = self._h
        self._h = [x1, x2, x3]
        i = self.vr_hdm
        v[i:i + 3] = [(x1 - h_old[0]) / h, (x2 - h_old[1]) / h, (x3 - h_old[2]) / h]
        self._prev = [h, ud1, ud2, ud3, wd1, wd2, wd3]
        self._outputs(h, self._h)

    def _outputs(self, c: float, hv: list[float]) -> None:
        """h, limited h_dot, delivered u and flags at the communication point (offset c)."""
        v = self._v
        x1, x2, x3 = hv
        u1, u2, u3 = v[self.vr_u:self.vr_u + 3]
        ud1, ud2, ud3 = v[self.vr_ud:self.vr_ud + 3]
        w1, w2, w3 = v[self.vr_w:self.vr_w + 3]
        wd1, wd2, wd3 = v[self.vr_wd:self.vr_wd + 3]
        uq1, uq2, uq3, wq1, wq2, wq3 = self._curv if c > 0.0 else (0.0,) * 6
        cc = c * c
        a1, a2, a3 = w1 + wd1 * c + wq1 * cc, w2 + wd2 * c + wq2 * cc, w3 + wd3 * c + wq3 * cc
        c1, c2, c3 = u1 + ud1 * c + uq1 * cc, u2 + ud2 * c + uq2 * cc, u3 + ud3 * c + uq3 * cc
        g1 = a2 * x3 - a3 * x2
        g2 = a3 * x1 - a1 * x3
        g3 = a1 * x2 - a2 * x1
        e1, e2, e3 = c1 - g1, c2 - g2, c3 - g3
        hn = math.sqrt(x1 * x1 + x2 * x2 + x3 * x3)
        env = False
        if hn >= self._hmax * (1.0 - _ENVELOPE_TOL) and hn > 0.0:
            rad = (e1 * x1 + e2 * x2 + e3 * x3) / hn
            if rad > 0.0:
                g = rad / hn
                e1, e2, e3 = e1 - g * x1, e2 - g * x2, e3 - g * x3
                env = True
        rate = math.sqrt(e1 * e1 + e2 * e2 + e3 * e3)
        rate_active = rate > self._hdmax
        if rate_active:
            g = self._hdmax / rate
            e1, e2, e3 = e1 * g, e2 * g, e3 * g
        i = self.vr_h
        v[i:i + 3] = [x1, x2, x3]
        i = self.vr_hd
        v[i:i + 3] = [e1, e2, e3]
        i = self.vr_uB
        v[i:i + 3] = ([e1 + g1, e2 + g2, e3 + g3] if (env or rate_active) else [c1, c2, c3])
        v[self.vr_env] = env
        v[self.vr_rate] = rate_active
        v[self.vr_hn] = hn
