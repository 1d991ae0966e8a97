"""Eq. 2-4, 7-8: conservation of inertial angular momentum, and the two state forms agree."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from zpm_models.dynamics import (
    H_O_dot,
    rhs_full,
    rhs_total_momentum,
    total_momentum_B,
    total_momentum_O,
)
from zpm_models.frames import dcm_OI, omega_OI_O, to_inertial
from zpm_models.mission import paper_mission
from zpm_models.mrp import dcm, shadow, skew

M = paper_mission()
J, n = M.inertia_B, M.orbit_rate
J_inv = np.linalg.inv(J)


def internal_torque(t):
    """An arbitrary smooth CMG torque: the array only moves momentum around."""
    return np.array([80 * np.sin(2e-3 * t), -60 * np.cos(1.3e-3 * t), 40 * np.sin(0.7e-3 * t + 1)])


def integrate_switching(rhs, y0, t_span, rtol=1e-12, atol=None):
    """DOP853 with an MRP shadow-set switch whenever |sigma| crosses 1."""
    def leave_short_set(t, y):
        return y[:3] @ y[:3] - 1.0
    leave_short_set.terminal = True
    leave_short_set.direction = 1
    ts, ys, t, y, switches = [], [], t_span[0], np.array(y0, float), 0
    while t < t_span[1]:
        sol = solve_ivp(rhs, (t, t_span[1]), y, method="DOP853", rtol=rtol,
                        atol=atol, events=leave_short_set, dense_output=False)
        ts.append(sol.t)
        ys.append(sol.y)
        t, y = sol.t[-1], sol.y[:, -1].copy()
        if sol.status == 1:
            y[:3] = shadow(y[:3])
            switches += 1
    return np.concatenate(ts), np.concatenate(ys, axis=1), switches


def test_torque_free_body_plus_cmg_conserves_inertial_momentum():
    b = M.boundary
    x0 = np.concatenate((b.sigma0_BO, b.omega0_BI_B, b.h0_cmg_B))
    atol = np.r_[1e-13 * np.ones(3), 1e-16 * np.ones(3), 1e-9 * np.ones(3)]
    t, x, switches = integrate_switching(
        lambda t, x: rhs_full(x, internal_torque(t), np.zeros(3), J, n, J_inv), x0,
        (0.0, 6000.0), atol=atol)
    H_I = np.array([to_inertial(total_momentum_B(x[3:6, k], x[6:9, k], J), x[:3, k], t[k], n)
                    for k in range(t.size)])
    rel = np.max(np.linalg.norm(H_I - H_I[0], axis=1)) / np.linalg.norm(H_I[0])
    assert rel < 1e-9, rel
    # The body is inertially slow while the orbit frame turns 6.9 rad: the MRP must switch.
    assert switches >= 1
    # ...and the CMG really exchanged momentum with the body.
    assert np.ptp(x[6]) > 1e3


def test_total_momentum_form_matches_full_form():
    b = M.boundary
    x0 = np.concatenate((b.sigma0_BO, b.omega0_BI_B, b.h0_cmg_B))
    tau = np.array([1.0, -2.0, 0.5])
    full = solve_ivp(lambda t, x: rhs_full(x, internal_torque(t), tau, J, n, J_inv),
                     (0, 1000), x0, method="DOP853", rtol=1e-11, atol=1e-14, dense_output=True)

    def h_of_t(t):
        return full.sol(t)[6:9]

    y0 = np.concatenate((b.sigma0_BO, total_momentum_B(b.omega0_BI_B, b.h0_cmg_B, J)))
    tot = solve_ivp(lambda t, y: rhs_total_momentum(y, h_of_t(t), tau, J_inv, n),
                    (0, 1000), y0, method="DOP853", rtol=1e-11, atol=1e-14)
    xf = full.y[:, -1]
    np.testing.assert_allclose(tot.y[:3, -1], xf[:3], atol=1e-8)
    omega = J_inv @ (tot.y[3:, -1] - xf[6:9])
    np.testing.assert_allclose(omega, xf[3:6], atol=1e-11)


def test_orbit_frame_rotation_and_eq8():
    # d[OI]/dt = -[w_OI_O x][OI]
    h = 1e-3
    t = 1234.0
    dC = (dcm_OI(t + h, n) - dcm_OI(t - h, n)) / (2 * h)
    np.testing.assert_allclose(dC, -skew(omega_OI_O(n)) @ dcm_OI(t, n), atol=1e-12)
    # Eq. 8: H^o = [OI] H^i with H^i_dot = tau^i  =>  H^o_dot = -w x H^o + tau^o
    H_I = np.array([1e3, -2e4, 5e3])
    tau_I = np.array([3.0, 1.0, -2.0])
    H_O = dcm_OI(t, n) @ H_I
    dH_O = (dcm_OI(t + h, n) @ (H_I + h * tau_I) - dcm_OI(t - h, n) @ (H_I - h * tau_I)) / (2 * h)
    np.testing.assert_allclose(H_O_dot(H_O, dcm_OI(t, n) @ tau_I, n), dH_O, rtol=1e-7)


def test_total_momentum_orbit_form():
    s, w, hc = np.array([0.1, 0.2, -0.1]), np.array([1e-3, -2e-3, 5e-4]), np.array([10, 20, 30.0])
    np.testing.assert_allclose(total_momentum_O(s, w, hc, J), dcm(s).T @ (J @ w + hc))
    assert total_momentum_B(w, hc, J) == pytest.approx(J @ w + hc)
