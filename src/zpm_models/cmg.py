"""The CMG array at momentum level (Section 4: no steering law, only the limits).

From a commanded torque ``u_cmd`` the array delivers ``u`` such that, with
``h_dot = u - omega x h`` (Eq. 4),

1. on the momentum envelope (``|h| >= h_max``, Eq. 5) only the part of ``h_dot`` that does
   not point outward is passed: ``h_dot <- h_dot - max(0, h_dot . e_h) e_h``;
2. the rate limit (Eq. 6) scales ``h_dot`` to ``|h_dot| <= hdot_max``.

``omega x h`` is normal to ``h``, so step 1 acts on the radial part of ``u`` alone and keeps
``|h|`` from growing; step 2 only shrinks ``h_dot`` and so keeps step 1's guarantee.

:func:`limit_h_dot` and :func:`limit_cmg_kernel` are the one implementation of these limits
(scalar kernels on 3-tuples of floats, complex numbers or CasADi symbols, see
:mod:`zpm_models.elementary`), used by :func:`limit_cmg_torque`, the double-gimbal array, the
truth model and the CMG FMUs.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from .elementary import ge, gt, if_else, logic_and, logic_or, norm3
from .vec3 import Vec, add, cross, dot, scale, sub, xyz

__all__ = ["ENVELOPE_TOL", "CMGOutput", "envelope_radius", "limit_cmg_kernel",
           "limit_cmg_torque", "limit_h_dot"]

#: Relative tolerance of the envelope test of the FMUs' sub-steps: a momentum projected onto
#: the sphere ``|h| = h_max`` may land a few ulps inside it and must still count as on it.
ENVELOPE_TOL = 1e-12


def envelope_radius(h_max: Any) -> Any:
    """``|h|`` from which the CMG momentum counts as on the envelope (Eq. 5) in the FMUs'
    sub-steps (Python and generated C): ``h_max (1 - ENVELOPE_TOL)``."""
    return h_max * (1.0 - ENVELOPE_TOL)


class CMGOutput(NamedTuple):
    """What the array delivers (body frame)."""

    u_B: np.ndarray  # [Nm] delivered torque (the u of Eq. 3-4)
    h_dot_B: np.ndarray  # [Nm] resulting body-frame rate of the CMG momentum
    envelope_active: bool  # outward component removed on |h| >= h_max
    rate_active: bool  # |h_dot| clipped to hdot_max


def limit_h_dot(h_dot_B: Vec, h_cmg_B: Vec, h_max: Any, hdot_max: Any,
                on_envelope: Any = None, sliding: Any = False) -> tuple[Vec, Any, Any]:
    """Eq. 5-6 on the unlimited rate ``h_dot_B = u_cmd - omega x h`` [Nm].

    Returns ``(h_dot_limited_B, envelope_active, rate_active)``.

    ``on_envelope`` forces the envelope test (an integrator that decides it once per step,
    or follows it by events); ``None`` decides from ``|h| >= h_max``. On the envelope the
    radial part ``(h_dot . h) / |h|^2 h`` is removed when it points outward, or whatever its
    sign with ``sliding`` (an event-driven integrator that holds ``|h| = h_max`` until the
    command turns inward). Norms are taken without overflow (:func:`norm3`), so a 1e155 Nm
    command saturates to ``hdot_max`` in its direction.
    """
    if on_envelope is False:  # known to be off the envelope (the FMUs' usual case)
        e, env = h_dot_B, False
    else:
        hn = norm3(*h_cmg_B)
        sat = ge(hn, h_max) if on_envelope is None else on_envelope
        nonzero = gt(hn, 0.0)
        hn_safe = if_else(nonzero, hn, 1.0)
        radial = dot(h_dot_B, h_cmg_B) / hn_safe
        env = logic_and(logic_and(sat, nonzero), logic_or(sliding, gt(radial, 0.0)))
        e = if_else(env, sub(h_dot_B, scale(radial / hn_safe, h_cmg_B)), h_dot_B)
    rate = norm3(*e)
    rate_active = gt(rate, hdot_max)
    if rate_active is False:  # a concrete answer: nothing to select (the hot path)
        return e, env, False
    e = if_else(rate_active, scale(hdot_max / if_else(rate_active, rate, 1.0), e), e)
    return e, env, rate_active


def limit_cmg_kernel(u_cmd_B: Vec, h_cmg_B: Vec, omega_BI_B: Vec, h_max: Any, hdot_max: Any,
                     on_envelope: Any = None, sliding: Any = False
                     ) -> tuple[Vec, Vec, Any, Any]:
    """Eq. 4-6: ``(u_B, h_dot_B, envelope_active, rate_active)`` from a commanded torque.

    ``h_dot = limit(u_cmd - omega x h)`` (:func:`limit_h_dot`) and ``u = h_dot + omega x h``;
    when no limit acts ``u`` is ``u_cmd`` bit for bit.
    """
    gyro = cross(omega_BI_B, h_cmg_B)
    h_dot, env, rate = limit_h_dot(sub(u_cmd_B, gyro), h_cmg_B, h_max, hdot_max, on_envelope,
                                   sliding)
    return if_else(logic_or(env, rate), add(h_dot, gyro), u_cmd_B), h_dot, env, rate


def limit_cmg_torque(u_cmd_B: np.ndarray, h_cmg_B: np.ndarray, omega_BI_B: np.ndarray,
                     h_max: float, hdot_max: float,
                     on_envelope: bool | None = None) -> CMGOutput:
    """Apply the momentum and rate limits of Eq. 5-6 to a commanded torque (numpy arrays;
    :func:`limit_cmg_kernel`).

    Parameters
    ----------
    u_cmd_B:
        Commanded torque [Nm], body frame.
    h_cmg_B, omega_BI_B:
        Current CMG momentum [Nms] and body rate [rad/s], body frame.
    h_max, hdot_max:
        Limits of Eq. 5 and 6.
    on_envelope:
        Force the envelope test (used by an event-driven integrator that knows it is sliding
        on the envelope); ``None`` decides from ``|h| >= h_max``.
    """
    u, h_dot, env, rate = limit_cmg_kernel(xyz(np.asarray(u_cmd_B, dtype=float)),
                                           xyz(h_cmg_B), xyz(omega_BI_B), h_max, hdot_max,
                                           on_envelope)
    return CMGOutput(np.array(u, dtype=float), np.array(h_dot), bool(env), bool(rate))
