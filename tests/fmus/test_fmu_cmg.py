"""ZpmCmg through the FMI API: rate limit, momentum envelope, gyroscopic term."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zpm_models.cmg import limit_cmg_torque
from zpm_models.mission import paper_mission

M = paper_mission()
HMAX, HDMAX = M.cmg.h_max, M.cmg.hdot_max
E1, E2 = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])


def test_rate_limit_gives_hdot_max_along_the_command(make_slave):
    e = np.array([2.0, -1.0, 2.0]) / 3.0
    c = make_slave("zpm_cmg").init(h0_cmg_B=np.zeros(3), omega_BI_B=np.zeros(3))
    c.set("u_cmd_B", 3.0 * HDMAX * e)
    for _ in range(40):
        c.step(0.25)
    np.testing.assert_allclose(c.get("h_cmg_B"), HDMAX * 10.0 * e, rtol=1e-13)
    np.testing.assert_allclose(c.get("h_cmg_dot_B"), HDMAX * e, rtol=1e-13)
    np.testing.assert_allclose(c.get("h_cmg_dot_mean_B"), HDMAX * e, rtol=1e-9)
    np.testing.assert_allclose(c.get("u_B"), HDMAX * e, rtol=1e-13)
    assert c.get("rate_active") and not c.get("envelope_active")


def test_outward_command_on_the_envelope_is_removed(make_slave):
    c = make_slave("zpm_cmg").init(h0_cmg_B=HMAX * E1, omega_BI_B=np.zeros(3))
    c.set("u_cmd_B", 100.0 * E1)
    for _ in range(20):
        c.step(0.5)
    np.testing.assert_array_equal(c.get("h_cmg_B"), HMAX * E1)
    np.testing.assert_allclose(c.get("u_B"), np.zeros(3), atol=1e-12)
    assert c.get("envelope_active") and not c.get("rate_active")
    c.set("u_cmd_B", -100.0 * E1)  # inward is allowed
    c.step(2.0)
    np.testing.assert_allclose(c.get("h_cmg_B"), (HMAX - 200.0) * E1, rtol=1e-14)
    assert not c.get("envelope_active")


def test_sliding_on_the_envelope_follows_the_closed_form(make_slave):
    """h on the sphere |h| = R, constant u at angle alpha from h: R theta_dot = |u| sin(alpha -
    theta), so tan((alpha - theta)/2) = tan(alpha/2) exp(-|u| t / R)."""
    a, un = 1.2, 150.0
    u = un * (math.cos(a) * E1 + math.sin(a) * E2)
    c = make_slave("zpm_cmg").init(h0_cmg_B=HMAX * E1, omega_BI_B=np.zeros(3),
                                   max_internal_step=0.5)
    c.set("u_cmd_B", u)
    for k in range(1, 601):
        c.step(1.0)
        h = c.get("h_cmg_B")
        assert np.linalg.norm(h) <= HMAX * (1 + 1e-15)
        if k % 100 == 0:
            th = a - 2.0 * math.atan(math.tan(a / 2) * math.exp(-un * k / HMAX))
            np.testing.assert_allclose(h, HMAX * (math.cos(th) * E1 + math.sin(th) * E2),
                                       rtol=1e-9, atol=1e-9 * HMAX)
    assert c.get("envelope_active")


def test_gyroscopic_term_rotates_h_rigidly(make_slave):
    """u_cmd = 0, constant omega: h(t) = exp(-[omega x] t) h0 (Rodrigues), |h| conserved."""
    w = np.array([-0.2541, -1.1145, 0.0826]) * 1e-3
    h0 = np.array([-672.5, -237.3, -5276.8])
    c = make_slave("zpm_cmg").init(h0_cmg_B=h0)
    c.set("omega_BI_B", w)
    for _ in range(4000):
        c.step(0.25)
    t = 1000.0
    k = w / np.linalg.norm(w)
    th = -np.linalg.norm(w) * t
    ref = (h0 * math.cos(th) + np.cross(k, h0) * math.sin(th)
           + k * (k @ h0) * (1 - math.cos(th)))
    np.testing.assert_allclose(c.get("h_cmg_B"), ref, rtol=1e-12)
    np.testing.assert_allclose(c.get("h_cmg_norm"), np.linalg.norm(h0), rtol=1e-13)


def test_outputs_at_the_communication_point_equal_limit_cmg_torque(make_slave):
    """Extrapolated inputs at the step end through zpm_models.cmg.limit_cmg_torque."""
    rng = np.random.default_rng(5)
    c = make_slave("zpm_cmg").init(h0_cmg_B=np.array([19000.0, 3000.0, 0.0]),
                                   extrapolation_order=1)
    hit = {"env": False, "rate": False, "none": False}
    for _ in range(200):
        u, ud = rng.normal(0, 150, 3), rng.normal(0, 5, 3)
        w, wd = rng.normal(0, 2e-3, 3), rng.normal(0, 1e-5, 3)
        for name, x in (("u_cmd_B", u), ("u_cmd_dot_B", ud), ("omega_BI_B", w),
                        ("omega_dot_BI_B", wd)):
            c.set(name, x)
        c.step(0.5)
        h = c.get("h_cmg_B")
        # the FMU projects h onto the envelope, which leaves |h| within an ulp of h_max:
        # it counts |h| >= h_max (1 - 1e-12) as on the envelope
        on = bool(np.linalg.norm(h) >= HMAX * (1 - 1e-12))
        ref = limit_cmg_torque(u + 0.5 * ud, h, w + 0.5 * wd, HMAX, HDMAX, on_envelope=on)
        np.testing.assert_allclose(c.get("u_B"), ref.u_B, rtol=1e-12, atol=1e-11)
        np.testing.assert_allclose(c.get("h_cmg_dot_B"), ref.h_dot_B, rtol=1e-12, atol=1e-11)
        assert bool(c.get("envelope_active")) == ref.envelope_active
        assert bool(c.get("rate_active")) == ref.rate_active
        hit["env"] |= ref.envelope_active
        hit["rate"] |= ref.rate_active
        hit["none"] |= not (ref.envelope_active or ref.rate_active)
        assert np.linalg.norm(c.get("h_cmg_B")) <= HMAX * (1 + 1e-15)
    assert all(hit.values()), hit


@pytest.mark.parametrize("order", [1, 2])
def test_quadratic_extrapolation_follows_a_quadratic_command(make_slave, order):
    """u(t) = a + b t + c t^2 given as value and rate at each point, omega = 0, no limit:
    order 2 integrates it exactly after the first (linear) step; order 1 lags by O(h^2)."""
    a, b = np.array([10.0, -5.0, 2.0]), np.array([0.2, 0.1, -0.3])
    cq = np.array([1e-3, -2e-3, 5e-4])
    h0 = np.array([100.0, 200.0, -300.0])
    c = make_slave("zpm_cmg").init(h0_cmg_B=h0, extrapolation_order=order)
    c.set("omega_BI_B", np.zeros(3))
    h, n = 2.0, 50
    for k in range(n):
        t = k * h
        c.set("u_cmd_B", a + b * t + cq * t * t)
        c.set("u_cmd_dot_B", b + 2 * cq * t)
        c.step(h)
    T = n * h
    exact = h0 + a * T + b * T**2 / 2 + cq * T**3 / 3
    first_step_error = cq * h**3 / 3  # the first step extrapolates linearly
    err = c.get("h_cmg_B") - exact
    if order == 2:
        np.testing.assert_allclose(err, -first_step_error, atol=1e-9)
    else:
        # every step lags by c h^3 / 3
        np.testing.assert_allclose(err, -n * first_step_error, rtol=1e-9)
