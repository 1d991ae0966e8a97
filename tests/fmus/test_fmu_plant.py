"""ZpmPlant through the FMI API: conservation, closed forms, and the zpm_models equations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zpm_models.dynamics import rhs_total_momentum
from zpm_models.frames import to_inertial
from zpm_models.mission import paper_mission
from zpm_models.mrp import dcm, short_set

M = paper_mission()
J = np.array(M.inertia_B)
JI = np.linalg.inv(J)
B = M.boundary


def test_torque_free_conserves_inertial_momentum_whatever_the_cmg_does(make_slave):
    """tau_env = 0: H_I is constant to round-off although the CMG momentum ramps randomly
    (the CMG only exchanges momentum with the station)."""
    p = make_slave("zpm_plant").init()
    H0 = p.get("H_I")
    rng = np.random.default_rng(1)
    h = B.h0_cmg_B.copy()
    worst = 0.0
    for _ in range(2400):  # 600 s at 0.25 s, |h_dot| up to ~270 Nm
        hd = rng.uniform(-150.0, 150.0, 3)
        p.set("h_cmg_B", h)
        p.set("h_cmg_dot_B", hd)
        p.step(0.25)
        h = h + 0.25 * hd
        worst = max(worst, float(np.linalg.norm(p.get("H_I") - H0)))
    assert worst / np.linalg.norm(H0) < 1e-13, worst  # measured 3.4e-15 (1.5e-10 Nms)
    # the body-frame momentum itself moved a lot: the test is not trivial
    assert np.linalg.norm(p.get("H_B") - (J @ B.omega0_BI_B + B.h0_cmg_B)) > 100.0
    np.testing.assert_allclose(p.get("h_cmg_used_B"), h, rtol=1e-13)


def test_constant_torque_along_principal_axis_gives_closed_form(make_slave):
    """omega(0) = 0, h_c = 0, tau = tau0 v with J v = lam v: omega(t) = tau0 t / lam v and,
    with a negligible orbit rate, sigma(t) = v tan(theta/4), theta = tau0 t^2 / (2 lam)."""
    lam, V = np.linalg.eigh(J)
    v, lv = V[:, 0], lam[0]
    tau0 = 50.0
    p = make_slave("zpm_plant").init(orbit_rate=1e-15, sigma0_BO=np.zeros(3),
                                     omega0_BI_B=np.zeros(3), h_cmg_B=np.zeros(3))
    p.set("tau_env_B", tau0 * v)
    for _ in range(200):
        p.step(0.5)
    t = 100.0
    np.testing.assert_allclose(p.get("omega_BI_B"), tau0 * t / lv * v, rtol=1e-12,
                               atol=1e-18)
    np.testing.assert_allclose(p.get("H_B"), tau0 * t * v, rtol=1e-12)
    theta = tau0 * t**2 / (2.0 * lv)
    np.testing.assert_allclose(p.get("sigma_BO"), v * math.tan(theta / 4.0), rtol=1e-9)
    np.testing.assert_allclose(p.get("omega_dot_BI_B"), tau0 / lv * v, rtol=1e-10)


def _rk4_numpy(y, h, n_sub, h_c, hd, tau, taud, n):
    """The FMU's scheme written with the zpm_models numpy right-hand side."""
    dt = h / n_sub
    for j in range(n_sub):
        c = j * dt

        def f(y, c):
            return rhs_total_momentum(y, h_c + hd * c, tau + taud * c, JI, n)

        k1 = f(y, c)
        k2 = f(y + dt / 2 * k1, c + dt / 2)
        k3 = f(y + dt / 2 * k2, c + dt / 2)
        k4 = f(y + dt * k3, c + dt)
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        y[:3] = short_set(y[:3])
    return y


