"""Table 5 inertia dispersion: one common factor or one per principal moment."""

import dataclasses

import numpy as np
import pytest

from cosim.scenario import Scenario, ScenarioError, load_scenario


def _with_draw(draw: str) -> Scenario:
    sc = load_scenario("table5")
    return dataclasses.replace(sc, dispersion=dataclasses.replace(
        sc.dispersion, principal_moment_draw=draw))


def test_common_draw_scales_the_whole_inertia_and_keeps_the_state_errors():
    common, indep = _with_draw("common"), _with_draw("independent")
    J = common.mission.inertia_B
    ks = []
    for i in (0, 43, 50):
        c, pc = common.sample_case("rtac", i)
        d, pd = indep.sample_case("rtac", i)
        k = pc["principal_moment_scale"][0]
        ks.append(k)
        assert pc["principal_moment_scale"] == [k, k, k]
        # k J: products of inertia scale too, the principal axes stay.
        np.testing.assert_allclose(c.J_true, k * J, rtol=1e-12)
        assert 0.95 <= k <= 1.05
        # The same seed draws the same state errors under either reading.
        for key in ("attitude_error_BO", "omega_error_B", "h_cmg_error_B"):
            assert pc[key] == pd[key]
        assert k == pd["principal_moment_scale"][0]
        # Independent factors change the moment ratios, so J_true is not a multiple of J.
        assert np.ptp(np.linalg.eigvalsh(d.J_true) / np.linalg.eigvalsh(J)) > 1e-4
    assert len(set(ks)) == 3


def test_principal_moment_draw_must_be_known():
    data = {"name": "x", "title": "t",
            "dispersion": {"principal_moment_scale": [0.95, 1.05],
                           "principal_moment_draw": "diagonal"}}
    with pytest.raises(ScenarioError, match=r"dispersion\.principal_moment_draw.*common"):
        Scenario.from_dict(data)
