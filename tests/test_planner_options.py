"""Planner options for alternative nominals (issue 12, benchmarks/table5_nominals.py): the
``effort`` objective and the momentum margin ``h_limit_factor``. Coarse meshes (about a
second each); the default plan and its metadata are checked in tests/test_planner.py."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("casadi")

from zpm_models.mission import paper_mission
from zpm_models.planner import PlannerSettings, plan

M = paper_mission()
COARSE = PlannerSettings(n_intervals=24, end_interval=5.0, dense_dt_end=2.5, dense_dt=10.0)


def _effort(r) -> float:
    """int |dh_c/dt|^2 dt [N^2 m^2 s] of the stored reference (trapezoid on its knots)."""
    t, hd = r.arrays["t"], r.arrays["h_cmg_dot_B"]
    return float(np.trapezoid(np.sum(hd**2, axis=1), t))


def _peak(r) -> float:
    return float(np.linalg.norm(r.solution.x_nodes[:, 6:9], axis=1).max())


def test_default_metadata_has_no_later_setting_and_a_set_one_is_recorded():
    """A default plan's metadata stays that of the shipped files (format version 1)."""
    assert "h_limit_factor" not in PlannerSettings().to_dict()
    assert PlannerSettings(h_limit_factor=0.7).to_dict()["h_limit_factor"] == 0.7


@pytest.mark.parametrize("bad", [0.0, -0.5, 1.2, float("nan")])
def test_bad_h_limit_factor_is_rejected_naming_the_field(bad):
    with pytest.raises(ValueError, match=r"h_limit_factor: must be in \(0, 1\]"):
        PlannerSettings(h_limit_factor=bad)


def test_momentum_margin_binds_the_integral_plan():
    """The integral plan peaks near 0.8 h_max; with h_limit_factor 0.65 it rides 0.65 h_max
    (Eq. 5 tightened) and holds the Table 1 end states all the same."""
    h_max = M.cmg.h_max
    free = plan(M, COARSE.replace(objective="integral"))
    capped = plan(M, COARSE.replace(objective="integral", h_limit_factor=0.65))
    assert _peak(free) > 0.75 * h_max
    assert _peak(capped) == pytest.approx(0.65 * h_max, rel=1e-6)
    assert capped.summary()["hf_error"] < 1.0  # [Nms]
    assert capped.metadata["planner"]["settings"]["h_limit_factor"] == 0.65


def test_effort_objective_spends_less_control_than_min_peak():
    """Minimum control effort: less int |hdot|^2 than the min-peak plan, paid in momentum
    (a higher peak |h_c|)."""
    eff = plan(M, COARSE.replace(objective="effort"))
    pk = plan(M, COARSE)
    assert _effort(eff) < 0.5 * _effort(pk)
    assert _peak(eff) > _peak(pk)
    assert eff.metadata["planner"]["objective_definition"] == "int |hdot/hdot_plan|^2 dtau"
