"""CMG array limits (Eq. 5-6 and the inward-only rule of Section 4)."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from zpm_models.cmg import limit_cmg_torque

H_MAX, HDOT_MAX = 19524.0, 271.16


def vec(scale):
    return st.lists(st.floats(-scale, scale, allow_nan=False), min_size=3,
                    max_size=3).map(np.array)


@given(vec(2000.0), vec(25000.0), vec(2e-3))
def test_limits_hold_for_random_commands(u_cmd, h, w):
    out = limit_cmg_torque(u_cmd, h, w, H_MAX, HDOT_MAX)
    np.testing.assert_allclose(out.h_dot_B, out.u_B - np.cross(w, h), atol=1e-9)
    assert np.linalg.norm(out.h_dot_B) <= HDOT_MAX * (1 + 1e-12)
    if np.linalg.norm(h) >= H_MAX:
        assert out.h_dot_B @ h <= 1e-9 * np.linalg.norm(h)
    if not (out.envelope_active or out.rate_active):
        np.testing.assert_array_equal(out.u_B, u_cmd)


def test_rate_limit_keeps_direction():
    h, w = np.array([1000.0, 0, 0]), np.zeros(3)
    out = limit_cmg_torque(np.array([0.0, 600.0, 800.0]), h, w, H_MAX, HDOT_MAX)
    assert out.rate_active and not out.envelope_active
    np.testing.assert_allclose(out.h_dot_B, HDOT_MAX * np.array([0.0, 0.6, 0.8]))


def test_envelope_passes_only_inward_part():
    h, w = np.array([H_MAX, 0, 0]), np.array([0.0, 0.0, 1e-3])
    gyro = np.cross(w, h)
    out = limit_cmg_torque(gyro + np.array([50.0, 30.0, 0.0]), h, w, H_MAX, HDOT_MAX)
    assert out.envelope_active
    np.testing.assert_allclose(out.h_dot_B, [0.0, 30.0, 0.0], atol=1e-12)
    inward = limit_cmg_torque(gyro + np.array([-50.0, 30.0, 0.0]), h, w, H_MAX, HDOT_MAX)
    assert not inward.envelope_active
    np.testing.assert_allclose(inward.h_dot_B, [-50.0, 30.0, 0.0], atol=1e-12)


def test_inside_envelope_nothing_changes():
    out = limit_cmg_torque(np.array([10.0, -20, 5]), np.array([100.0, 0, 0]),
                           np.array([0, -1e-3, 0]), H_MAX, HDOT_MAX)
    assert not out.envelope_active and not out.rate_active
    np.testing.assert_array_equal(out.u_B, [10.0, -20, 5])


def test_forced_envelope_mode():
    h = np.array([H_MAX * (1 - 1e-9), 0, 0])
    out = limit_cmg_torque(np.array([10.0, 0, 0]), h, np.zeros(3), H_MAX, HDOT_MAX,
                           on_envelope=True)
    assert out.envelope_active
    assert out.h_dot_B == pytest.approx(np.zeros(3))


@pytest.mark.parametrize("magnitude", [1e155, 1e200, 1e300])
def test_huge_commands_saturate_instead_of_vanishing(magnitude):
    """Issue 15 item 6: |u_cmd|^2 overflows, yet the rate limit delivers hdot_max along the
    command (the norm is taken without overflow), off and on the envelope."""
    d = np.array([1.0, -2.0, 2.0]) / 3.0
    w = np.array([1e-3, 0.0, 0.0])
    off = limit_cmg_torque(magnitude * d, np.array([1000.0, 0, 0]), w, H_MAX, HDOT_MAX)
    assert off.rate_active
    np.testing.assert_allclose(off.h_dot_B, HDOT_MAX * d, rtol=1e-12)
    # on the envelope along x the outward part goes first, then the rate limit
    h = np.array([H_MAX, 0.0, 0.0])
    on = limit_cmg_torque(magnitude * d, h, w, H_MAX, HDOT_MAX)
    assert on.envelope_active and on.rate_active
    tangential = np.array([0.0, d[1], d[2]]) / np.linalg.norm(d[1:])
    np.testing.assert_allclose(on.h_dot_B, HDOT_MAX * tangential, rtol=1e-12, atol=1e-9)
