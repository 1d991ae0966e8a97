"""How coarse the communication step may be for the tracking loop of Eq. 27/32.

The guidance closes the loop ``Delta v = k_p Delta sigma + k_d Delta sigma_dot`` (Eq. 27,
gains ``k_p = -omega_n^2``, ``k_d = -2 omega_n zeta`` of Eq. 32) around the feedback-
linearised double integrator of Eq. 24-26. In the co-simulation it is sampled: the command
is computed from the outputs at the start of a communication step, held for the step, and
reaches the plant one step late (Gauss-Seidel through the CMG FMU). Per axis that is::

    x_{k+1} = [[1, h], [0, 1]] x_k + [h^2/2, h] v_k,   v_{k+1} = [k_p, k_d] x_k

:func:`tracking_step_limits` gives, from the gains alone,

* ``stable``: the step at which this sampled loop loses stability (spectral radius 1);
  above it ``zpm run`` refuses the step;
* ``accurate``: the largest step at which its dominant pole is within
  :data:`POLE_TOLERANCE` of the continuous loop's ``exp(s h)`` (relative to ``|exp(s h) - 1|``,
  the pole's motion over one step); above it ``zpm run`` warns.

See docs/reliability.md ("Communication step and the tracking bandwidth") for the
measured breakdown that these bounds are compared with.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from zpm_models.mission import MissionData

# [s] meets 1 Nms / 1e-3 deg against the truth model (tests/test_cosim.py)
DEFAULT_STEP = 1.0

__all__ = ["MAX_COMM_STEPS", "POLE_TOLERANCE", "StepLimits", "check_mission_step",
           "check_step", "tracking_step_limits"]

#: Relative error of the sampled loop's dominant pole that the accuracy bound allows.
POLE_TOLERANCE = 0.02

#: At most this many communication steps over the horizon (10^6 steps of the four FMUs are
#: a few minutes per maneuver): a step of 1e-300 s is an error, not an endless run.
MAX_COMM_STEPS = 1_000_000


@dataclass(frozen=True)
class StepLimits:
    """Communication-step bounds [s] of the sampled tracking loop (Eq. 27/32)."""

    accurate: float
    stable: float


def _loop(h: float, omega_n: float, zeta: float) -> np.ndarray:
    """The sampled loop's transition matrix (state sigma, sigma_dot, held v)."""
    kp, kd = -omega_n**2, -2.0 * omega_n * zeta
    return np.array([[1.0, h, 0.5 * h * h], [0.0, 1.0, h], [kp, kd, 0.0]])


def _radius(h: float, omega_n: float, zeta: float) -> float:
    return float(max(abs(np.linalg.eigvals(_loop(h, omega_n, zeta)))))


def _pole_error(h: float, omega_n: float, zeta: float) -> float:
    s = omega_n * complex(-zeta, math.sqrt(max(0.0, 1.0 - zeta * zeta)))
    z = cmath.exp(s * h)
    poles = np.linalg.eigvals(_loop(h, omega_n, zeta))
    return float(min(abs(poles - z)) / abs(z - 1.0))


def _bisect(bad: object, lo: float, hi: float) -> float:
    """The boundary between ``not bad(lo)`` and ``bad(hi)`` to 1e-9 relative."""
    f = bad  # type: ignore[assignment]
    while hi - lo > 1e-9 * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if f(mid) else (mid, hi)  # type: ignore[operator]
    return lo


def tracking_step_limits(omega_n: float, zeta: float) -> StepLimits:
    """:class:`StepLimits` of the tracking gains ``omega_n`` [rad/s] and ``zeta`` (Eq. 32)."""
    if not (math.isfinite(omega_n) and omega_n > 0 and math.isfinite(zeta) and zeta > 0):
        raise ValueError(f"gains: omega_n and zeta must be positive, got {omega_n}, {zeta}")
    hi = 1.0 / omega_n
    while _radius(hi, omega_n, zeta) < 1.0:
        hi *= 2.0
    stable = _bisect(lambda h: _radius(h, omega_n, zeta) >= 1.0, 0.0, hi)
    accurate = _bisect(lambda h: _pole_error(h, omega_n, zeta) > POLE_TOLERANCE, 0.0, stable)
    return StepLimits(accurate=accurate, stable=stable)


def check_step(step: float, horizon: float, omega_n: float, zeta: float,
               option: str = "--step") -> str | None:
    """Validate a communication step; returns a warning text or ``None``.

    Raises
    ------
    ValueError
        Not a finite positive number, longer than the horizon, more than
        :data:`MAX_COMM_STEPS` steps, or above the stability bound of the sampled tracking
        loop; the message names ``option`` and the bound.
    """
    if isinstance(step, bool) or not isinstance(step, int | float) or \
            not (math.isfinite(step) and step > 0):
        raise ValueError(f"{option}: must be a positive finite number of seconds, "
                         f"got {step!r}")
    if step > horizon:
        raise ValueError(f"{option}: {step:g} s is longer than the maneuver ({horizon:g} s)")
    if horizon / step > MAX_COMM_STEPS:
        raise ValueError(f"{option}: {step:g} s makes {horizon / step:.3g} steps over "
                         f"{horizon:g} s; at most {MAX_COMM_STEPS} (step >= "
                         f"{horizon / MAX_COMM_STEPS:g} s)")
    lim = tracking_step_limits(omega_n, zeta)
    gains = f"omega_n = {omega_n:g} rad/s, zeta = {zeta:g} (Eq. 32)"
    if step >= lim.stable:
        raise ValueError(f"{option}: {step:g} s is too coarse for the tracking loop: the "
                         f"sampled loop of {gains} is unstable from {lim.stable:.3g} s; "
                         f"use a step below {lim.accurate:.3g} s for accurate tracking")
    if step > lim.accurate:
        return (f"{option}: {step:g} s exceeds {lim.accurate:.3g} s, the step up to which "
                f"the sampled tracking loop of {gains} stays within "
                f"{100 * POLE_TOLERANCE:g} % of the continuous one (unstable from "
                f"{lim.stable:.3g} s): expect degraded tracking, the robust strategies "
                f"first")
    return None


def check_mission_step(step: float, mission: MissionData, option: str = "--step") -> str | None:
    """:func:`check_step` against a mission's horizon and tracking gains ``omega_n``,
    ``zeta`` (Eq. 32): a scenario's, with its ``[gains]``, not the paper's."""
    return check_step(step, mission.tf - mission.t0, mission.gains.omega_n, mission.gains.zeta,
                      option=option)
