"""Section 4.3: the total-momentum target for the controller's inertia (zpm_models.target).

The target H~' is checked against an independent backward integration of Eq. 8 with the
controller's full environment model, its rate against Eq. 8 itself, its terminal value
against Eq. 7 with J_ctrl, and the closed loop (truth model) against the paper's claim that
RTAC reaches the fixed terminal states for inertias it was not tuned for.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from zpm_models.case import Case
from zpm_models.environment import EnvironmentModel
from zpm_models.frames import omega_OI_O
from zpm_models.guidance import GuidanceController, Strategy
from zpm_models.mrp import dcm
from zpm_models.target import (
    INERTIA_COMPONENTS,
    momentum_target_basis,
    terminal_momentum_O,
)
from zpm_models.truth import simulate_truth


@pytest.fixture(scope="module")
def mission(nominal):
    return nominal.mission


def _inertias(mission):
    """1.1 J (Sec. 4.3), 0.9 J and a non-uniform scaling of the principal moments."""
    J = mission.inertia_B
    return {"1.10 J": 1.1 * J, "0.90 J": 0.9 * J,
            "principal x (0.92, 1.04, 1.07)":
                mission.with_inertia_scale(np.array([0.92, 1.04, 1.07])).inertia_B}


@pytest.mark.parametrize("label", ["1.10 J", "principal x (0.92, 1.04, 1.07)"])
def test_target_is_eq8_with_the_controller_inertia_backward_from_tf(nominal, mission, label):
    """H~^o + D(t) equals Eq. 8 integrated backward along s~ with J_ctrl (gravity gradient +
    aero, the controller's model) from R_f^T (J_ctrl w~_f + h~_c(tf)), to 1e-3 Nms: what is
    left is the planner's H~^o against Eq. 8 along its own interpolated s~ (measured 2.6e-4
    for 1.1 J, 4.8e-5 for the principal scaling); D alone is checked tighter below."""
    J_ctrl = _inertias(mission)[label]
    env = EnvironmentModel.from_mission(mission, inertia_B=J_ctrl)
    w_o = omega_OI_O(mission.orbit_rate)

    def eq8(t, H_O):
        return -np.cross(w_o, H_O) + env.modelled_O(nominal.sample(t).sigma_BO, t)

    nf = nominal.sample(mission.tf)
    H_f = dcm(nf.sigma_BO).T @ (J_ctrl @ nf.omega_BI_B + nf.h_cmg_B)
    t_check = np.linspace(mission.tf, mission.t0, 25)
    sol = solve_ivp(eq8, (mission.tf, mission.t0), H_f, method="DOP853", rtol=1e-12,
                    atol=1e-8, t_eval=t_check)
    D = momentum_target_basis(nominal).offset(J_ctrl)
    target = np.array([nominal.sample(t).H_O + D(t) for t in t_check])
    np.testing.assert_allclose(target, sol.y.T, rtol=0, atol=1e-3)
    # The offset is not a small correction: thousands of Nms at t0 under 10 % inertia error.
    assert np.linalg.norm(D(mission.t0)) > 1e3


def test_offset_is_its_own_ode_integrated_backward_to_1e_5_nms(nominal, mission):
    """D alone against an independent backward integration of its linear ODE (module doc:
    dD/dt = -w_o x D + R^T tau_gg(dJ), D(tf) = R_f^T dJ w~_f; DOP853, rtol 1e-13), at every
    knot, for a full symmetric dJ (off-diagonal terms too). Measured 1.0e-6 Nms of |D| up to
    5.0e3 Nms (the reference's own error: 3.8e-7 at rtol 1e-14). 1e-5 Nms catches an interval
    quadrature that is not exact to round-off: the midpoint rule (1 Gauss node) gives
    4.3e-3 Nms. 2 nodes are not caught and need not be: 3 are exact to round-off and 2 differ
    from 8 by 7e-14 of |D|, below any reference (docs/conventions.md, Section 4.3)."""
    J = mission.inertia_B
    J_ctrl = mission.with_inertia_scale(np.array([0.92, 1.04, 1.07])).inertia_B + np.array(
        [[0.0, 2e4, -1e4], [2e4, 0.0, 3e4], [-1e4, 3e4, 0.0]])
    gg = EnvironmentModel.from_mission(mission, inertia_B=J_ctrl - J)
    w_o = omega_OI_O(mission.orbit_rate)

    def rhs(t, D_O):
        s = nominal.sample(t).sigma_BO
        return -np.cross(w_o, D_O) + dcm(s).T @ gg.gravity_gradient_B(s)

    nf = nominal.sample(mission.tf)
    knots = nominal.grid["t"][::-1]
    sol = solve_ivp(rhs, (mission.tf, mission.t0), dcm(nf.sigma_BO).T @ ((J_ctrl - J)
                    @ nf.omega_BI_B), method="DOP853", rtol=1e-13, atol=1e-12, t_eval=knots)
    D = momentum_target_basis(nominal).offset(J_ctrl)
    offset = np.array([D(t) for t in knots])
    assert np.abs(offset).max() > 1e3
    np.testing.assert_allclose(offset, sol.y.T, rtol=0, atol=1e-5)


def test_target_rate_is_eq8_between_knots(nominal, mission):
    """The interpolated target is C1 and its rate (complex step, as the guidance's
    command_and_rate sees it) is Eq. 8's right-hand side for the offset between knots."""
    J_ctrl = _inertias(mission)["principal x (0.92, 1.04, 1.07)"]
    D = momentum_target_basis(nominal).offset(J_ctrl)
    dJ = J_ctrl - mission.inertia_B
    gg = EnvironmentModel.from_mission(mission, inertia_B=dJ)  # gravity gradient of dJ
    w_o = omega_OI_O(mission.orbit_rate)
    knots = nominal.grid["t"]
    for t in 0.5 * (knots[[3, 700, 1500, -4]] + knots[[4, 701, 1501, -3]]):
        rate = D(complex(t, 1e-20)).imag / 1e-20
        s = nominal.sample(t).sigma_BO
        expected = -np.cross(w_o, D(t)) + dcm(s).T @ gg.gravity_gradient_B(s)
        np.testing.assert_allclose(rate, expected, rtol=1e-6, atol=1e-9)


def test_terminal_value_and_planned_inertia(nominal, mission):
    """D(tf) makes the target the required terminal momentum with J_ctrl (Eq. 7, 13); at the
    planned inertia there is no offset and the controller's dH is H^o - H~^o bit for bit."""
    J = mission.inertia_B
    nf = nominal.sample(mission.tf)
    for J_ctrl in _inertias(mission).values():
        D = momentum_target_basis(nominal).offset(J_ctrl)
        np.testing.assert_allclose(nf.H_O + D(mission.tf),
                                   dcm(nf.sigma_BO).T @ (J_ctrl @ nf.omega_BI_B + nf.h_cmg_B),
                                   rtol=1e-12)
        np.testing.assert_allclose(nf.H_O + D(mission.tf),
                                   terminal_momentum_O(nf, J_ctrl, J), rtol=1e-12)
    assert terminal_momentum_O(nf, J, J) is nf.H_O
    g = GuidanceController.from_mission(mission, nominal, Strategy.RTAC)
    assert g.target_offset is None
    s = nominal.sample(1234.5)
    sig, w, h = s.sigma_BO + 1e-3, s.omega_BI_B * 1.01, s.h_cmg_B + 50.0
    H_O = dcm(sig).T @ (J @ w + h)
    out = g.command(1234.5, sig, w, h)
    np.testing.assert_allclose(out.delta_H_O, H_O - s.H_O, rtol=0, atol=1e-9)


def test_known_inertia_error_is_an_initial_momentum_error(nominal, mission):
    """Sec. 4.3: starting on the nominal state with J_ctrl = 1.1 J, the controller sees
    dH(t0) = H(t0) - H~'(t0), the gap between the momentum the station has and the one it
    needs to end on the terminal states; under the previous target it was zero."""
    J_ctrl = 1.1 * mission.inertia_B
    g = GuidanceController.from_mission(mission, nominal, Strategy.RTAC, J_ctrl=J_ctrl)
    n0 = nominal.sample(mission.t0)
    out = g.command(mission.t0, n0.sigma_BO, n0.omega_BI_B, n0.h_cmg_B)
    H0 = dcm(n0.sigma_BO).T @ (J_ctrl @ n0.omega_BI_B + n0.h_cmg_B)
    np.testing.assert_allclose(out.delta_H_O, H0 - n0.H_O - g.target_offset(mission.t0),
                               rtol=1e-12)
    assert np.linalg.norm(out.delta_H_O) > 1e3


def test_combination_is_linear_in_the_inertia_components(nominal, mission):
    """Each symmetric component enters once: the offset of dJ_a + dJ_b is the sum."""
    B = momentum_target_basis(nominal)
    J = mission.inertia_B
    assert len(INERTIA_COMPONENTS) == 6
    dA = np.array([[2e5, -3e4, 1e4], [-3e4, -1e5, 5e3], [1e4, 5e3, 4e5]])
    dB = np.diag([-1e5, 3e5, 2e4])
    for t in (mission.t0, 2345.6, mission.tf):
        np.testing.assert_allclose(
            B.offset(J + dA + dB)(t) - B.offset(J)(t),
            (B.offset(J + dA)(t) - B.offset(J)(t)) + (B.offset(J + dB)(t) - B.offset(J)(t)),
            rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(B.offset(J)(2345.6), 0.0)


def test_bad_inertia_is_rejected(nominal, mission):
    B = momentum_target_basis(nominal)
    J = mission.inertia_B.copy()
    J[0, 1] += 1e3
    with pytest.raises(ValueError, match="J_ctrl"):
        B.offset(J)
    with pytest.raises(ValueError, match="J_ctrl"):
        B.offset(np.eye(2))


@pytest.mark.parametrize("label", ["0.90 J", "principal x (0.92, 1.04, 1.07)"])
def test_rtac_reaches_the_terminal_states_for_other_inertias(nominal, mission, label):
    """Closed loop (truth model), the inertia known to the controller as in Sec. 4.3 but one
    the paper did not use: RTAC ends within 2 Nms and 0.01 deg of the terminal states."""
    J = _inertias(mission)[label]
    r = simulate_truth(Case(mission=mission, strategy=Strategy.RTAC, inertia_true_B=J),
                       nominal)
    assert r.metrics.h_cmg_error < 2.0, r.metrics
    assert r.metrics.attitude_error_deg < 0.01, r.metrics


def test_traditional_tracking_carries_the_initial_error_to_tf(nominal, mission):
    """Eq. 12 with this target: along s~ with the known 1.1 J the station's momentum and H~'
    obey the same Eq. 8, so the error is transported as a rotation and traditional tracking
    ends with |h_c error| = |dH(t0)| (1253 Nms here; paper 1210). The previous target had
    dH(t0) = 0 and the same terminal error: it could not tell the feedback in time."""
    J_ctrl = 1.1 * mission.inertia_B
    g = GuidanceController.from_mission(mission, nominal, Strategy.TRADITIONAL, J_ctrl=J_ctrl)
    n0 = nominal.sample(mission.t0)
    dH0 = np.linalg.norm(g.command(mission.t0, n0.sigma_BO, n0.omega_BI_B,
                                   n0.h_cmg_B).delta_H_O)
    r = simulate_truth(Case(mission=mission, strategy=Strategy.TRADITIONAL,
                            inertia_true_B=J_ctrl), nominal)
    assert r.metrics.h_cmg_error == pytest.approx(dH0, abs=0.5)
    assert np.linalg.norm(r.series["delta_H_O"], axis=1) == pytest.approx(dH0, abs=0.5)
