"""Eq. 33's disturbance profile by properties that pin it down, not by its formula typed
again: 1 at mid-maneuver, symmetric, zeros of order 6 at t0 and tf, and the impulse
4096 B(7, 7) (t_f - t_0) (found by a mutation of the exponent that only the rate-consistency
test of the environment FMU noticed)."""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import quad

from zpm_models.environment import disturbance_profile, disturbance_profile_rate

T0, TF = 100.0, 6100.0


def test_profile_is_one_at_mid_and_symmetric():
    assert disturbance_profile(0.5 * (T0 + TF), T0, TF) == 1.0
    t = np.linspace(T0, TF, 41)
    np.testing.assert_allclose(disturbance_profile(t, T0, TF),
                               disturbance_profile(T0 + TF - t, T0, TF), rtol=1e-12, atol=0)


def test_zeros_at_the_ends_are_of_order_six():
    for eps in (1e-2, 1e-3):
        near = disturbance_profile(T0 + eps * (TF - T0), T0, TF)
        # (2 s)^6 (2 - 2 s)^6 = 4096 s^6 (1 - s)^6 ~ 4096 s^6
        assert math.isclose(near / eps**6, 4096.0 * (1 - eps) ** 6, rel_tol=1e-9)


def test_impulse_is_the_beta_integral():
    impulse, _ = quad(disturbance_profile, T0, TF, args=(T0, TF), epsabs=0, epsrel=1e-12)
    beta_7_7 = math.factorial(6) ** 2 / math.factorial(13)
    assert math.isclose(impulse, 4096.0 * beta_7_7 * (TF - T0), rel_tol=1e-10)
    # and the rate integrates to the profile
    rise, _ = quad(disturbance_profile_rate, T0, 0.5 * (T0 + TF), args=(T0, TF), epsrel=1e-12)
    assert math.isclose(rise, 1.0, rel_tol=1e-10)
