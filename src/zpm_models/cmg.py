"""The CMG array at momentum level (Section 4: no steering law, only the limits).

From a commanded torque ``u_cmd`` the array delivers ``u`` such that, with
``h_dot = u - omega x h`` (Eq. 4),

1. on the momentum envelope (``|h| >= h_max``, Eq. 5) only the part of ``h_dot`` that does
   not point outward is passed: ``h_dot <- h_dot - max(0, h_dot . e_h) e_h``;
2. the rate limit (Eq. 6) scales ``h_dot`` to ``|h_dot| <= hdot_max``.

``omega x h`` is normal to ``h``, so step 1 acts on the radial part of ``u`` alone and keeps
``|h|`` from growing; step 2 only shrinks ``h_dot`` and so keeps step 1's guarantee.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .mrp import cross

__all__ = ["CMGOutput", "limit_cmg_torque"]


class CMGOutput(NamedTuple):
    """What the array delivers (body frame)."""

    u_B: np.ndarray  # [Nm] delivered torque (the u of Eq. 3-4)
    h_dot_B: np.ndarray  # [Nm] resulting body-frame rate of the CMG momentum
    envelope_active: bool  # outward component removed on |h| >= h_max
    rate_active: bool  # |h_dot| clipped to hdot_max


def limit_cmg_torque(u_cmd_B: np.ndarray, h_cmg_B: np.ndarray, omega_BI_B: np.ndarray,
                     h_max: float, hdot_max: float,
                     on_envelope: bool | None = None) -> CMGOutput:
    """Apply the momentum and rate limits of Eq. 5-6 to a commanded torque.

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
    gyro = cross(omega_BI_B, h_cmg_B)
    h_dot = u_cmd_B - gyro
    h_norm = math.sqrt(float(h_cmg_B @ h_cmg_B))
    saturated = h_norm >= h_max if on_envelope is None else on_envelope
    envelope_active = False
    if saturated and h_norm > 0.0:
        e_h = h_cmg_B / h_norm
        radial = float(h_dot @ e_h)
        if radial > 0.0:
            h_dot = h_dot - radial * e_h
            envelope_active = True
    rate = math.sqrt(float(h_dot @ h_dot))
    rate_active = rate > hdot_max
    if rate_active:
        h_dot = h_dot * (hdot_max / rate)
    if not (envelope_active or rate_active):  # pass the command through bit for bit
        return CMGOutput(np.array(u_cmd_B, dtype=float), h_dot, False, False)
    return CMGOutput(h_dot + gyro, h_dot, envelope_active, rate_active)
