"""ZpmCmg: the CMG array at momentum level (Eq. 4-6, Section 4: no steering law).

State ``h_cmg_B``. Over a step the inputs are extrapolated linearly,
``u_cmd(t_k + s) = u_cmd_B + s u_cmd_dot_B`` and ``omega(t_k + s) = omega_BI_B +
s omega_dot_BI_B``, and

    h_dot = limit(u_cmd - omega x h)                                   (Eq. 4)

is integrated with fixed-step RK4 (``ZpmSlave.rk4_traced``, sub-steps of at most
``max_internal_step``; whether h is on the envelope is decided at the start of each sub-step
and kept for its four stages, as ``limit_h_dot(..., on_envelope=...)`` allows). ``limit`` is
the kernel zpm_models.cmg.limit_h_dot: on the envelope ``|h| >= h_max`` the outward radial
part of h_dot is removed (Eq. 5), then ``|h_dot|`` is scaled to at most ``hdot_max``
(Eq. 6). After a sub-step that ends outside the envelope, h is projected radially back onto
it. The delivered torque is ``u = h_dot + omega x h`` (``limit_cmg_kernel``). Stages and
outputs are the kernels traced once into straight-line Python (``zpm_models.pytrace``).
"""

from __future__ import annotations

from typing import Any, ClassVar

from cmg_interface import input_curvature
from fmu_common import ZpmSlave, rk4_program

from zpm_models.cmg import envelope_radius, limit_cmg_kernel, limit_h_dot
from zpm_models.elementary import gt, if_else, norm3
from zpm_models.interfaces import CMG
from zpm_models.mission import paper_mission
from zpm_models.pytrace import compile_kernel
from zpm_models.vec3 import Vec, cross, sub

_M = paper_mission()


def _inputs_at(c: Any, P: Any) -> tuple[Vec, Vec]:
    """``(u_cmd_B, omega_BI_B)`` extrapolated to offset ``c`` in the step: ``P`` holds the
    values, rates and half curvatures of both (18 numbers)."""
    u1, u2, u3, ud1, ud2, ud3, w1, w2, w3, wd1, wd2, wd3, uq1, uq2, uq3, wq1, wq2, wq3 = P[:18]
    cc = c * c
    return ((u1 + ud1 * c + uq1 * cc, u2 + ud2 * c + uq2 * cc, u3 + ud3 * c + uq3 * cc),
            (w1 + wd1 * c + wq1 * cc, w2 + wd2 * c + wq2 * cc, w3 + wd3 * c + wq3 * cc))


def _stage(x: Vec, c: Any, P: Any, sat: bool) -> Vec:
    """RK4 stage: Eq. 4-6 on the extrapolated inputs; ``P[18:21]`` = h_max, hdot_max,
    (h_max (1 - tol))^2."""
    u, w = _inputs_at(c, P)
    return limit_h_dot(sub(u, cross(w, x)), x, P[18], P[19], sat)[0]


def _on_envelope(x: Vec, P: Any) -> Any:
    # decided once per sub-step (as an event-driven integrator would): RK4 stage points
    # straddle the sphere
    return x[0] * x[0] + x[1] * x[1] + x[2] * x[2] >= P[20]


def _onto_envelope(x: Vec, P: Any) -> tuple[Vec, bool]:
    """After a sub-step that ends outside the envelope, h projected radially back onto it."""
    hmax = P[18]
    hn = norm3(*x)
    out = gt(hn, hmax)
    k = hmax / if_else(out, hn, 1.0)
    return if_else(out, (x[0] * k, x[1] * k, x[2] * k), x), False


def _outputs_kernel(*a: Any) -> tuple[Any, ...]:
    """h, limited h_dot, delivered u, flags and |h| at offset ``a[0]`` from h ``a[1:4]``, the
    input data ``a[4:22]`` (as ``P``) and the envelope radius and rate limit ``a[22:24]``."""
    u, w = _inputs_at(a[0], a[4:22])
    x = a[1:4]
    return (*limit_cmg_kernel(u, x, w, a[22], a[23]), norm3(*x))


