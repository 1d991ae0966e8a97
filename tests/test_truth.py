"""Monolithic truth model: Section 4.1 acceptance, Eq. 12 invariant, tolerance convergence."""

import numpy as np
import pytest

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


def test_results_converge_as_tolerance_tightens(nominal):
    case = SC.case(Strategy.RTAC)
    final = {}
    for rtol in (1e-6, 1e-8, 1e-10):
        res = simulate_truth(case, nominal, SolverSettings(rtol=rtol, output_step=3000.0))
        final[rtol] = res.series["h_cmg_B"][-1]
    e6 = np.linalg.norm(final[1e-6] - final[1e-10])
    e8 = np.linalg.norm(final[1e-8] - final[1e-10])
    assert e8 < 1e-2, e8
    assert e8 < e6 or e6 < 1e-3, (e6, e8)


def test_series_are_consistent(runs_41):
    res = runs_41[Strategy.RTAC]
    s = res.series
    assert s["sigma_BO"].shape == (res.t.size, 3)
    assert res.t[0] == 0.0 and res.t[-1] == 6000.0
    # The delivered torque obeys the CMG rate limit everywhere.
    gyro = np.cross(s["omega_BI_B"], s["h_cmg_B"])
    assert np.all(np.linalg.norm(s["u_B"] - gyro, axis=1) <= SC.mission.cmg.hdot_max * 1.0001)
    assert np.all(np.linalg.norm(s["h_cmg_B"], axis=1) <= SC.mission.cmg.h_max * 1.0001)
