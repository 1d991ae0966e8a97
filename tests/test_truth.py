"""Monolithic truth model: Section 4.1 acceptance, Eq. 12 invariant, tolerance convergence."""

import numpy as np
import pytest
from zpm_limit_case import MISSION, limit_case

from cosim.scenario import load_scenario
from zpm_models.case import Case
from zpm_models.guidance import Strategy
from zpm_models.mission import GuidanceGains
from zpm_models.nominal import load_default_nominal
from zpm_models.truth import SolverSettings, simulate_truth

SC = load_scenario("4.1")


@pytest.fixture(scope="module")
def runs_41(truth_41):
    return truth_41


def test_no_initial_error_traditional_tracking_follows_nominal(nominal):
    res = simulate_truth(Case(SC.mission, Strategy.TRADITIONAL), nominal)
    assert res.metrics.H_error < 0.5
    assert res.metrics.attitude_error_deg < 1e-4
    assert res.metrics.h_cmg_error < 0.5


def test_traditional_keeps_momentum_error_constant_eq12(runs_41):
    res = runs_41[Strategy.TRADITIONAL]
    dH = np.linalg.norm(res.series["delta_H_O"], axis=1)
    assert np.all(np.abs(dH - 4500.0) <= 1.0), (dH.min(), dH.max())
    assert res.metrics.h_cmg_error == pytest.approx(4500.0, abs=1.0)
    # Eq. 12: the CMG momentum error is constant in inertial space, not only in norm.
    from zpm_models.frames import to_inertial
    ts, s, h = res.t, res.series["sigma_BO"], res.series["h_cmg_B"]
    n = SC.mission.orbit_rate
    nom = load_default_nominal().sample_many(ts)  # cached
    err_I = np.array([to_inertial(h[k] - nom["h_cmg_B"][k], s[k], ts[k], n)
                      for k in range(ts.size)])
    assert np.max(np.linalg.norm(err_I - err_I[0], axis=1)) < 2.0


def test_ltac_reduces_the_error_as_in_table2(runs_41):
    err = runs_41[Strategy.LTAC].metrics.h_cmg_error
    assert 0.5 * 268.24 <= err <= 2.0 * 268.24, err


def test_rtac_eliminates_the_error_as_in_table2(runs_41):
    m = runs_41[Strategy.RTAC].metrics
    assert m.h_cmg_error <= 2.0, m
    assert m.attitude_error_deg <= 0.01, m


def test_rtac_with_negated_coupling_is_worse(nominal, runs_41):
    g = SC.mission.gains
    mission = SC.mission.replace(gains=GuidanceGains(k_a=g.k_a, k_r1=-g.k_r1, k_r2=-g.k_r2,
                                                     omega_n=g.omega_n, zeta=g.zeta))
    case = Case(mission, Strategy.RTAC, h_cmg_error_B=SC.h_cmg_error_B)
    bad = simulate_truth(case, nominal).metrics
    assert bad.h_cmg_error > 5 * runs_41[Strategy.RTAC].metrics.h_cmg_error


@pytest.fixture(scope="module")
def limits_reference(nominal):
    """The limit-riding case (envelope in and out, rate limit, shadow switch), default
    settings: DOP853 at rtol 1e-9."""
    return simulate_truth(limit_case(nominal), nominal, SolverSettings(output_step=1.0))


@pytest.mark.parametrize("method", ["RK45", "Radau"])
def test_other_integrators_converge_to_the_same_solution(nominal, limits_reference, method):
    """Across the limiter's events the answer does not depend on the integrator: an explicit
    5th-order and an implicit method agree with DOP853 (measured 4e-8 .. 1.4e-7 Nms),
    while a 3rd-order one at a loose tolerance is visibly off (1e-3 Nms), so the comparison
    can fail. Tolerance is no lever here: integrating knot to knot (0.5-4 s) and event to
    event keeps every solver step short, the final state moves by < 1e-9 Nms from rtol
    1e-4 to 1e-11."""
    ref = limits_reference.series["x"][-1]

    def final(method, rtol):
        st = SolverSettings(method=method, rtol=rtol, atol_sigma=rtol * 1e-3,
                            atol_omega=rtol * 1e-6, atol_h=rtol * 1e2, output_step=60.0)
        return simulate_truth(limit_case(nominal), nominal, st).series["x"][-1]

    x = final(method, 1e-10)
    assert np.linalg.norm(x[6:9] - ref[6:9]) < 1e-5
    assert np.linalg.norm(x[0:3] - ref[0:3]) < 1e-11
    rough = final("RK23", 1e-3)
    assert np.linalg.norm(rough[6:9] - ref[6:9]) > 1e-4


def test_series_are_consistent(runs_41):
    res = runs_41[Strategy.RTAC]
    s = res.series
    assert s["sigma_BO"].shape == (res.t.size, 3)
    assert res.t[0] == 0.0 and res.t[-1] == 6000.0
    assert not s["rate_active"].any() and not s["envelope_active"].any()  # Sec. 4.1


def test_recorded_limits_hold_where_the_loop_rides_them(limits_reference):
    """Eq. 5-6 in the recorded series of a case that reaches both limits: |h_dot| is
    hdot_max where the rate limit acts, never above; on the envelope nothing points out."""
    s = limits_reference.series
    env, rate = s["envelope_active"], s["rate_active"]
    assert env.sum() >= 5 and rate.sum() >= 20
    hdot = s["u_B"] - np.cross(s["omega_BI_B"], s["h_cmg_B"])
    norm = np.linalg.norm(hdot, axis=1)
    hdot_max, h_max = MISSION.cmg.hdot_max, MISSION.cmg.h_max
    assert np.all(norm <= hdot_max * (1 + 1e-12))
    np.testing.assert_allclose(norm[rate], hdot_max, rtol=1e-12)
    h = s["h_cmg_B"]
    np.testing.assert_allclose(np.linalg.norm(h[env], axis=1), h_max, rtol=1e-9)
    radial = np.einsum("ij,ij->i", hdot[env], h[env]) / h_max
    assert np.all(radial <= 1e-9 * hdot_max)
    # and where the command asks less than the limit off the envelope, it is delivered
    free = ~env & ~rate
    np.testing.assert_allclose(s["u_B"][free], s["u_cmd_B"][free], rtol=1e-12)
