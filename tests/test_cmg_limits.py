"""zpm_models.cmg.limit_cmg_torque at the edge of the rate limit (Eq. 6).

Random commands (tests/test_cmg.py) almost never land within a few percent of hdot_max, so
the band just above the limit is probed on purpose, with and without the gyroscopic term
and on the envelope (Eq. 5 first, then Eq. 6).
"""

from __future__ import annotations

import numpy as np
import pytest

from zpm_models.cmg import limit_cmg_torque
from zpm_models.mission import paper_mission

M = paper_mission()
H_MAX, HDOT_MAX = M.cmg.h_max, M.cmg.hdot_max
RNG = np.random.default_rng(19)


def _unit(v):
    return v / np.linalg.norm(v)


@pytest.mark.parametrize("factor", [1.0 + 1e-9, 1.001, 1.03, 1.0499, 1.2])
def test_just_above_the_limit_is_clipped_to_hdot_max(factor):
    for _ in range(20):
        h = RNG.normal(size=3) * 5000.0
        w = RNG.normal(size=3) * 1e-3
        e = _unit(RNG.normal(size=3))
        u_cmd = np.cross(w, h) + factor * HDOT_MAX * e  # asks factor x hdot_max
        out = limit_cmg_torque(u_cmd, h, w, H_MAX, HDOT_MAX)
        assert out.rate_active and not out.envelope_active
        np.testing.assert_allclose(out.h_dot_B, HDOT_MAX * e, rtol=1e-12)
        np.testing.assert_allclose(out.u_B, np.cross(w, h) + HDOT_MAX * e, rtol=1e-12)


def test_at_or_below_the_limit_passes_through():
    h, w = np.array([1000.0, -200.0, 300.0]), np.array([1e-4, -1.1e-3, 0.0])
    for factor in (0.5, 0.999999):
        u_cmd = np.cross(w, h) + factor * HDOT_MAX * _unit(np.array([1.0, 2.0, -2.0]))
        out = limit_cmg_torque(u_cmd, h, w, H_MAX, HDOT_MAX)
        assert not out.rate_active
        np.testing.assert_array_equal(out.u_B, u_cmd)


@pytest.mark.parametrize("factor", [1.001, 1.04])
def test_on_the_envelope_the_tangential_rest_is_rate_limited(factor):
    h = H_MAX * _unit(np.array([1.0, 1.0, 0.0]))
    e_r = _unit(h)
    e_t = _unit(np.cross(h, [0.0, 0.0, 1.0]))
    out = limit_cmg_torque(500.0 * e_r + factor * HDOT_MAX * e_t, h, np.zeros(3), H_MAX,
                           HDOT_MAX)
    assert out.envelope_active and out.rate_active
    np.testing.assert_allclose(out.h_dot_B, HDOT_MAX * e_t, rtol=1e-12, atol=1e-12)