# the outputs of _step_outputs, in its order (declared consecutively)
_OUTPUT_NAMES = ("h_cmg_B", "h_cmg_dot_B", "h_cmg_dot_mean_B", "u_B", "envelope_active",
                 "rate_active", "h_cmg_norm")


def _step_outputs(x: Vec, P: Any) -> tuple[Any, ...]:
    """The outputs (:data:`_OUTPUT_NAMES`) at the step end ``h = P[22]`` from the new h,
    ``P[21]`` = h_max (1 - tol) and the momentum at the step start ``P[23:26]``."""
    h = P[22]
    u_B, h_dot, env, rate, hn = _outputs_kernel(h, *x, *P[0:18], P[21], P[19])
    return (*x, *h_dot, (x[0] - P[23]) / h, (x[1] - P[24]) / h, (x[2] - P[25]) / h, *u_B,
            env, rate, hn)


_LOOP = rk4_program(_stage, 3, 26, mode=_on_envelope, after=_onto_envelope,
                    outputs=_step_outputs)
_OUTPUTS = compile_kernel(_outputs_kernel, 24, "cmg_outputs")


class ZpmCmg(ZpmSlave):
    """CMG array with momentum envelope and rate limit."""

    description = ("ZPM CMG array at momentum level: h_dot = u_cmd - omega x h with the "
                   "momentum-envelope and rate limits of Eq. 5-6")
    STATE_ATTRS: ClassVar[tuple[str, ...]] = ("_h", "_hmax", "_hdmax", "_dt_max", "_prev",
                                              "_curv", "_order")

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.declare(CMG, _M)  # zpm_models.interfaces, shared with ZpmDgcmg
        self._outs = self.output_slice(_OUTPUT_NAMES)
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

    def _input_data(self, q: list[float]) -> list[float]:
        """The inputs, their rates and the half curvatures ``q``: the ``P`` of
        :func:`_inputs_at`."""
        v = self._v
        return [*v[self.vr_u:self.vr_u + 3], *v[self.vr_ud:self.vr_ud + 3],
                *v[self.vr_w:self.vr_w + 3], *v[self.vr_wd:self.vr_wd + 3], *q]

    def step(self, t: float, h: float) -> None:
        v = self._v
        rates = v[self.vr_ud:self.vr_ud + 3] + v[self.vr_wd:self.vr_wd + 3]
        q = self._curv = input_curvature(rates, self._prev, self._order)
        hmax = self._hmax
        h_old = self._h
        r = envelope_radius(hmax)
        P = [*self._input_data(q), hmax, self._hdmax, r ** 2, r, h, *h_old]
        x, _, o = self.rk4_traced(_LOOP, h_old, P, h, self._dt_max)  # o: _step_outputs
        chk = x[0] + x[1] + x[2]
        if chk - chk != 0.0:  # NaN or overflow: refuse the step, keep state and outputs
            raise FloatingPointError(f"h_cmg_B not finite after the step: {x} "
                                     "(inputs too large)")
        self._h = x
        self._prev = [h, *rates]
        v[self._outs] = o

    def _outputs(self, c: float, hv: list[float]) -> None:
        """h, limited h_dot, delivered u and flags at the start (offset c = 0)."""
        v = self._v
        o = _OUTPUTS(c, *hv, *self._input_data(self._curv if c > 0.0 else [0.0] * 6),
                     envelope_radius(self._hmax), self._hdmax)
        i = self.vr_h
        v[i:i + 3] = hv
        i = self.vr_hd
        v[i:i + 3] = o[3:6]
        i = self.vr_uB
        v[i:i + 3] = o[0:3]
        v[self.vr_env] = o[6]
        v[self.vr_rate] = o[7]
        v[self.vr_hn] = o[8]
