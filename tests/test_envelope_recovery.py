"""Table 5 under RTAC and the CMG momentum envelope (Sec. 3.3, Sec. 4; docs/conventions.md,
"Table 5: two RTAC samples").

The paper: saturation "occurs sometimes", and "as long as the error in the total angular
momentum vanishes, Proposition 1 guarantees that ... the CMGs momentum saturation will be
gotten rid of ultimately". On the truth model most large Table 5 draws ride the envelope
after the initial adjustment step and leave it; the draws that are lost are lost to the
envelope alone, not to the target or the adjusting law. Slow: each run integrates 6000 s.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.util
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cosim.scenario import load_scenario
from zpm_models.truth import simulate_truth


def _run(index: int, h_max: float | None = None, nominal=None):
    sc = load_scenario("table5")
    if h_max is not None:
        m = sc.mission
        sc = dataclasses.replace(sc, mission=dataclasses.replace(
            m, cmg=dataclasses.replace(m.cmg, h_max=h_max)))
    case, _ = sc.sample_case("rtac", index)
    return sc, simulate_truth(case, sc.nominal() if nominal is None else nominal)


@pytest.mark.slow
def test_rtac_rides_the_envelope_then_leaves_it_and_reaches_the_terminal_state():
    """Sample 41 (|delta_H^o(t0)| 5225 Nms, delta_sigma(t0) 23.6 deg) reaches h_max within
    100 s, slides on it for about a quarter of the maneuver, leaves it for good (the
    command turns inward, Eq. 5 then no longer acts) and ends as the unsaturated samples
    do (measured 30.6 Nms, 0.023 deg; paper average 38.4 Nms)."""
    sc, r = _run(41)
    h_max = sc.mission.cmg.h_max
    env = r.series["envelope_active"]
    h = np.linalg.norm(r.series["h_cmg_B"], axis=1)
    assert h.max() <= h_max * (1 + 1e-9)
    assert r.t[np.argmax(env)] <= 100.0
    assert env.mean() > 0.15
    last_on = r.t[np.flatnonzero(env)[-1]]
    assert last_on < 0.5 * sc.mission.tf, last_on
    # off the envelope the momentum error decays again: far below the initial 5225 Nms
    dH = np.linalg.norm(r.series["delta_H_O"], axis=1)
    assert dH[-1] < 0.02 * dH[0], (dH[0], dH[-1])
    assert r.metrics.h_cmg_error < 2 * 38.4
    assert r.metrics.attitude_error_deg < 0.1


@pytest.mark.slow
def test_a_lost_sample_is_lost_to_the_envelope_alone():
    """Sample 50 (delta_sigma(t0) 23.6 deg) with the envelope rides h_max from t = 70 s to
    tf and is lost (measured 157 deg). Without it the same guidance ends at the terminal
    state (measured 31 Nms, 0.02 deg), after a transient that asks for more than twice
    h_max (measured 44 873 Nms): the target and the adjusting law are right for this
    inertia, and no nominal margin (ours rides 11 331 of 19 524 Nms) could hold the
    transient inside the envelope."""
    sc, lost = _run(50)
    h_max = sc.mission.cmg.h_max
    assert lost.series["envelope_active"][10:].all()  # from t = 100 s to tf
    assert lost.metrics.attitude_error_deg > 30.0
    _, free = _run(50, h_max=1e9)
    assert not free.series["envelope_active"].any()
    assert np.linalg.norm(free.series["h_cmg_B"], axis=1).max() > 2 * h_max
    assert free.metrics.h_cmg_error < 50.0
    assert free.metrics.attitude_error_deg < 0.1


@functools.cache
def table5_nominals() -> Any:
    """benchmarks/table5_nominals.py as a module: its ``first_step_deg`` is the one
    computation of the first adjustment step that the tests and the doc tables use."""
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "table5_nominals.py"
    spec = importlib.util.spec_from_file_location("table5_nominals", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _initial_step_deg(table: str, nominal=None, indices=None) -> np.ndarray:
    """Principal angle of the first adjustment delta_sigma(t0) = -k_a C^T R delta_H^o(t0)
    (Eq. 18) of every draw of a campaign (or of ``indices``), under RTAC."""
    sc = load_scenario(table)
    nom = sc.nominal() if nominal is None else nominal
    step = table5_nominals().first_step_deg
    idx = range(sc.dispersion.samples) if indices is None else indices
    return np.array([step(sc, nom, "rtac", i)[0] for i in idx])


def test_the_inertia_draw_puts_table5_initial_steps_where_losses_start():
    """RTAC losses concentrate at initial steps beyond about 29 deg (truth runs of 1000
    draws, docs/conventions.md "Table 5: two RTAC samples"). Tables 3-4 (no inertia
    dispersion) stay below (measured maxima 28.4 and 29.8 deg) and lose no sample; Table 5's
    inertia part of delta_H^o(t0) carries its tail beyond (sample 43: 35.2 deg, lost)."""
    steps = {t: _initial_step_deg(t) for t in ("table3", "table4", "table5")}
    assert steps["table3"].max() < 30.0 and steps["table4"].max() < 30.0
    assert int(np.argmax(steps["table5"])) == 43
    assert steps["table5"].max() > 33.0


@pytest.mark.slow
def test_which_draws_are_lost_hinges_on_the_nominal_path_not_on_the_first_step(tmp_path):
    """Another nominal of the same mission (the ``integral`` objective, min int |h_c|^2,
    peak 15 952 Nms against the shipped 11 335): the first RTAC steps are the same within
    3 % (Table 1 fixes C(t0); the nominal enters only through the inertia offset of the
    target), yet sample 50, lost with the shipped nominal, leaves the envelope and ends
    within the paper's maximum (measured 36 Nms), and sample 32, kept by the shipped
    nominal (141 Nms), is lost (measured 15 438 Nms, 3 deg and more): on the envelope the
    outcome follows the path flown after t0 (docs/conventions.md, "Other nominals")."""
    pytest.importorskip("casadi")
    from zpm_models.nominal import NominalTrajectory
    from zpm_models.planner import PlannerSettings, plan, write_nominal_file

    shipped = load_scenario("table5").nominal()
    other = NominalTrajectory.load(write_nominal_file(
        plan(shipped.mission, PlannerSettings(objective="integral")), tmp_path / "int.npz"))
    steps = {k: _initial_step_deg("table5", n, (32, 43, 50))
             for k, n in (("shipped", shipped), ("other", other))}
    np.testing.assert_allclose(steps["other"], steps["shipped"], rtol=0.03)
    _, kept = _run(50, nominal=other)
    assert kept.metrics.h_cmg_error < 383.0 and kept.metrics.attitude_error_deg < 0.86
    assert not kept.series["envelope_active"][-100:].any()  # off the envelope at the end
    _, before = _run(32)
    _, lost = _run(32, nominal=other)
    assert before.metrics.h_cmg_error < 383.0
    assert lost.metrics.h_cmg_error > 1000.0 and lost.metrics.attitude_error_deg > 2.0
