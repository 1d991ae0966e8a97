"""Figures of docs/conventions.md that the code recomputes cheaply or that are inputs of
their one source (the shipped nominal, PlannerSettings, benchmarks/table5_nominals.py); the
measured Table 5 tables beside them are tests/doc_tables.py's (``table5_envelope_*``)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from zpm_doc_numbers import doc_find, doc_text, within_last_digit

ROOT = Path(__file__).resolve().parents[1]
DOC = "docs/conventions.md"


def _text() -> str:
    return doc_text(DOC)


def _find(pattern: str) -> tuple[str, ...]:
    return doc_find(DOC, pattern)


def _ints(listed: str) -> set[int]:
    """"0-19, 32, 43" -> {0, ..., 19, 32, 43}."""
    out: set[int] = set()
    for part in listed.split(","):
        a, _, b = part.strip().partition("-")
        out |= set(range(int(a), int(b or a) + 1))
    return out


@pytest.fixture(scope="module")
def table5_nominals():
    spec = importlib.util.spec_from_file_location(
        "table5_nominals", ROOT / "benchmarks" / "table5_nominals.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def table5_steps() -> np.ndarray:
    """RTAC's first adjustment delta_sigma(t0) [deg] of Table 5's 100 draws (Eq. 18)."""
    from test_envelope_recovery import _initial_step_deg

    return _initial_step_deg("table5")


def test_planner_penalty_in_the_readings_table_is_the_default():
    """The "Sec. 4, nominal" row: the control-rate penalty w_u of PlannerSettings (the
    shipped nominal's)."""
    from zpm_models.planner import PlannerSettings

    (w_u,) = _find(r"a small control-rate penalty \(`w_u` = ([\d.]+)\)")
    assert float(w_u) == PlannerSettings().control_weight


def test_margin_of_the_shipped_nominal(nominal):
    """"its 8190 Nms are the largest margin": h_max minus the shipped nominal's peak |h~_c|
    (its metadata, which tests/test_doc_figures.py checks against docs/planner.md)."""
    (margin,) = _find(r"\(`min_peak`, docs/planner\.md\): its ([\d ]+) Nms are the largest "
                      r"margin")
    peak = nominal.metadata["summary"]["peak_h"]
    assert within_last_digit(margin.replace(" ", ""), nominal.mission.cmg.h_max - peak)


def test_other_nominals_settings_are_the_scripts(table5_nominals):
    """"Other nominals": the caps and the control weight of the variants, the draws flown
    and the loss threshold are benchmarks/table5_nominals.py's and PlannerSettings'."""
    from zpm_models.planner import PlannerSettings

    v = table5_nominals.VARIANTS
    (cap65,) = _find(r"`integral_cap65` \(the same with `\|h_c\| ≤ ([\d.]+) h_max`\)")
    assert float(cap65) == v["integral_cap65"]["h_limit_factor"]
    assert v["integral_cap65"]["objective"] == v["integral"]["objective"] == "integral"
    (cap60,) = _find(r"`effort_cap60` \(min control effort `[^`]*` with `\|h_c\| ≤ ([\d.]+) "
                     r"h_max`")
    assert float(cap60) == v["effort_cap60"]["h_limit_factor"]
    w1, w0 = _find(r"`min_peak_wu1` \(the shipped objective with the control weight ([\d.]+) "
                   r"instead of ([\d.]+)\)")
    assert float(w1) == v["min_peak_wu1"]["control_weight"]
    assert float(w0) == PlannerSettings().control_weight
    (draws,) = _find(r"RTAC on the Table 5 draws ([\d, -]+) and every other first-100 draw")
    assert _ints(draws) == set(table5_nominals.TABLE5_SAMPLES)
    (lost,) = _find(r"lost = more than ([\d.]+) deg off")
    assert float(lost) == table5_nominals.LOST_DEG


def test_other_nominals_extra_draws_are_the_large_first_steps(table5_nominals, table5_steps):
    """"every other first-100 draw whose first step is >= 20 deg (33, 41, ...)": the
    draws of Table 5 beyond the script's TABLE5_SAMPLES whose first RTAC adjustment
    (Eq. 18) is at least that large."""
    bound, listed = _find(r"every other first-100 draw whose first step is ≥ (\d+) deg "
                          r"\(([\d, ]+)\)")
    large = {i for i, d in enumerate(table5_steps) if d >= float(bound)}
    assert _ints(listed) == large - set(table5_nominals.TABLE5_SAMPLES)


def _inertia_part_dH0(draw: str = "independent") -> np.ndarray:
    """|delta_H^o(t0)| [Nms] of the nominal initial state under each Table 5 draw's
    inertia, known to the controller (the target of Section 4.3): the inertia part of the
    initial momentum error."""
    import dataclasses

    from cosim.scenario import load_scenario
    from zpm_models.guidance import GuidanceController

    sc = load_scenario("table5")
    sc = dataclasses.replace(sc, dispersion=dataclasses.replace(
        sc.dispersion, principal_moment_draw=draw))
    nom, m = sc.nominal(), sc.mission
    s0 = nom.sample(m.t0)
    out = []
    for i in range(sc.dispersion.samples):
        case, _ = sc.sample_case("rtac", i)
        g = GuidanceController.from_mission(m, nom, "rtac", J_ctrl=case.J_ctrl)
        out.append(g.command(m.t0, s0.sigma_BO, s0.omega_BI_B, s0.h_cmg_B).delta_H_O)
    return np.linalg.norm(out, axis=1)


def test_table5_first_step_figures(table5_steps):
    """"Table 5: two RTAC samples": the integrator's rtol, the inertia part of
    |delta_H^o(t0)| (average, maximum; 1.10 J of Section 4.3) and the first RTAC step
    delta_sigma(t0) (Eq. 18) of draws 43 (the largest), 50 and the median."""
    from cosim.scenario import load_scenario
    from zpm_models.guidance import GuidanceController
    from zpm_models.truth import SolverSettings

    (rtol,) = _find(r"two RTAC samples \(investigated again [\d-]+, truth model, rtol "
                    r"([\de.-]+);")
    assert float(rtol) == SolverSettings.rtol
    avg, mx, j110, step, step50, median = _find(
        r"The inertia part of `\|δH\^o\(t_0\)\|` \(([\d.]+) Nms average over the 100 draws, "
        r"maximum ([\d.]+), against ([\d.]+) for 1\.10 J\) makes the first adjustment "
        r"`[^`]*` a step of up to ([\d.]+) deg \(sample 43; 50: ([\d.]+) deg; median ([\d.]+);")
    dH = _inertia_part_dH0()
    assert within_last_digit(avg, dH.mean()) and within_last_digit(mx, dH.max())
    sc = load_scenario("4.3")
    nom, m = sc.nominal(), sc.mission
    s0 = nom.sample(m.t0)
    g = GuidanceController.from_mission(m, nom, "rtac", J_ctrl=sc.case("rtac").J_ctrl)
    np.testing.assert_allclose(sc.case("rtac").J_ctrl, 1.10 * m.inertia_B, rtol=1e-12)
    assert within_last_digit(j110, np.linalg.norm(
        g.command(m.t0, s0.sigma_BO, s0.omega_BI_B, s0.h_cmg_B).delta_H_O))
    steps = table5_steps
    assert int(np.argmax(steps)) == 43 and within_last_digit(step, steps.max())
    assert within_last_digit(step50, steps[50])
    assert within_last_digit(median, float(np.median(steps)))


def test_inertia_part_of_the_dispersion_readings(monkeypatch):
    """"Table 5: which dispersion": the inertia part of |delta_H^o(t0)| of the independent
    and the common draw, and of the diagonal reading (built in tests/doc_tables.py from
    the independent draw's factors, no option of the code)."""
    from doc_tables import diagonal_case

    from cosim.scenario import Scenario

    ind_avg, ind_max, com_avg, com_max, dia_avg, dia_max = _find(
        r"100 draws\): independent ([\d.]+) avg / ([\d.]+) max, common ([\d.]+) / ([\d.]+) "
        r"Nms, diagonal \(a\) ([\d.]+) / ([\d.]+) Nms")
    for (avg, mx), draw in (((ind_avg, ind_max), "independent"), ((com_avg, com_max), "common")):
        dH = _inertia_part_dH0(draw)
        assert within_last_digit(avg, dH.mean()) and within_last_digit(mx, dH.max()), draw
    independent = Scenario.sample_case
    monkeypatch.setattr(Scenario, "sample_case", lambda self, strategy, index: (
        diagonal_case(*independent(self, strategy, index)), {}))
    dH = _inertia_part_dH0("independent")
    assert within_last_digit(dia_avg, dH.mean()) and within_last_digit(dia_max, dH.max())


def test_coupling_matrix_norm():
    """"`R` of Eq. 18 (`k_r1 = k_r2 = 1.6`, `‖R‖` = 1.89": the mission's gains and the
    spectral norm of coupling_matrix."""
    from zpm_models.guidance import Strategy, coupling_matrix
    from zpm_models.mission import paper_mission

    k, norm = _find(r"`R` of Eq\. 18 \(`k_r1 = k_r2 = ([\d.]+)`, `‖R‖` = ([\d.]+), checked")
    g = paper_mission().gains
    assert float(k) == g.k_r1 == g.k_r2
    R = coupling_matrix(Strategy.RTAC, g.k_r1, g.k_r2)
    assert within_last_digit(norm, np.linalg.norm(R, 2))


def test_other_nominals_paper_row_is_the_scenarios():
    """The "paper" row of the Other nominals table: the paper's values of
    scenarios/table5.toml and 4.1-4.3.toml, to the digits printed."""
    from cosim.scenario import load_scenario
    from zpm_models.guidance import Strategy

    row = _find(r"\| paper \| \| \| \| 0 of 100 \| ([\d.]+) \(all 100\) \| ([\d.]+) / ([\d.]+) / "
                r"([\d.]+) \| ([\d.]+) \| ([\d.]+) / ([\d.]+) / ([\d.]+) \|")
    t5, s41, s42, s43 = (load_scenario(n) for n in ("table5", "4.1", "4.2", "4.3"))
    want = [t5.paper_value(Strategy.RTAC, "h_cmg_error", "average"),
            *(s41.paper_value(s, "h_cmg_error") for s in Strategy),
            s42.paper_value(Strategy.RTAC, "h_cmg_error"),
            *(s43.paper_value(s, "h_cmg_error") for s in Strategy)]
    for printed, value in zip(row, want, strict=True):
        assert within_last_digit(printed, value), (printed, value)


def _how_rare() -> tuple[list[tuple[float, float]], np.ndarray]:
    """The "How rare" table (tests/doc_tables.py table5_rarity): its bands [lo, hi) of
    delta_sigma(t0) [deg] and its columns (draws of 1000, simulated, lost) as an (8, 3)
    array."""
    from doc_tables import TABLES

    text = (ROOT / DOC).read_text()
    start = text.index(TABLES["table5_rarity"].header)
    bands, cols = [], []
    for line in text[start:].splitlines()[2:]:
        cells = [c.strip() for c in line.strip()[1:-1].split("|")]
        if len(cells) != 5:
            break
        band = cells[0]
        lo, hi = ((float(band[1:]), np.inf) if band.startswith("≥") else
                  (-np.inf, float(band[1:])) if band.startswith("<") else
                  tuple(float(x) for x in band.split("-")))
        bands.append((lo, hi))
        cols.append([int(c) for c in cells[1:4]])
    assert len(bands) == 8, "the How rare table changed: update this test"
    return bands, np.array(cols)


def _band_loss_fraction(steps: np.ndarray) -> np.ndarray:
    """Each draw's loss probability: the loss fraction of its band of the How rare table."""
    bands, cols = _how_rare()
    frac = cols[:, 2] / cols[:, 1]
    out = np.full(steps.shape, np.nan)
    for (lo, hi), f in zip(bands, frac, strict=True):
        out[(steps >= lo) & (steps < hi)] = f
    assert not np.isnan(out).any(), "the bands leave a gap"
    return out


def test_how_rare_loss_rate_is_the_tables_weighted_fractions(table5_steps):
    """"gives p ≈ 0.017 per draw, 1.7 losses per 100 (seed 5: 1.9 expected": the table's
    loss fractions weighted by each band's share of the 1000 draws, and summed over the
    first RTAC steps of Table 5's own 100 draws (Eq. 18)."""
    p, per100, expected = _find(r"gives p ≈ ([\d.]+) per draw, ([\d.]+) losses per 100 "
                                r"\(seed 5: ([\d.]+) expected")
    _, cols = _how_rare()
    assert cols[:, 0].sum() == 1000 and (cols[:, 2] <= cols[:, 1]).all()
    assert (cols[:, 1] <= cols[:, 0]).all()
    rate = float((cols[:, 0] * cols[:, 2] / cols[:, 1]).sum() / 1000)
    assert within_last_digit(p, rate) and within_last_digit(per100, 100 * rate)
    assert within_last_digit(expected, _band_loss_fraction(table5_steps).sum())
    fewest, most = _find(r"the band fractions rest on (\d+)-(\d+) runs each")
    assert (int(fewest), int(most)) == (cols[:, 1].min(), cols[:, 1].max())


def test_how_rare_tables_3_and_4_largest_first_steps():
    """"Tables 3 and 4 (no inertia dispersion) have no draw beyond 28.4 and 29.8 deg": the
    largest first RTAC step (Eq. 18) of their 100 draws."""
    from test_envelope_recovery import _initial_step_deg

    t3, t4 = _find(r"Tables 3 and 4 \(no inertia dispersion\) have no draw beyond ([\d.]+) and "
                   r"([\d.]+) deg")
    for printed, table in ((t3, "table3"), (t4, "table4")):
        steps = _initial_step_deg(table)
        assert within_last_digit(printed, steps.max()), table


def test_how_rare_selection_and_nearest_loss():
    """"172 of them: every draw with δσ(t_0) ≥ 20 deg and those of the rides table above
    (draws up to 29, and every first-100 draw of 12 deg or more); lost means more than 1000
    Nms ... the nearest to the line, 832, ends 1087 Nms and 3.4 deg off": the selection and
    the criterion of tests/doc_tables.py table5_rarity, its simulated column's sum, and the
    RTAC loss of docs/measured/table5_traditional.json closest to the criterion."""
    import doc_tables as t

    n, step, first, ride, lost_nms, draw, h, att = _find(
        r"Truth runs of seed 5's draws 0-999 \(the first 100 are Table 5's\), (\d+) of them: "
        r"every draw with `δσ\(t_0\)` ≥ ([\d.]+) deg and those of the rides table above "
        r"\(draws up to (\d+), and every first-100 draw of ([\d.]+) deg or more\); lost means "
        r"more than (\d+) Nms at t_f .*?the nearest to the line, (\d+), ends (\d+) Nms and "
        r"([\d.]+) deg off")
    _, cols = _how_rare()
    assert int(n) == cols[:, 1].sum()
    assert (float(step), int(first), float(ride), float(lost_nms)) == (
        t._RARITY_STEP_DEG, t._RIDE_FIRST - 1, t._RIDE_STEP_DEG, t._LOST_NMS)
    lost = [r for r in t.load("table5_traditional")["rows"] if r[2][0] > t._LOST_NMS]
    assert len(lost) == cols[:, 2].sum() == t._RTAC_LOST
    nearest = min(lost, key=lambda r: r[2][0])
    assert int(draw) == nearest[0][0]
    assert within_last_digit(h, nearest[2][0]) and within_last_digit(att, nearest[2][1])


def _traditional_rows() -> tuple[list[list[list[float]]], list[list[list[float]]], float]:
    """docs/measured/table5_traditional.json: (rows of the RTAC losses, rows of the RTAC
    recoveries, h_max [Nms])."""
    from doc_tables import _LOST_NMS, _table5_h_max, load

    rows = load("table5_traditional")["rows"]
    return ([r for r in rows if r[2][0] > _LOST_NMS], [r for r in rows if r[2][0] <= _LOST_NMS],
            _table5_h_max())


def _draws(rows: list[list[list[float]]]) -> set[int]:
    return {int(r[0][0]) for r in rows}


def _spaced(printed: str) -> str:
    """"17 823" -> "17823"."""
    return printed.replace(" ", "")


def test_traditional_tracking_on_the_rtac_losses():
    """"The step, not the draw, saturates": the counts, draws and ranges its prose quotes
    from docs/measured/table5_traditional.json (traditional tracking on the draws RTAC loses
    and on its six recoveries with the largest first steps). Lost attitude: an end attitude
    error above the stated bound; near h_max: an end |h_c error| above h_max / 2."""
    lost, kept, h_max = _traditional_rows()
    (n, n_keep, bound, n_usual, lo, hi, near, near_h, n_lose, losers, att_lo, att_hi,
     t_lo, t_hi) = _find(
        r"On the (\d+) draws RTAC loses it keeps the attitude in (\d+) \(end attitude error "
        r"below (\d+) deg\): (\d+) end ([\d ]+)-([\d ]+) Nms off .*? and one near `h_max` "
        r"\((\d+): ([\d ]+) Nms\); it loses (\d+) \(([\d, ]+): (\d+)-(\d+) deg\), which reach "
        r"`h_max` only at t = (\d+)-(\d+) s")
    trad_lost = [r for r in lost if r[3][1] > float(bound)]
    trad_kept = [r for r in lost if r[3][1] <= float(bound)]
    usual = [r for r in trad_kept if r[3][0] < h_max / 2]
    high = [r for r in trad_kept if r[3][0] >= h_max / 2]
    assert (int(n), int(n_keep), int(n_usual), int(n_lose)) == (
        len(lost), len(trad_kept), len(usual), len(trad_lost))
    assert within_last_digit(_spaced(lo), min(r[3][0] for r in usual))
    assert within_last_digit(_spaced(hi), max(r[3][0] for r in usual))
    assert len(high) == 1 and int(near) == high[0][0][0]
    assert within_last_digit(_spaced(near_h), high[0][3][0])
    assert _ints(losers) == _draws(trad_lost)
    assert within_last_digit(att_lo, min(r[3][1] for r in trad_lost))
    assert within_last_digit(att_hi, max(r[3][1] for r in trad_lost))
    touch = [r[4] for r in trad_lost]
    assert all(touch)  # each reaches h_max
    assert within_last_digit(t_lo, min(e[0] for e in touch))
    assert within_last_digit(t_hi, max(e[0] for e in touch))
    s_lo, s_hi = _find(r"`h_max` only at t = \d+-\d+ s and stay on it for (\d+)-(\d+) % of the "
                       r"10 s samples")
    assert within_last_digit(s_lo, min(e[1] for e in touch))
    assert within_last_digit(s_hi, max(e[1] for e in touch))
    # the usual ones that touch the envelope: early, and briefly
    n_early, of, e_lo, e_hi, share = _find(
        r"(\d+) of the (\d+) usual ones touch `h_max` early too \(t = (\d+)-(\d+) s\) and "
        r"stay on it for at most ([\d.]+) % of the 10 s samples")
    early = [r[4] for r in usual if r[4]]
    assert (int(n_early), int(of)) == (len(early), len(usual))
    assert within_last_digit(e_lo, min(e[0] for e in early))
    assert within_last_digit(e_hi, max(e[0] for e in early))
    assert within_last_digit(share, max(e[1] for e in early))
    n_rec, rec, rec_h = _find(r"On the (\d+) RTAC recoveries with the largest first steps it "
                              r"loses none \((\d+) ends near `h_max`: ([\d ]+) Nms\)")
    assert int(n_rec) == len(kept) and all(r[3][1] <= float(bound) for r in kept)
    rec_high = [r for r in kept if r[3][0] >= h_max / 2]
    assert len(rec_high) == 1 and int(rec) == rec_high[0][0][0]
    assert within_last_digit(_spaced(rec_h), rec_high[0][3][0])


def test_every_traditional_loss_is_an_rtac_loss():
    """"every draw our traditional tracking loses (5 of the 23 we flew it on ...) our RTAC
    loses too": in docs/measured/table5_traditional.json, with the bound of "The step, not
    the draw, saturates"."""
    lost, kept, _ = _traditional_rows()
    (bound,) = _find(r"end attitude error below (\d+) deg")
    n, flown = _find(r"every draw our traditional tracking loses \((\d+) of the (\d+) we flew "
                     r"it on")
    trad_lost = [r for r in lost + kept if r[3][1] > float(bound)]
    assert (int(n), int(flown)) == (len(trad_lost), len(lost + kept))
    assert _draws(trad_lost) <= _draws(lost)


def _table5_steps(seed: int, samples: int) -> np.ndarray:
    """The first RTAC steps delta_sigma(t0) [deg] (Eq. 18) of Table 5's draws 0 to
    ``samples - 1`` of another dispersion seed."""
    import dataclasses

    import test_envelope_recovery as rec

    from cosim.scenario import load_scenario

    sc = load_scenario("table5")
    sc = dataclasses.replace(sc, dispersion=dataclasses.replace(sc.dispersion, seed=seed,
                                                                samples=samples))
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(rec, "load_scenario", lambda name: sc)
        return rec._initial_step_deg("table5")


@pytest.mark.slow
def test_how_rare_draws_of_1000_are_the_first_steps():
    """The "draws of 1000" column: the first RTAC steps of seed 5's draws 0-999 counted in
    each band (about 8 s under load; the slow re-measurement of tests/doc_tables.py
    table5_rarity checks it too, with the truth runs of the simulated and lost columns)."""
    from cosim.scenario import load_scenario

    steps = _table5_steps(load_scenario("table5").dispersion.seed, 1000)
    bands, cols = _how_rare()
    counts = [int(((steps >= lo) & (steps < hi)).sum()) for lo, hi in bands]
    assert counts == cols[:, 0].tolist()


@pytest.mark.slow
def test_how_rare_other_seeds():
    """"Applied draw by draw to 60 other seeds (6-65 ...), a campaign loses 1.9 samples on
    average and none with probability 0.15": the band loss fractions on each seed's 100
    first steps, summed (expected losses) and as the product of the keeps, averaged over the
    seeds (about 60 s under load)."""
    n, first, last, losses, none = _find(
        r"Applied draw by draw to (\d+) other seeds \((\d+)-(\d+), 100 draws each, "
        r"`δσ\(t_0\)` only\), a campaign loses ([\d.]+) samples on average and none with "
        r"probability ([\d.]+) ")
    assert int(n) == int(last) - int(first) + 1 and not int(first) <= 5 <= int(last)
    f = [_band_loss_fraction(_table5_steps(seed, 100))
         for seed in range(int(first), int(last) + 1)]
    assert within_last_digit(losses, float(np.mean([x.sum() for x in f])))
    assert within_last_digit(none, float(np.mean([np.prod(1.0 - x) for x in f])))


def test_previous_target_figures():
    """"Why the previous target failed": the target before commit bd65fc7,
    ``H~^o + R(s~)^T (J_ctrl - J) w~``, against today's (``H~^o + D``, Eq. 8 with J_ctrl
    backward from t_f) under Section 4.3's inertia. Along s~ the station's momentum obeys
    Eq. 8 as today's target does, and Eq. 8's transport is a rotation, so a start on the
    old target at t ends |R(s~)^T dJ w~ - D|(t) off at t_f: from t0 (the |delta_H^o(t0)| of
    today's target) and from the final arc. (The LTAC / RTAC ends of the old code are
    measured in its tree, by the commands the doc names.)"""
    from cosim.scenario import load_scenario
    from zpm_models.guidance import GuidanceController
    from zpm_models.mrp import dcm

    scale, t0_gap, t_arc, arc_gap = _find(
        r"under ([\d.]+) J a start on it at t_0 ends ([\d.]+) Nms off .*? and a start at "
        r"t = ([\d.]+) s, ([\d.]+) Nms")
    sc = load_scenario("4.3")
    m, nom, case = sc.mission, sc.nominal(), sc.case("rtac")
    assert float(scale) == sc.inertia_scale and sc.controller_knows_inertia
    D = GuidanceController.from_mission(m, nom, "rtac", J_ctrl=case.J_ctrl).target_offset

    def gap(t: float) -> float:
        s = nom.sample(t)
        return float(np.linalg.norm(
            dcm(s.sigma_BO).T @ ((case.J_ctrl - m.inertia_B) @ s.omega_BI_B) - D(t)))

    assert gap(m.tf) < 1e-6  # the old target's terminal value was right
    assert within_last_digit(t0_gap, gap(m.t0))
    assert within_last_digit(arc_gap, gap(float(t_arc)))


def test_table5_traditional_lost_samples_are_the_example_reports():
    """"Table 5: which dispersion": the example report's traditional samples of Table 5
    that end more than 1 deg off are draws 43 (lost, at the printed angle) and 84 (just
    over), from samples.csv."""
    from test_doc_report_figures import samples

    lost, at, second, second_at = _find(
        r"The traditional row loses draw (\d+) at ([\d.]+) deg, as the paper loses one; a "
        r"second draw, (\d+), ends ([\d.]+) deg off")
    s = samples()[("table5", "traditional")]
    over = s["attitude_error_deg"] > 1.0
    assert s["index"][over].tolist() == sorted([int(lost), int(second)])
    by_index = dict(zip(s["index"].tolist(), s["attitude_error_deg"].tolist(), strict=True))
    assert within_last_digit(at, by_index[int(lost)])
    assert within_last_digit(second_at, by_index[int(second)])


def test_dispersion_readings_draws_are_the_tables():
    """"Table 5: which dispersion" names the draws its table flies (and the runs it
    counts): tests/doc_tables.py's ``_READING_DRAWS`` and ``_READINGS``, three strategies."""
    from doc_tables import _READING_DRAWS, _READINGS, STRATEGIES

    listed, lost_a, lost_b, runs = _find(
        r"of a sample\): draws ([\d\-, ]+) and the two RTAC loses (\d+) and (\d+), each with "
        r"the three strategies .*?table5_dispersion_readings` \((\d+) truth runs")
    assert _ints(listed) | {int(lost_a), int(lost_b)} == set(_READING_DRAWS)
    assert int(runs) == len(_READING_DRAWS) * len(_READINGS) * len(STRATEGIES)
