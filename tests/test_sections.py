"""Sections 4.1-4.3 single runs co-simulated (1 s step) against the paper and the README.

* Table 2 (4.1): every column against the paper's value (``scenarios/4.1.toml``) within the
  tolerances of ``TABLE2_TOLERANCE``, stated in the README.
* Section 4.2: the RTAC figures the paper's text gives, within ``SEC42_TOLERANCE``.
* Section 4.3: only invariants (our numbers there are being revised): the co-simulation
  agrees with the truth model, and the traditional error is what Eq. 12 predicts.
* The README's own figures (Table 2 and the Section 4.2 sentence) against these fresh
  runs, to within one unit of their last printed digit: they cannot go stale silently.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from zpm_doc_numbers import within_last_digit

from cosim.run import CosimRunner
from cosim.scenario import load_scenario
from zpm_models.guidance import Strategy
from zpm_models.metrics import TERMINAL_METRIC_NAMES
from zpm_models.truth import simulate_truth

README = Path(__file__).resolve().parents[1] / "README.md"
T, L, R = Strategy.TRADITIONAL, Strategy.LTAC, Strategy.RTAC

# metric -> (lo, hi): ours / paper must lie in [lo, hi]. Traditional tracking follows the
# nominal almost exactly here, so its attitude and rate errors need only stay below the
# paper's; the momentum errors are Eq. 12's 4500 Nms.
TABLE2_TOLERANCE = {
    T: {"attitude_error_deg": (0.0, 1.0), "omega_error": (0.0, 1.0),
        "h_cmg_error": (0.999, 1.001), "H_error": (0.999, 1.001)},
    L: {"attitude_error_deg": (0.9, 1.1), "omega_error": (0.9, 1.1),
        "h_cmg_error": (0.9, 1.1), "H_error": (0.9, 1.1)},
    R: {"attitude_error_deg": (0.85, 1.15), "omega_error": (0.5, 2.0),
        "h_cmg_error": (0.67, 1.5), "H_error": (0.9, 1.1)},
}
SEC42_TOLERANCE = {"attitude_error_deg": (0.9, 1.1), "h_cmg_error": (0.9, 1.1)}


@pytest.fixture(scope="module")
def runs(built_fmus, nominal):
    """(scenario, strategy) -> CosimRun of 4.1 (all), 4.2 (RTAC) and 4.3 (all)."""
    wanted = [("4.1", s) for s in Strategy] + [("4.2", R)] + [("4.3", s) for s in Strategy]
    out = {}
    with CosimRunner(built_fmus["zpm_plant"].parent, 1.0, nominal) as r:
        for name, s in wanted:
            out[name, s] = r.run(load_scenario(name).case(s),
                                 record=["cmg.h_cmg_B", "plant.sigma_BO"],
                                 record_every_s=6000.0)
    return out


@pytest.mark.parametrize("strategy", list(Strategy))
def test_table2_against_the_paper(runs, strategy):
    sc = load_scenario("4.1")
    ours = runs["4.1", strategy].metrics.as_dict()
    for metric, (lo, hi) in TABLE2_TOLERANCE[strategy].items():
        ratio = ours[metric] / sc.paper_value(strategy, metric)
        assert lo <= ratio <= hi, (metric, ours[metric], sc.paper_value(strategy, metric))


def test_section42_rtac_against_the_paper(runs):
    sc = load_scenario("4.2")
    ours = runs["4.2", R].metrics.as_dict()
    for metric, (lo, hi) in SEC42_TOLERANCE.items():
        ratio = ours[metric] / sc.paper_value(R, metric)
        assert lo <= ratio <= hi, (metric, ours[metric], sc.paper_value(R, metric))
    # the unmodelled torque is what is left: far above Section 4.1's RTAC error
    assert ours["h_cmg_error"] > 30 * runs["4.1", R].metrics.h_cmg_error


@pytest.fixture(scope="module")
def truth_43(nominal):
    sc = load_scenario("4.3")
    return {s: simulate_truth(sc.case(s), nominal) for s in (L, R)}


@pytest.mark.parametrize("strategy", [L, R])
def test_section43_cosim_agrees_with_the_truth_model(runs, truth_43, strategy):
    """Invariant, whatever 4.3's numbers are: the FMUs reproduce the monolithic model
    (LTAC and RTAC; traditional tracking is checked against a closed form below)."""
    h_c = runs["4.3", strategy].result.vector("cmg", "h_cmg_B")[-1]
    h_t = truth_43[strategy].series["h_cmg_B"][-1]
    assert np.linalg.norm(h_c - h_t) < 1.0
    m_c, m_t = runs["4.3", strategy].metrics, truth_43[strategy].metrics
    assert abs(m_c.H_error - m_t.H_error) < 1.0
    assert abs(m_c.attitude_error_deg - m_t.attitude_error_deg) < 1e-3


def test_section43_traditional_error_is_what_the_extra_inertia_carries(runs, nominal):
    """Traditional tracking follows the nominal motion, so with J_true = 1.1 J the CMGs end
    off by what the extra 0.1 J takes (inertial frame, dH_I/dt = tau_env_I): minus its body
    momentum change 0.1 Delta(J omega), plus its extra gravity-gradient impulse 0.1 int
    tau_gg (tau_gg is linear in J, the aerodynamic torque is not)."""
    from zpm_models.environment import EnvironmentModel
    from zpm_models.frames import to_inertial

    m = load_scenario("4.3").mission
    n = m.orbit_rate
    env = EnvironmentModel.from_mission(m)
    ts = np.linspace(m.t0, m.tf, 6001)
    gg_I = np.array([to_inertial(env.parts_B(s.sigma_BO, t)["gg"], s.sigma_BO, t, n)
                     for t in ts for s in [nominal.sample(t)]])
    impulse = np.sum(0.5 * (gg_I[1:] + gg_I[:-1]) * np.diff(ts)[:, None], axis=0)
    n0, nf = nominal.sample(m.t0), nominal.sample(m.tf)
    J = m.inertia_B
    dL = (to_inertial(J @ nf.omega_BI_B, nf.sigma_BO, m.tf, n)
          - to_inertial(J @ n0.omega_BI_B, n0.sigma_BO, m.t0, n))
    expect = np.linalg.norm(0.1 * (impulse - dL))
    assert runs["4.3", T].metrics.h_cmg_error == pytest.approx(expect, rel=1e-3)


# ---------------------------------------------------------------- README figures
def _readme_table2() -> dict[Strategy, dict[str, str]]:
    names = {"Traditional tracking": T, "Robust tracking, LTAC": L, "Robust tracking, RTAC": R}
    out = {}
    for line in README.read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells and cells[0] in names:
            out[names[cells[0]]] = {m: c.split()[0]
                                    for m, c in zip(TERMINAL_METRIC_NAMES, cells[1:],
                                                    strict=True)}
    return out


def test_readme_table2_is_what_runs(runs):
    table = _readme_table2()
    assert set(table) == set(Strategy)
    for s, cells in table.items():
        ours = runs["4.1", s].metrics.as_dict()
        for metric, printed in cells.items():
            assert within_last_digit(printed, ours[metric]), (s, metric, printed, ours[metric])


def test_readme_section42_sentence_is_what_runs(runs):
    text = " ".join(README.read_text().split())
    m = re.search(r"Section 4\.2 \(disturbance 4 Nm\): RTAC ends ([\d.]+) deg and ([\d.]+) "
                  r"Nms off", text)
    assert m, "README: the Section 4.2 sentence moved; update this test with it"
    ours = runs["4.2", R].metrics
    assert within_last_digit(m.group(1), ours.attitude_error_deg)
    assert within_last_digit(m.group(2), ours.h_cmg_error)


def test_last_digit_check():
    assert within_last_digit("0.0022", 0.00215) and not within_last_digit("0.0022", 0.0025)
    assert within_last_digit("2.4e-04", 2.36e-4) and not within_last_digit("2.4e-04", 2.2e-4)
    assert within_last_digit("4500", 4499.97) and not within_last_digit("4500", 4700.0)
    assert within_last_digit("254", 253.7) and not within_last_digit("254", 255.5)



def test_docs_cosim_vs_truth_figures_are_what_runs(runs, truth_41):
    """README ("agrees within 0.16 Nms and the attitude within 2.5e-4 deg") and the w_u = 0.1
    row of docs/planner.md (trad. / LTAC / RTAC in Nms) against fresh 4.1 runs."""
    from zpm_models.mrp import principal_angle_between

    dh, att = {}, {}
    for s in Strategy:
        x = truth_41[s].series["x"][-1]
        dh[s] = np.linalg.norm(runs["4.1", s].result.vector("cmg", "h_cmg_B")[-1] - x[6:9])
        att[s] = np.degrees(principal_angle_between(
            runs["4.1", s].result.vector("plant", "sigma_BO")[-1], x[0:3]))
    text = " ".join(README.read_text().split())
    m = re.search(r"the terminal CMG momentum agrees within ([\d.]+) Nms and the attitude "
                  r"within ([\d.e-]+) deg at a 1 s step", text)
    assert m, "README: the co-simulation accuracy sentence moved; update this test with it"
    bound_h, bound_att = float(m.group(1)), float(m.group(2))
    assert 0.8 * bound_h < max(dh.values()) <= bound_h, dh
    assert 0.8 * bound_att < max(att.values()) <= bound_att, att
    planner = (Path(__file__).resolve().parents[1] / "docs" / "planner.md").read_text()
    row = re.search(r"^\| \*\*0\.1\*\* \|.*\| ([\d.]+) / ([\d.]+) / ([\d.]+) Nms \|$",
                    planner, flags=re.M)
    assert row, "docs/planner.md: the w_u = 0.1 row moved; update this test with it"
    for s, printed in zip((T, L, R), row.groups(), strict=True):
        assert within_last_digit(printed, dh[s]), (s, printed, dh[s])
    fmus = (Path(__file__).resolve().parents[1] / "docs" / "fmus.md").read_text()
    row = re.search(r"^\| 1 s \| ([\d.]+) Nms \| ([\d.]+) Nms \| ([\d.]+) Nms \|$", fmus,
                    flags=re.M)
    assert row, "docs/fmus.md: the accuracy table moved; update this test with it"
    for s, printed in zip((T, L, R), row.groups(), strict=True):
        assert within_last_digit(printed, dh[s]), (s, printed, dh[s])


def test_readme_section43_sentence_is_what_runs(runs):
    text = " ".join(README.read_text().split())
    m = re.search(r"Section 4\.3 \(inertia 1\.1 J, known to the controller\): traditional "
                  r"([\d.]+) Nms, LTAC ([\d.]+), RTAC ([\d.]+) Nms and ([\d.e-]+) deg", text)
    assert m, "README: the Section 4.3 sentence moved; update this test with it"
    trad, ltac, rtac, rtac_att = m.groups()
    assert within_last_digit(trad, runs["4.3", T].metrics.h_cmg_error)
    assert within_last_digit(ltac, runs["4.3", L].metrics.h_cmg_error)
    assert within_last_digit(rtac, runs["4.3", R].metrics.h_cmg_error)
    assert within_last_digit(rtac_att, runs["4.3", R].metrics.attitude_error_deg)


def test_readme_paper_values_are_the_scenario_files():
    """The paper's numbers the README prints beside ours (Table 2 in brackets, the Section
    4.2 and 4.3 sentences) are those of scenarios/4.1-4.3.toml."""
    text = " ".join(README.read_text().split())
    names = {"Traditional tracking": T, "Robust tracking, LTAC": L, "Robust tracking, RTAC": R}
    rows = 0
    for line in README.read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells and cells[0] in names and len(cells) == 5:
            rows += 1
            for metric, cell in zip(TERMINAL_METRIC_NAMES, cells[1:], strict=True):
                paper = cell.split("(")[1].rstrip(")")
                value = load_scenario("4.1").paper_value(names[cells[0]], metric)
                assert within_last_digit(paper, value), (cells[0], metric, paper, value)
    assert rows == 3
    sc42, sc43 = load_scenario("4.2"), load_scenario("4.3")
    m = re.search(r"RTAC ends [\d.]+ deg and [\d.]+ Nms off \(paper ([\d.]+) deg, ([\d.]+) Nms\)",
                  text)
    assert m, "README: the Section 4.2 sentence moved; update this test with it"
    assert within_last_digit(m.group(1), sc42.paper_value(R, "attitude_error_deg"))
    assert within_last_digit(m.group(2), sc42.paper_value(R, "h_cmg_error"))
    m = re.search(r"\(paper ([\d.]+), ([\d.]+), ([\d.]+) Nms and ([\d.e-]+) deg\)", text)
    assert m, "README: the Section 4.3 sentence moved; update this test with it"
    for printed, (s, metric) in zip(m.groups(), ((T, "h_cmg_error"), (L, "h_cmg_error"),
                                                 (R, "h_cmg_error"),
                                                 (R, "attitude_error_deg")), strict=True):
        assert within_last_digit(printed, sc43.paper_value(s, metric)), (s, metric, printed)


def test_reliability_step_table_row_at_1s_is_what_runs(runs):
    """docs/reliability.md's step table, its h = 1 s row (the rows of coarser steps are
    dated measurements), against the fresh Section 4.1 runs."""
    doc = (Path(__file__).resolve().parents[1] / "docs" / "reliability.md").read_text()
    m = re.search(r"^\| 1 \| ([\d.e-]+) / ([\d.]+) \| ([\d.]+) \| ([\d.e-]+) / ([\d.]+) \|$", doc,
                  flags=re.M)
    assert m, "docs/reliability.md: the step table moved; update this test with it"
    expect = (runs["4.1", T].metrics.attitude_error_deg, runs["4.1", T].metrics.h_cmg_error,
              runs["4.1", L].metrics.h_cmg_error, runs["4.1", R].metrics.attitude_error_deg,
              runs["4.1", R].metrics.h_cmg_error)
    for printed, value in zip(m.groups(), expect, strict=True):
        assert within_last_digit(printed, value), (printed, value)


_SUPERSCRIPT = "⁰¹²³⁴⁵⁶⁷⁸⁹"


def test_conventions_section43_table_is_what_runs(runs, truth_43):
    """docs/conventions.md, "Section 4.3: the momentum target": the truth-model and the
    co-simulation rows against fresh runs, the paper's row against scenarios/4.3.toml."""
    doc = (Path(__file__).resolve().parents[1] / "docs" / "conventions.md").read_text()

    def row(label: str) -> tuple[str, ...]:
        m = re.search(rf"^\| {re.escape(label)} \| ([\d.]+) \| ([\d.]+) \| ([\d.]+) "
                      r"\(([\d.]+)·10⁻([⁰¹²³⁴⁵⁶⁷⁸⁹]) deg\) \|$", doc, flags=re.M)
        assert m, f"docs/conventions.md: the {label!r} row moved; update this test with it"
        return m.groups()

    def check(printed: tuple[str, ...], metrics: dict) -> None:
        att = f"{printed[3]}e-{_SUPERSCRIPT.index(printed[4])}"
        for p, v in zip((*printed[:3], att), (metrics[T].h_cmg_error, metrics[L].h_cmg_error,
                                               metrics[R].h_cmg_error,
                                               metrics[R].attitude_error_deg), strict=True):
            assert within_last_digit(p, v), (p, v)

    cosim = {s: runs["4.3", s].metrics for s in Strategy}
    check(row("`\\|h_c error\\|` co-simulation, h = 1 s [Nms]"), cosim)
    # traditional tracking: the closed form of the test above, which the truth model meets
    truth = {T: runs["4.3", T].metrics, L: truth_43[L].metrics, R: truth_43[R].metrics}
    check(row("`\\|h_c error\\|` truth model [Nms]"), truth)
    sc = load_scenario("4.3")
    paper = re.search(r"^\| paper \[Nms\] \| ([\d.]+) \| ([\d.]+) \| ([\d.]+) \(([\d.]+)·10⁻"
                      r"([⁰¹²³⁴⁵⁶⁷⁸⁹]) deg\) \|$", doc, flags=re.M)
    assert paper
    values = (sc.paper_value(T, "h_cmg_error"), sc.paper_value(L, "h_cmg_error"),
              sc.paper_value(R, "h_cmg_error"), sc.paper_value(R, "attitude_error_deg"))
    printed = (*paper.groups()[:3],
               f"{paper.group(4)}e-{_SUPERSCRIPT.index(paper.group(5))}")
    for p, v in zip(printed, values, strict=True):
        assert within_last_digit(p, v), (p, v)
