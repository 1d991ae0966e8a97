"""Scenario files: every shipped one loads; bad files are errors naming the key."""

import numpy as np
import pytest

from cosim.scenario import Scenario, ScenarioError, list_scenarios, load_scenario
from zpm_models.guidance import Strategy


def test_all_shipped_scenarios_load():
    names = list_scenarios()
    assert {"4.1", "4.2", "4.3", "table3", "table4", "table5"} <= set(names)
    for n in names:
        sc = load_scenario(n)
        assert sc.strategies == (Strategy.TRADITIONAL, Strategy.LTAC, Strategy.RTAC)


def test_section_4_single_runs_as_specified():
    s41, s42, s43 = (load_scenario(n) for n in ("4.1", "4.2", "4.3"))
    np.testing.assert_array_equal(s41.case("rtac").h_cmg_error_B, [4500, 0, 0])
    np.testing.assert_array_equal(s42.case("ltac").v_d_B, [4, 4, 4])
    c43 = s43.case("traditional")
    np.testing.assert_allclose(c43.J_true, 1.1 * s43.mission.inertia_B)
    np.testing.assert_allclose(c43.J_ctrl, c43.J_true)  # known to the controller
    assert s41.paper_value(Strategy.RTAC, "h_cmg_error") == 0.6874


def test_dispersion_draws_have_the_stated_magnitudes_and_are_seeded():
    sc = load_scenario("table5")
    n = sc.mission.orbit_rate
    case, p = sc.sample_case("rtac", 7)
    assert np.degrees(4 * np.arctan(np.linalg.norm(case.attitude_error_BO))) == pytest.approx(3)
    assert np.linalg.norm(case.omega_error_B) == pytest.approx(0.03 * n)
    assert np.linalg.norm(case.h_cmg_error_B) == pytest.approx(800)
    assert all(0.95 <= k <= 1.05 for k in p["principal_moment_scale"])
    again, p2 = sc.sample_case("traditional", 7)  # same draw for every strategy
    assert p == p2
    np.testing.assert_array_equal(again.J_true, case.J_true)
    _, other = sc.sample_case("rtac", 8)
    assert other["h_cmg_error_B"] != p["h_cmg_error_B"]


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"name": "x", "title": "t", "colour": 1}, "unknown key"),
        ({"name": "x", "title": "t", "plant": {"inertia": 2}}, r"plant: unknown key"),
        ({"name": "x", "title": "t", "strategies": ["pid"]}, "strategy"),
        ({"name": "x", "title": "t", "initial_error": {"h_cmg_B": [1, 2]}}, "h_cmg_B"),
        ({"name": "x", "title": "t", "plant": {"inertia_scale": 7.0}}, "inertia_scale"),
        ({"name": "x", "title": "t", "mission": {"tf": -1}}, "mission.tf"),
        ({"name": "x", "title": "t", "dispersion": {"samples": 0}}, "samples"),
        ({"name": "x", "title": "t", "paper": {"rtac": {"h_error": 1}}}, "paper.rtac"),
    ],
)
def test_bad_scenarios_name_the_key(data, match):
    with pytest.raises(ScenarioError, match=match):
        Scenario.from_dict(data)


def test_unknown_scenario_lists_the_shipped_ones():
    with pytest.raises(ScenarioError, match=r"4\.1"):
        load_scenario("no-such-scenario")
