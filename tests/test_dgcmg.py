"""The double-gimbal CMG array (zpm_models.dgcmg): kinematics against finite differences,
momentum conservation of the array, the singularity-robust steering law's torque error at
and away from known singular configurations, gimbal-rate limits, initial configuration."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from zpm_models.cmg import limit_cmg_torque
from zpm_models.dgcmg import DGCMGArray, command_kernel, momentum_kernel
from zpm_models.mission import paper_mission

M = paper_mission()
A = DGCMGArray()
RNG = np.random.default_rng(5)


def test_defaults_are_four_iss_cmgs_whose_saturation_is_the_envelope():
    assert A.h_wheel == pytest.approx(4880.0, rel=1e-3)
    assert 4 * A.h_wheel == pytest.approx(M.cmg.h_max, rel=1e-12)
    e = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    np.testing.assert_allclose(A.momentum_B(A.saturation_angles(e)), 4 * A.h_wheel * e,
                               rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(A.outer_axes_B, axis=1), 1.0, rtol=1e-15)


def test_spin_axes_are_unit_and_the_jacobian_is_the_derivative_of_h():
    for _ in range(20):
        d = RNG.uniform(-math.pi, math.pi, 8)
        np.testing.assert_allclose(np.linalg.norm(A.spin_axes_B(d), axis=1), 1.0,
                                   rtol=1e-14)
        J = A.jacobian_B(d)
        eps = 1e-6
        fd = np.column_stack([(A.momentum_B(d + eps * e) - A.momentum_B(d - eps * e))
                              / (2 * eps) for e in np.eye(8)])
        np.testing.assert_allclose(J, fd, rtol=0, atol=1e-7 * A.h_wheel)
        # a gimbal rotation moves its spin axis perpendicular to it: s_i . ds_i/dq = 0
        s = A.spin_axes_B(d)
        for i in range(4):
            assert abs(s[i] @ J[:, i]) < 1e-9 * A.h_wheel
            assert abs(s[i] @ J[:, 4 + i]) < 1e-9 * A.h_wheel


def test_scalar_kernel_equals_the_numpy_implementation():
    p = A.kernel_params()
    for k in range(100):
        d = RNG.uniform(-math.pi, math.pi, 8)
        u, w = RNG.normal(0, 150, 3), RNG.normal(0, 1e-3, 3)
        sat = [None, True, False][k % 3]
        ref = A.command(d, u, w, on_envelope=sat)
        dd, r = command_kernel(p, d.tolist(), tuple(u.tolist()), tuple(w.tolist()), sat)
        np.testing.assert_allclose(dd, ref.delta_dot, rtol=1e-12,
                                   atol=1e-13 * np.abs(ref.delta_dot).max())
        np.testing.assert_allclose(r[0:3], A.momentum_B(d), rtol=1e-13, atol=1e-9)
        np.testing.assert_allclose(r[0:3], momentum_kernel(p, list(d)), rtol=1e-15,
                                   atol=1e-10)
        np.testing.assert_allclose(r[3:6], ref.h_dot_B, rtol=1e-12, atol=1e-10)
        np.testing.assert_allclose(r[6:9], ref.u_B, rtol=1e-12, atol=1e-10)
        assert r[9] == pytest.approx(ref.singularity_measure, rel=1e-12)
        assert (r[11], r[12], r[13]) == (ref.envelope_active, ref.rate_active,
                                         ref.gimbal_rate_active)
        # plain Python numbers: fast scalar arithmetic, and JSON-serializable FMU state
        assert all(type(x) in (float, bool) for x in (*dd, *r))


# ---------------------------------------------------------------------- steering law
def test_away_from_singularities_the_torque_is_delivered():
    """Well-conditioned configurations (m >= 1): the SR weight is below 5e-7 and the
    torque error below 1e-5 of the command (measured: at most 2e-6; 1e-14 at the Table 1
    configuration, m = 3.5)."""
    n = 0
    for _ in range(200):
        d = RNG.uniform(-math.pi, math.pi, 8)
        if A.singularity_measure(d) < 1.0:
            continue
        n += 1
        u = RNG.normal(0, 1, 3)
        u *= 150.0 / np.linalg.norm(u)
        w = RNG.normal(0, 1e-3, 3)
        out = A.command(d, u, w, on_envelope=False)
        assert not (out.rate_active or out.gimbal_rate_active)
        assert out.sr_weight < 5e-7
        assert np.linalg.norm(out.torque_error_B) < 1e-5 * np.linalg.norm(u)
    assert n > 150


@pytest.mark.parametrize("kind", ["saturation", "internal"])
def test_at_a_singular_configuration_the_singular_direction_is_lost(kind):
    """All spins along e (saturation, |h| = 4 h_w) or two along e and two along -e (an
    internal singularity at h = 0): m = 0, no momentum rate along e can be produced, the
    command's component along e is lost entirely; normal to e the SR weight lambda0 costs
    under 1 percent."""
    e = np.array([0.2, 0.9, -0.4])
    e /= np.linalg.norm(e)
    d = A.saturation_angles(e) if kind == "saturation" else A.internal_singular_angles(e)
    assert A.singularity_measure(d) < 1e-7
    U, S, _ = np.linalg.svd(A.jacobian_B(d))
    assert abs(abs(U[:, 2] @ e) - 1.0) < 1e-12 and S[2] < 1e-9 * A.h_wheel
    np.testing.assert_allclose(np.linalg.norm(A.momentum_B(d)),
                               4 * A.h_wheel if kind == "saturation" else 0.0, atol=1e-8)
    z = np.zeros(3)
    along = A.command(d, 100.0 * e, z, on_envelope=False)  # no Eq. 5 removal: steering only
    assert along.sr_weight == pytest.approx(A.sr_lambda0, rel=1e-6)
    np.testing.assert_allclose(along.torque_error_B, -100.0 * e, atol=1e-6)
    n = np.cross(e, [1.0, 0.0, 0.0])
    n /= np.linalg.norm(n)
    normal = A.command(d, 100.0 * n, z, on_envelope=False)
    err = np.linalg.norm(normal.torque_error_B) / 100.0
    assert 1e-4 < err < 1e-2  # the price of the SR weight at m = 0
    assert abs(normal.u_B @ e) < 1e-9


def test_torque_error_grows_as_the_configuration_approaches_saturation():
    """Along a path from a regular configuration to the saturation singularity, m falls to
    0 and the error for a command along the singular direction rises from ~0 to 100 %
    (measured: 5e-13 at m = 2.4, 1e-7 at m = 1.3, 2e-3 at m = 0.53, 0.11 at m = 0.26)."""
    e = np.array([0.0, 0.0, 1.0])
    d0, d1 = A.default_angles(), A.saturation_angles(e)
    errs, ms = [], []
    for s in (0.0, 0.5, 0.8, 0.88, 0.9, 0.92, 0.94, 0.96, 0.98, 1.0):
        d = (1 - s) * d0 + s * d1
        out = A.command(d, 50.0 * e, np.zeros(3), on_envelope=False)
        ms.append(out.singularity_measure)
        errs.append(np.linalg.norm(out.torque_error_B) / 50.0)
    assert ms[0] > 4.0 and ms[-1] < 1e-7
    assert errs[0] < 1e-9 and errs[-1] == pytest.approx(1.0, abs=1e-6)
    assert errs[-2] > 1e-4  # already degraded one tenth of the path before


def test_gimbal_rate_limit_is_respected_and_keeps_the_torque_direction():
    arr = DGCMGArray(gimbal_rate_max=0.01, hdot_max=1e4)
    d = arr.default_angles()
    u = np.array([200.0, -150.0, 100.0])
    out = arr.command(d, u, np.zeros(3), on_envelope=False)
    assert out.gimbal_rate_active
    assert np.abs(out.delta_dot).max() == pytest.approx(0.01, rel=1e-14)
    free = DGCMGArray(gimbal_rate_max=10.0, hdot_max=1e4).command(d, u, np.zeros(3), False)
    k = 0.01 / np.abs(free.delta_dot).max()
    np.testing.assert_allclose(out.u_B, k * free.u_B, rtol=1e-12)
    assert k < 1.0


def test_eq5_6_limits_act_on_the_command_as_in_the_momentum_level_array():
    d = A.gimbal_angles_for(M.boundary.h0_cmg_B)
    w = np.array([1e-4, -1.1e-3, 2e-5])
    u = np.array([400.0, 0.0, -300.0])
    out = A.command(d, u, w)
    ref = limit_cmg_torque(u, A.momentum_B(d), w, A.h_max, A.hdot_max)
    assert out.rate_active and ref.rate_active
    np.testing.assert_allclose(out.h_dot_cmd_B, ref.h_dot_B, rtol=1e-14)
    np.testing.assert_allclose(out.u_B, ref.u_B, rtol=1e-8)  # regular: delivered


# ---------------------------------------------------------------------- conservation
def test_integrated_gimbal_rates_conserve_the_array_momentum_balance():
    """Integrate the gimbal angles under a time-varying command and body rate: the array
    momentum h(delta(t)) equals h0 + the integral of the delivered rate A delta_dot, and of
    u - omega x h (Eq. 4) with the delivered torque u."""
    d0 = A.gimbal_angles_for(M.boundary.h0_cmg_B)

    def u_cmd(t):
        return np.array([60 * np.sin(2e-3 * t), -40 * np.cos(3e-3 * t), 30.0])

    def omega(t):
        return np.array([1e-4 * np.cos(1e-3 * t), -1.1e-3, 5e-5 * np.sin(2e-3 * t)])

    def rhs(t, x):
        out = A.command(x[:8], u_cmd(t), omega(t))
        h = A.momentum_B(x[:8])
        return np.concatenate((out.delta_dot, out.h_dot_B,
                               out.u_B - np.cross(omega(t), h)))

    T = 900.0
    x0 = np.concatenate((d0, np.zeros(6)))
    sol = solve_ivp(rhs, (0.0, T), x0, method="DOP853", rtol=1e-11, atol=1e-11)
    dh = A.momentum_B(sol.y[:8, -1]) - M.boundary.h0_cmg_B
    assert np.linalg.norm(dh) > 1e4  # a large exchange of momentum
    np.testing.assert_allclose(dh, sol.y[8:11, -1], rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(dh, sol.y[11:14, -1], rtol=1e-9, atol=1e-6)


def test_initial_angles_realise_h0_and_refuse_the_impossible():
    for h0 in (M.boundary.h0_cmg_B, M.boundary.hf_cmg_B, np.zeros(3),
               np.array([15000.0, -8000.0, 6000.0])):
        d = A.gimbal_angles_for(h0)
        np.testing.assert_allclose(A.momentum_B(d), h0, rtol=0, atol=1e-8 * A.h_wheel)
    d = A.gimbal_angles_for(M.boundary.h0_cmg_B)
    assert A.singularity_measure(d) > 3.0  # the Table 1 start is far from singular
    with pytest.raises(ValueError, match="capacity"):
        A.gimbal_angles_for(np.array([0.0, 0.0, 4 * A.h_wheel * 1.001]))


def test_invalid_parameters_are_refused():
    with pytest.raises(ValueError, match="h_wheel"):
        DGCMGArray(h_wheel=0.0)
    with pytest.raises(ValueError, match="sr_mu"):
        DGCMGArray(sr_mu=-1.0)
    with pytest.raises(ValueError, match="outer_axes_B"):
        DGCMGArray(outer_axes_B=np.zeros((4, 3)))


def test_a_huge_command_saturates_the_commanded_rate():
    """Issue 15 item 6 in the double-gimbal array: a 1e155 Nm command is limited to
    |h_dot_cmd| = hdot_max along itself (it used to overflow to a zero command)."""
    arr = DGCMGArray()
    d = arr.default_angles()
    e = np.array([2.0, 1.0, -2.0]) / 3.0
    out = arr.command(d, 1e155 * e, np.zeros(3))
    assert out.rate_active
    np.testing.assert_allclose(out.h_dot_cmd_B, arr.hdot_max * e, rtol=1e-12)
    # the scalar kernel of the FMU: the same limited command, hence the same gimbal rates
    dd, r = command_kernel(arr.kernel_params(), d.tolist(), tuple((1e155 * e).tolist()),
                           (0.0, 0.0, 0.0))
    assert r[12]  # rate_active
    np.testing.assert_allclose(dd, out.delta_dot, rtol=1e-12, atol=1e-15)
