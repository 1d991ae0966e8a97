"""ZpmCmg's rate limit (Eq. 6) just above and far above hdot_max, through the FMI API.

The limit must act from hdot_max itself: a command asking 0.01 % or 4.9 % more than the
limit moves the momentum at exactly hdot_max, one asking less passes through unchanged.
"""

from __future__ import annotations

import numpy as np
import pytest

from zpm_models.mission import paper_mission

M = paper_mission()
HDMAX = M.cmg.hdot_max
E = np.array([2.0, -1.0, 2.0]) / 3.0


@pytest.mark.parametrize("factor", [1.0001, 1.02, 1.049, 3.0])
def test_command_beyond_the_limit_moves_h_at_exactly_hdot_max(make_slave, factor):
    c = make_slave("zpm_cmg").init(h0_cmg_B=np.zeros(3), omega_BI_B=np.zeros(3),
                                   max_internal_step=0.5)
    c.set("u_cmd_B", factor * HDMAX * E)
    for _ in range(8):
        c.step(1.0)
        assert c.get("rate_active")
        np.testing.assert_allclose(np.linalg.norm(c.get("h_cmg_dot_mean_B")), HDMAX,
                                   rtol=1e-12)
    np.testing.assert_allclose(c.get("h_cmg_B"), 8.0 * HDMAX * E, rtol=1e-12)
    np.testing.assert_allclose(c.get("h_cmg_dot_B"), HDMAX * E, rtol=1e-12)


def test_command_below_the_limit_passes_through(make_slave):
    c = make_slave("zpm_cmg").init(h0_cmg_B=np.zeros(3), omega_BI_B=np.zeros(3))
    c.set("u_cmd_B", 0.999 * HDMAX * E)
    c.step(4.0)
    assert not c.get("rate_active")
    np.testing.assert_allclose(c.get("h_cmg_B"), 4.0 * 0.999 * HDMAX * E, rtol=1e-12)


@pytest.mark.parametrize("factor", [1.001, 1.04])
def test_rate_limit_with_gyroscopic_term(make_slave, factor):
    """With omega != 0 the path of h bends; every step's chord is at most hdot_max h and,
    for steps much shorter than 1/|omega|, within (omega h)^2 of it."""
    w = np.array([0.0, -1.1e-3, 2e-4])
    h0 = np.array([3000.0, 500.0, -2000.0])
    c = make_slave("zpm_cmg").init(h0_cmg_B=h0, omega_BI_B=w, max_internal_step=0.05)
    c.set("omega_BI_B", w)
    h_prev, dt = h0, 0.5
    for _ in range(10):
        h_now = c.get("h_cmg_B")
        c.set("u_cmd_B", np.cross(w, h_now) + factor * HDMAX * E)  # asks factor x hdot_max
        c.step(dt)
        h_prev, h_new = h_now, c.get("h_cmg_B")
        chord = np.linalg.norm(h_new - h_prev) / dt
        assert chord <= HDMAX * (1 + 1e-12)
        assert chord >= HDMAX * (1 - 1e-5)
        assert c.get("rate_active")
