"""Guidance laws of Section 3: Eq. 17-23 derivatives and the Eq. 24-30 linearisation."""

from types import SimpleNamespace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from zpm_models.dynamics import omega_dot
from zpm_models.environment import EnvironmentModel
from zpm_models.frames import omega_OI_B, omega_OI_O
from zpm_models.guidance import (
    Strategy,
    adjustment_matrices,
    coupling_matrix,
    tracking_command,
    trajectory_adjustment,
)
from zpm_models.mission import MissionDataError, paper_mission
from zpm_models.mrp import T_matrix, skew

M = paper_mission()
N = M.orbit_rate
RNG = np.random.default_rng(7)
A0, A1, A2 = (RNG.normal(size=(3, 3)) * 30 for _ in range(3))
W1, W2 = 2.1e-3, 0.9e-3


def synthetic_C(t):
    """A smooth, non-symmetric C(t) with exact first and second derivatives."""
    C = A0 + A1 * np.sin(W1 * t) + A2 * np.cos(W2 * t)
    Cd = A1 * W1 * np.cos(W1 * t) - A2 * W2 * np.sin(W2 * t)
    Cdd = -A1 * W1**2 * np.sin(W1 * t) - A2 * W2**2 * np.cos(W2 * t)
    return C, Cd, Cdd


def nominal_at(t):
    C, Cd, Cdd = synthetic_C(t)
    z = np.zeros(3)
    return SimpleNamespace(sigma_BO=z, sigma_dot=z, sigma_ddot=z, C=C, C_dot=Cd, C_ddot=Cdd)


@pytest.mark.parametrize("strategy", [Strategy.LTAC, Strategy.RTAC])
def test_adjustment_derivatives_match_finite_differences(strategy):
    """Eq. 19-20 (with our B1..B4) are the true derivatives of Eq. 18 along Eq. 15."""
    R = coupling_matrix(strategy, 1.6, 1.6)
    k_a = 2e-6  # larger than the paper's so that the loop visibly acts within the window
    W = skew(omega_OI_O(N))

    def rhs(t, dH):  # Eq. 15 closed with Eq. 18
        C = synthetic_C(t)[0]
        return -W @ dH + C @ (-k_a * C.T @ R @ dH)

    sol = solve_ivp(rhs, (0, 400), [4500.0, -1000.0, 2000.0], method="DOP853", rtol=1e-12,
                    atol=1e-9, dense_output=True)

    def ds(t):
        return trajectory_adjustment(nominal_at(t), sol.sol(t), R, k_a, N).delta_sigma

    for t in (50.0, 173.0, 333.0):
        h = 0.2
        adj = trajectory_adjustment(nominal_at(t), sol.sol(t), R, k_a, N)
        fd1 = (ds(t + h) - ds(t - h)) / (2 * h)
        fd2 = (ds(t + h) - 2 * ds(t) + ds(t - h)) / h**2
        scale1, scale2 = np.linalg.norm(fd1), np.linalg.norm(fd2)
        np.testing.assert_allclose(adj.delta_sigma_dot, fd1, atol=1e-5 * scale1)
        np.testing.assert_allclose(adj.delta_sigma_ddot, fd2, atol=1e-4 * scale2)
        # The printed B4 (C^T R dC/dt^T) is measurably wrong on the same trajectory.
        C, Cd, Cdd = synthetic_C(t)
        _, B2, B3, _ = adjustment_matrices(C, Cd, Cdd, R, N)
        B4_printed = 2 * Cd.T @ R @ C - C.T @ R @ W @ C + C.T @ R @ Cd.T
        dH = sol.sol(t)
        printed = -k_a * (B3 @ dH + B4_printed @ adj.delta_sigma + B2 @ adj.delta_sigma_dot)
        assert np.linalg.norm(printed - fd2) > 1e-3 * scale2  # 10x our tolerance


def test_ltac_is_rtac_with_zero_coupling():
    np.testing.assert_array_equal(coupling_matrix(Strategy.LTAC, 1.6, 1.6),
                                  coupling_matrix(Strategy.RTAC, 0.0, 0.0))
    R = coupling_matrix(Strategy.RTAC, 1.6, 2.0)
    assert R[0, 2] == -1.6 and R[2, 0] == 2.0


def test_ltac_lyapunov_decrease_eq16():
    """With Eq. 17, V = dH^T dH / 2 never increases along Eq. 15 (W is skew)."""
    for t in np.linspace(0, 6000, 13):
        C = synthetic_C(t)[0]
        dH = RNG.normal(size=3) * 1e3
        ds = trajectory_adjustment(nominal_at(t), dH, np.eye(3), 5e-8, N).delta_sigma
        V_dot = dH @ (-skew(omega_OI_O(N)) @ dH + C @ ds)
        assert V_dot <= 1e-12 * (dH @ dH)