@pytest.mark.parametrize(("h", "n_sub"), [(0.25, 1), (3.0, 3)])
def test_step_matches_zpm_models_rhs(make_slave, h, n_sub):
    rng = np.random.default_rng(2)
    p = make_slave("zpm_plant").init()
    y = np.concatenate((B.sigma0_BO, J @ B.omega0_BI_B + B.h0_cmg_B))
    hc = B.h0_cmg_B.copy()
    for _ in range(20):
        hd, tau, taud = rng.uniform(-200, 200, 3), rng.uniform(-5, 5, 3), rng.normal(0, .1, 3)
        for name, x in (("h_cmg_B", hc), ("h_cmg_dot_B", hd), ("tau_env_B", tau),
                        ("tau_env_dot_B", taud)):
            p.set(name, x)
        p.step(h)
        y = _rk4_numpy(y, h, n_sub, hc, hd, tau, taud, M.orbit_rate)
        hc = hc + h * hd
        np.testing.assert_allclose(p.get("sigma_BO"), y[:3], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(p.get("H_B"), y[3:], rtol=1e-12)
        w = JI @ (y[3:] - hc)
        np.testing.assert_allclose(p.get("omega_BI_B"), w, rtol=1e-10, atol=1e-16)
        wd = JI @ (tau + taud * h - np.cross(w, y[3:]) - hd)
        np.testing.assert_allclose(p.get("omega_dot_BI_B"), wd, rtol=1e-9, atol=1e-17)
    # frames of the momentum outputs
    s, HB = p.get("sigma_BO"), p.get("H_B")
    np.testing.assert_allclose(p.get("H_O"), dcm(s).T @ HB, rtol=1e-13)
    np.testing.assert_allclose(p.get("H_I"), to_inertial(HB, s, p.t, M.orbit_rate, M.t0),
                               rtol=1e-12)


def test_shadow_set_switching_keeps_the_attitude(make_slave):
    """A fast spin drives |sigma| through 1: the FMU stays on the short set and its [BO]
    equals the one of an integration that never switches."""
    w0 = np.array([0.0, 0.0, 0.02])  # 0.02 rad/s: sigma crosses 1 after ~ 160 s
    p = make_slave("zpm_plant").init(sigma0_BO=np.zeros(3), omega0_BI_B=w0,
                                     h_cmg_B=np.zeros(3))
    p.set("h_cmg_B", np.zeros(3))
    y = np.concatenate((np.zeros(3), J @ w0))
    crossed = False

    def f(y):
        return rhs_total_momentum(y, np.zeros(3), np.zeros(3), JI, M.orbit_rate)

    for _ in range(300):
        p.step(1.0)
        k1 = f(y)
        k2 = f(y + 0.5 * k1)
        k3 = f(y + 0.5 * k2)
        k4 = f(y + k3)
        y = y + (k1 + 2 * k2 + 2 * k3 + k4) / 6.0
        if y[:3] @ y[:3] > 1.0:
            y[:3] = -y[:3] / (y[:3] @ y[:3])
            crossed = True
        s = p.get("sigma_BO")
        assert s @ s <= 1.0
        np.testing.assert_allclose(dcm(s), dcm(y[:3]), atol=1e-9)
    assert crossed


def test_initial_momentum_uses_the_cmg_input_at_the_first_step(make_slave):
    """H_B(t0) = J omega0 + h_cmg_B as set by the master (also after initialization)."""
    p = make_slave("zpm_plant").init()
    np.testing.assert_allclose(p.get("H_B"), J @ B.omega0_BI_B + B.h0_cmg_B, rtol=1e-14)
    h_new = B.h0_cmg_B + np.array([4500.0, 0.0, 0.0])  # the Section 4.1 error
    p.set("h_cmg_B", h_new)
    p.step(1e-6)
    np.testing.assert_allclose(p.get("H_B"), J @ B.omega0_BI_B + h_new, atol=1e-3)  # 4500 off
    np.testing.assert_allclose(p.get("omega_BI_B"), B.omega0_BI_B, rtol=1e-6)
