"""ZpmCmg: the CMG array at momentum level (Eq. 4-6, Section 4: no steering law).

State ``h_cmg_B``. Over a step the inputs are extrapolated linearly,
``u_cmd(t_k + s) = u_cmd_B + s u_cmd_dot_B`` and ``omega(t_k + s) = omega_BI_B +
s omega_dot_BI_B``, and

    h_dot = limit(u_cmd - omega x h)                                   (Eq. 4)

is integrated with fixed-step RK4 (``ZpmSlave.rk4``, sub-steps of at most
``max_internal_step``; whether h is on the envelope is decided at the start of each sub-step
and kept for its four stages, as ``limit_h_dot(..., on_envelope=...)`` allows). ``limit`` is
the kernel zpm_models.cmg.limit_h_dot: on the envelope ``|h| >= h_max`` the outward radial
part of h_dot is removed (Eq. 5), then ``|h_dot|`` is scaled to at most ``hdot_max``
(Eq. 6). After a sub-step that ends outside the envelope, h is projected radially back onto
it. The delivered torque is ``u = h_dot + omega x h`` (``limit_cmg_kernel``).
"""

from __future__ import annotations

from typing import Any, ClassVar

from cmg_interface import input_curvature
from fmu_common import ZpmSlave

from zpm_models.cmg import limit_cmg_kernel, limit_h_dot
from zpm_models.elementary import norm3
from zpm_models.interfaces import CMG
from zpm_models.mission import paper_mission
from zpm_models.vec3 import Vec, cross, sub, xyz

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

    def _extrapolation(self, q: list[float]) -> Any:
        """``at(c) -> (u_cmd_B, omega_BI_B)``: the inputs extrapolated to offset ``c`` in the
        step, with half curvatures ``q``."""
        v = self._v
        u1, u2, u3 = v[self.vr_u:self.vr_u + 3]
        ud1, ud2, ud3 = v[self.vr_ud:self.vr_ud + 3]
        w1, w2, w3 = v[self.vr_w:self.vr_w + 3]
        wd1, wd2, wd3 = v[self.vr_wd:self.vr_wd + 3]
        uq1, uq2, uq3, wq1, wq2, wq3 = q

        def at(c: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
            cc = c * c
            return ((u1 + ud1 * c + uq1 * cc, u2 + ud2 * c + uq2 * cc, u3 + ud3 * c + uq3 * cc),
                    (w1 + wd1 * c + wq1 * cc, w2 + wd2 * c + wq2 * cc, w3 + wd3 * c + wq3 * cc))

        return at

    def step(self, t: float, h: float) -> None:
        v = self._v
        rates = v[self.vr_ud:self.vr_ud + 3] + v[self.vr_wd:self.vr_wd + 3]
        q = self._curv = input_curvature(rates, self._prev, self._order)
        hmax = self._hmax
        hsat2 = (hmax * (1.0 - _ENVELOPE_TOL)) ** 2
        hdmax = self._hdmax
        at = self._extrapolation(q)

        def f(x: list[float], c: float, sat: bool) -> Vec:
            u, w = at(c)
            return limit_h_dot(sub(u, cross(w, x)), x, hmax, hdmax, sat)[0]

        def on_envelope(x: list[float]) -> bool:
            # decided once per sub-step (as an event-driven integrator would): RK4 stage
            # points straddle the sphere
            return x[0] * x[0] + x[1] * x[1] + x[2] * x[2] >= hsat2

        def onto_envelope(x: list[float]) -> list[float]:
            hn = norm3(*x)
            return [x[0] * (hmax / hn), x[1] * (hmax / hn), x[2] * (hmax / hn)] \
                if hn > hmax else x

        h_old = self._h
        x1, x2, x3 = self.rk4(f, h_old, h, self._dt_max, mode=on_envelope,
                              after=onto_envelope)
        chk = x1 + x2 + x3
        if chk - chk != 0.0:  # NaN or overflow: refuse the step, keep state and outputs
            raise FloatingPointError(f"h_cmg_B not finite after the step: {[x1, x2, x3]} "
                                     "(inputs too large)")
        self._h = [x1, x2, x3]
        i = self.vr_hdm
        v[i:i + 3] = [(x1 - h_old[0]) / h, (x2 - h_old[1]) / h, (x3 - h_old[2]) / h]
        self._prev = [h, *rates]
        self._outputs(h, self._h)

    def _outputs(self, c: float, hv: list[float]) -> None:
        """h, limited h_dot, delivered u and flags at the communication point (offset c)."""
        v = self._v
        u, w = self._extrapolation(self._curv if c > 0.0 else [0.0] * 6)(c)
        x = xyz(hv)
        u_B, h_dot, env, rate = limit_cmg_kernel(u, x, w, self._hmax * (1.0 - _ENVELOPE_TOL),
                                                 self._hdmax)
        i = self.vr_h
        v[i:i + 3] = x
        i = self.vr_hd
        v[i:i + 3] = h_dot
        i = self.vr_uB
        v[i:i + 3] = u_B
        v[self.vr_env] = env
        v[self.vr_rate] = rate
        v[self.vr_hn] = norm3(*x)