def test_traditional_tracking_has_no_adjustment():
    adj = trajectory_adjustment(nominal_at(10.0), np.ones(3) * 100, np.eye(3), 5e-8, N,
                                active=False)
    assert not np.any(adj.delta_sigma) and not np.any(adj.delta_sigma_ddot)


@pytest.mark.parametrize("seed", range(5))
def test_feedback_linearisation_gives_commanded_sigma_ddot(seed):
    """Eq. 24-30: applying u_cmd in Eq. 3 makes sigma_ddot equal v (Eq. 29) exactly."""
    rng = np.random.default_rng(seed)
    J = M.inertia_B
    env = EnvironmentModel.from_mission(M)
    s = rng.normal(size=3) * 0.2
    w = omega_OI_B(s, N) + rng.normal(size=3) * 1e-4
    t = float(rng.uniform(0, 6000))
    s_hat, s_hat_d, s_hat_dd = s + rng.normal(size=3) * 1e-3, rng.normal(size=3) * 1e-5, \
        rng.normal(size=3) * 1e-7
    kp, kd = M.gains.k_p, M.gains.k_d
    tau = env.modelled_B(s, t)
    u = tracking_command(s, w, J, tau, N, s_hat, s_hat_d, s_hat_dd, kp, kd)

    def s_dot_of(s_, w_):
        return T_matrix(s_) @ (w_ - omega_OI_B(s_, N))

    wd = omega_dot(w, J, tau, u)
    h = 1e-3
    sd = s_dot_of(s, w)
    s_dd = (s_dot_of(s + h * sd, w + h * wd) - s_dot_of(s - h * sd, w - h * wd)) / (2 * h)
    v = s_hat_dd + kp * (s - s_hat) + kd * (sd - s_hat_d)
    np.testing.assert_allclose(s_dd, v, atol=1e-6 * np.linalg.norm(v) + 1e-14)


def test_strategy_parse():
    assert Strategy.parse("RTAC") is Strategy.RTAC
    assert Strategy.RTAC.code == 2
    with pytest.raises(MissionDataError, match="strategy"):
        Strategy.parse("pid")


@pytest.mark.parametrize("strategy", list(Strategy))
@pytest.mark.parametrize("t", [0.0, 37.3, 1234.5, 5999.2])
def test_command_and_rate_is_the_command_and_its_exact_derivative(strategy, t):
    """Complex step: the real part is the command, the rate matches a central difference
    (error O(e^2) ~ 1e-9 relative at e = 0.01 s) far below the forward difference it replaced."""
    from zpm_models.dynamics import sigma_dot
    from zpm_models.guidance import GuidanceController
    from zpm_models.nominal import load_default_nominal

    nom = load_default_nominal()
    ctrl = GuidanceController.from_mission(M, nom, strategy, J_ctrl=1.03 * M.inertia_B)
    rng = np.random.default_rng(int(t))
    n0 = nom.sample(t)
    s = n0.sigma_BO + rng.normal(size=3) * 2e-3
    w = n0.omega_BI_B + rng.normal(size=3) * 2e-5
    h = n0.h_cmg_B + rng.normal(size=3) * 500.0
    sd, wd, hd = sigma_dot(s, w, N), rng.normal(size=3) * 1e-7, rng.normal(size=3) * 10.0
    ref = ctrl.command(t, s, w, h)
    out, u_dot = ctrl.command_and_rate(t, s, w, h, sd, wd, hd)
    assert not np.iscomplexobj(out.u_cmd_B) and not np.iscomplexobj(out.nominal.C)
    np.testing.assert_allclose(out.u_cmd_B, ref.u_cmd_B, rtol=0, atol=1e-13 * 300)
    np.testing.assert_allclose(out.delta_H_O, ref.delta_H_O, rtol=1e-14, atol=1e-9)
    np.testing.assert_allclose(out.adjusted.sigma_hat, ref.adjusted.sigma_hat, atol=1e-16)
    np.testing.assert_array_equal(out.nominal.H_O, ref.nominal.H_O)
    e = 0.01
    lo = max(t - e, M.t0)  # one-sided at t0 (the nominal is held outside [t0, tf])
    up = ctrl.command(t + e, s + e * sd, w + e * wd, h + e * hd).u_cmd_B
    um = ctrl.command(lo, s - (t - lo) * sd, w - (t - lo) * wd, h - (t - lo) * hd).u_cmd_B
    fd = (up - um) / (t + e - lo)
    tol = (1e-7 if lo < t else 2e-3) * np.linalg.norm(u_dot)
    np.testing.assert_allclose(u_dot, fd, rtol=0, atol=tol)
    assert np.linalg.norm(u_dot) > 1e-3
