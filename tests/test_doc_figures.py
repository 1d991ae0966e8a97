"""Figures and facts in README.md and docs/ that the code can recompute cheaply."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _text(name: str) -> str:
    return " ".join((ROOT / name).read_text().split())


def test_paper_cited_by_title_not_by_a_local_folder():
    for name in ("README.md", "docs/conventions.md"):
        head = _text(name)[:600]
        assert "shared/seed" not in head
        assert "Robust Tracking Guidance for Zero Propellant Maneuver" in head
        assert "Zhang, Zhao, Huang" in head


def test_planner_numbers_are_the_shipped_nominal(nominal):
    md = nominal.metadata
    doc = _text("docs/planner.md")
    iters = re.search(r"IPOPT converges in (\d+) iterations", doc)
    assert iters and int(iters.group(1)) == md["solve"]["iterations"]
    assert f"IPOPT {md['solve']['iterations']} iterations" in doc  # the Numbers table
    s = md["summary"]
    peak = re.search(r"\| peak `\|h̃_c\|` \| ([\d ]+) Nms \(([\d.]+) % of h_max\) \|", doc)
    assert peak
    assert abs(float(peak.group(1).replace(" ", "")) - s["peak_h"]) <= 1.0
    assert abs(float(peak.group(2)) - 100 * s["peak_h_over_h_max"]) <= 0.1
    rate = re.search(r"\| max `\|ḣ̃_c\|` / \(0\.8 ḣ_max\) \| ([\d.]+) \|", doc)
    assert rate and abs(float(rate.group(1)) - s["max_hdot_over_plan_limit"]) <= 1e-4
    hf = re.search(r"h_c: ([\d.]+)·10⁻⁴ Nms \(at tf\)", doc)
    assert hf and abs(float(hf.group(1)) * 1e-4 - s["hf_error"]) <= 0.1e-4
    assert s["sigma0_error"] == s["sigmaf_error"] == 0.0  # "σ: 0, ω: 0"
    assert s["omega0_error"] == s["omegaf_error"] == 0.0
    knots = re.search(r"([\d ]+) knots\)", doc)
    assert knots and int(knots.group(1).replace(" ", "")) == len(nominal.grid["t"])
    intervals = re.search(r"(\d+) intervals, ([\d ]+) nodes", doc)
    n_int = md["planner"]["n_mesh_intervals"]
    assert intervals and int(intervals.group(1)) == n_int
    degree = int(md["planner"]["settings"]["degree"])
    assert int(intervals.group(2).replace(" ", "")) == n_int * degree + 1
    size = re.search(r"nominal_v1\.npz` \(([\d.]+) MB", doc)
    f = ROOT / "src" / "zpm_models" / "data" / "nominal_v1.npz"
    assert size and abs(float(size.group(1)) - f.stat().st_size / 1e6) <= 0.05


def test_campaign_runner_registry_is_as_documented():
    from cosim.campaign.runner import RUNNERS, TruthRunner

    doc = _text("docs/campaigns.md")
    m = re.search(r'`"cosim": "([\w.:]+)"` and `"truth": (\w+)`', doc)
    assert m, "docs/campaigns.md: the RUNNERS line moved; update this test with it"
    assert RUNNERS["cosim"] == m.group(1)
    assert RUNNERS["truth"] is TruthRunner and m.group(2) == "TruthRunner"
    assert set(RUNNERS) == {"cosim", "truth"}


@pytest.mark.parametrize(("doc", "command", "option"), [
    ("docs/campaigns.md", "report", "--single-runs"),
])
def test_documented_choices_are_the_parsers(doc, command, option):
    from cosim.cli import build_parser

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    action = next(a for a in sub.choices[command]._actions if option in a.option_strings)
    m = re.search(rf"`zpm {command} [^`]*{option} ([\w|]+)\]", _text(doc))
    assert m, f"{doc}: no '{option} a|b|c' in a zpm {command} synopsis"
    assert m.group(1).split("|") == list(action.choices)


def _option_default(command: str, option: str):
    from cosim.cli import build_parser

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    return next(a for a in sub.choices[command]._actions if option in a.option_strings).default


def test_readme_command_table_figures_are_the_code(nominal):
    """The README's command table: the planner's iterations (the shipped nominal's
    metadata), the planning time bound (the parser's default), the truth model's
    integrator (SolverSettings)."""
    from zpm_models.truth import SolverSettings

    text = _text("README.md")
    plan = re.search(r"CasADi/IPOPT: (\d+) iterations, about [\d.]+ s of CPU[^;]*; "
                     r"`--max-wall-time`, default ([\d.]+) s", text)
    assert plan, "README: the zpm plan row moved; update this test with it"
    assert int(plan.group(1)) == nominal.metadata["solve"]["iterations"]
    assert float(plan.group(2)) == _option_default("plan", "--max-wall-time")
    truth = re.search(r"one ODE, (\w+), rtol ([\de.-]+)\)", text)
    assert truth, "README: the zpm truth row moved; update this test with it"
    assert truth.group(1) == SolverSettings.method
    assert float(truth.group(2)) == SolverSettings.rtol


# ------------------------------------------------------------------ measured timings
BENCH = ROOT / "docs" / "measured" / "bench_calls.json"
_NUM = r"([\d.]+)"


def _range_ok(printed: tuple[str, str], values: list[float]) -> bool:
    from zpm_doc_numbers import within_last_digit

    return within_last_digit(printed[0], min(values)) and within_last_digit(printed[1],
                                                                             max(values))


def test_call_costs_are_quoted_from_the_measured_file():
    """docs/fmus.md, docs/interop.md, docs/conventions.md and docs/planner.md quote the CPU
    times of single calls from docs/measured/bench_calls.json (benchmarks/bench_calls.py),
    with its date."""
    import json

    from zpm_doc_numbers import within_last_digit

    bench = json.loads(BENCH.read_text())
    f, lib = bench["fmus"], bench["library"]
    fmus_md = _text("docs/fmus.md")
    assert f"bench_calls.json` on {bench['date']}" in fmus_md
    for name in ("ZpmPlant", "ZpmEnvironment", "ZpmCmg"):
        row = re.search(rf"\| {name} \| {_NUM} µs[^|]*\| {_NUM} µs \|", fmus_md)
        assert row, f"docs/fmus.md: no cost row for {name}"
        assert within_last_digit(row.group(1), f[name]["doStep_us"]), name
        assert within_last_digit(row.group(2), f[name]["doStep_io_us"]), name
    three = [f[n] for n in ("ZpmPlant", "ZpmEnvironment", "ZpmCmg")]
    for label, unit, key in (("Instantiation", "ms", "instantiate_ms"),
                             ("initialization", "ms", "reset_init_ms"),
                             ("`fmi2GetFMUstate`", "µs", "get_state_us"),
                             ("`fmi2SetFMUstate`", "µs", "set_state_us")):
        m = re.search(rf"{label} {_NUM}-{_NUM} {unit}", fmus_md)
        assert m and _range_ok(m.groups(), [x[key] for x in three]), label

    interop = _text("docs/interop.md")
    m = re.search(rf"Cost per `doStep` \(h = 0\.25 s, one RK4 sub-step\): {_NUM} us, against "
                  rf"{_NUM} us for ZpmCmg \(with `setReal` of the inputs and `getReal` of all "
                  rf"Real outputs: {_NUM} us against {_NUM} us\); ZpmEnvironmentC {_NUM} us "
                  rf"against {_NUM} us for ZpmEnvironment \({_NUM} against {_NUM} us with the "
                  rf"fmpy calls\)\. CPU times measured by `benchmarks/bench_calls\.py[^`]*` on "
                  rf"{bench['date']}", interop)
    assert m, "docs/interop.md: the cost sentence moved; update this test with it"
    expect = [f["ZpmDgcmg"]["doStep_us"], f["ZpmCmg"]["doStep_us"],
              f["ZpmDgcmg"]["doStep_io_us"], f["ZpmCmg"]["doStep_io_us"],
              f["ZpmEnvironmentC"]["doStep_us"], f["ZpmEnvironment"]["doStep_us"],
              f["ZpmEnvironmentC"]["doStep_io_us"], f["ZpmEnvironment"]["doStep_io_us"]]
    for printed, value in zip(m.groups(), expect, strict=True):
        assert within_last_digit(printed, value), (printed, value)

    conv = _text("docs/conventions.md")
    m = re.search(rf"for the forcing; {_NUM} ms, once per process\).*\(a weighted sum, {_NUM} "
                  rf"ms\)\. The controller then pays one cubic evaluation per command \({_NUM} "
                  rf"µs real, {_NUM} µs complex step, against {_NUM} µs for the whole "
                  rf"`command_and_rate`; CPU times measured by `benchmarks/bench_calls\.py[^`]*`"
                  rf" on {bench['date']}", conv)
    assert m, "docs/conventions.md: the target cost sentence moved; update this test with it"
    for printed, key in zip(m.groups(), ("target_basis_ms", "target_offset_ms",
                                         "target_eval_real_us", "target_eval_complex_us",
                                         "command_and_rate_43_us"), strict=True):
        assert within_last_digit(printed, lib[key]), (key, printed, lib[key])

    planner = _text("docs/planner.md")
    for m in re.finditer(r"(?:float arithmetic: |`sample\(\)` \| )([\d.]+) µs of CPU", planner):
        assert within_last_digit(m.group(1), lib["nominal_sample_us"])
    assert len(re.findall(r"([\d.]+) µs of CPU", planner)) == 2


# A timing figure: a duration of a computation (not of a simulated interval).
_TIMING = re.compile(r"\d[\d.,]*\s?(?:µs|us|ms)\b|\d[\d.]*\s?s (?:of )?(?:user )?(?:CPU|wall)"
                     r"|\btook \d|\d[\d.]*\s?min\b|\d[\d.]* s (?:per (?:step|maneuver|sample)"
                     r"|each)|\d\.\d+x\b|[Rr]un times?\b.*\d s\b", re.S)
_DATE = re.compile(r"20\d\d-\d\d-\d\d")
DOCS = ["README.md", *sorted(str(p.relative_to(ROOT)) for p in (ROOT / "docs").glob("*.md"))]


@pytest.mark.parametrize("name", DOCS)
def test_every_timing_figure_names_its_command_and_date(name):
    """Timings cannot be asserted, so each paragraph or table that states one says how it
    was measured and when: a command (`benchmarks/...`, `zpm ...`, a test) and a date, in
    the block itself, in one of the two blocks before it (a table's caption) or in the block
    after it."""
    from zpm_doc_numbers import COMMAND, blocks

    paragraphs = blocks(ROOT / name)
    bad = []
    for k, b in enumerate(paragraphs):
        if not _TIMING.search(b):
            continue
        near = " ".join(paragraphs[max(0, k - 2):k + 2])
        if not (_DATE.search(near) and COMMAND.search(near)):
            bad.append(" ".join(b.split())[:120])
    assert not bad, f"{name}: timing figures without command and date: {bad}"


def test_planner_settings_in_the_doc_are_the_defaults(nominal):
    """docs/planner.md's objective weights, mesh and IPOPT tolerances are PlannerSettings'
    defaults (and the shipped file's), and its h_c(tf) sentence quotes the metadata."""
    from zpm_models.planner import PlannerSettings

    st = PlannerSettings()
    doc = _text("docs/planner.md")
    checks = [(r"`w_p = ([\d.]+)` makes the solution unique", st.peak_integral_weight),
              (r"`\+ w_u ∫ [^`]*`, `w_u = ([\d.]+)`", st.control_weight),
              (r"Radau IIA collocation of degree (\d+)", st.degree),
              (r"uniform ([\d.]+) s intervals over the first and last", st.end_interval),
              (r"over the first and last ([\d.]+) s, where the rate limit", st.end_window),
              (r"\* (\d+) intervals in between", st.n_intervals),
              (r"\(`a = ([\d.]+)`\)", st.end_clustering),
              (r"IPOPT options are fixed \(`tol = ([\de.-]+)`", st.tol)]
    for pattern, value in checks:
        m = re.search(pattern, doc)
        assert m, f"docs/planner.md: {pattern!r} moved; update this test with it"
        assert float(m.group(1)) == value, (pattern, m.group(1), value)
    hf = re.search(r"`h̃_c\(tf\)` lands within ([\d.]+)·10⁻⁴ Nms of Table 1", doc)
    assert hf and abs(float(hf.group(1)) * 1e-4 - nominal.metadata["summary"]["hf_error"]) \
        <= 0.1e-4


def test_step_bounds_in_the_doc_are_the_derived_ones():
    """docs/reliability.md's two communication-step bounds of the tracking loop are what
    cosim.step_check derives from the Section 4 gains."""
    from zpm_doc_numbers import within_last_digit

    from cosim.step_check import POLE_TOLERANCE, _pole_error, tracking_step_limits
    from zpm_models.mission import paper_mission

    g = paper_mission().gains
    lim = tracking_step_limits(g.omega_n, g.zeta)
    doc = _text("docs/reliability.md")
    m = re.search(r"\*\*stable\*\* = ([\d.]+) s for `omega_n = ([\d.]+)`, `zeta = ([\d.]+)` "
                  r"\(`omega_n h = ([\d.]+)`\)", doc)
    assert m, "docs/reliability.md: the stable bound moved; update this test with it"
    assert (float(m.group(2)), float(m.group(3))) == (g.omega_n, g.zeta)
    assert within_last_digit(m.group(1), lim.stable)
    assert within_last_digit(m.group(4), g.omega_n * lim.stable)
    m = re.search(r"\*\*accurate\*\* = ([\d.]+) s: .* within (\d+) % \(`POLE_TOLERANCE`\).* "
                  r"about linearly, ([\d.]+) % at 1 s", doc)
    assert m, "docs/reliability.md: the accurate bound moved; update this test with it"
    assert within_last_digit(m.group(1), lim.accurate)
    assert float(m.group(2)) == 100 * POLE_TOLERANCE
    assert within_last_digit(m.group(3), 100 * _pole_error(1.0, g.omega_n, g.zeta))


def test_campaign_doc_facts_are_the_scenarios_and_the_code():
    """docs/campaigns.md's dispersion table is scenarios/table3-5.toml; its store and engine
    constants are the code's."""
    import tomllib

    from cosim.campaign.engine import MAX_LOST_PER_CALL
    from cosim.campaign.store import LEASE_TTL, SCHEMA_VERSION
    from cosim.scenario import MAX_SAMPLES

    doc = _text("docs/campaigns.md")
    sc = {t: tomllib.loads((ROOT / "scenarios" / f"{t}.toml").read_text())
          for t in ("table3", "table4", "table5")}
    d3, d5 = sc["table3"]["dispersion"], sc["table5"]["dispersion"]
    row3 = re.search(r"\| 3 \| ([\d.]+)° about a random axis \| ([\d.]+) n, random direction \| "
                     r"([\d.]+) Nms, random direction \|", doc)
    assert row3 and [float(x) for x in row3.groups()] == [
        d3["attitude_error_deg"], d3["omega_error_n"], d3["h_cmg_error"]]
    assert sc["table4"]["dispersion"] | {"seed": 3} == d3 | {"seed": 3}  # "same"
    row4 = re.search(r"\| 4 \| same \| same \| same \| Eq\. 33 disturbance, `v_d = \[([\d., ]+)\]` "
                     r"Nm \|", doc)
    assert row4 and [float(x) for x in row4.group(1).split(",")] == \
        sc["table4"]["plant"]["disturbance_v_d_B"] == sc["table5"]["plant"]["disturbance_v_d_B"]
    row5 = re.search(r"\| 5 \| ([\d.]+)° \| ([\d.]+) n \| ([\d.]+) Nms \| Eq\. 33 as in 4; "
                     r"principal moments uniform in (\d+)-(\d+) %", doc)
    assert row5 and [float(x) for x in row5.groups()] == [
        d5["attitude_error_deg"], d5["omega_error_n"], d5["h_cmg_error"],
        100 * d5["principal_moment_scale"][0], 100 * d5["principal_moment_scale"][1]]
    samples = re.search(r"`--samples` and `--seed` override the file's `dispersion\.samples` "
                        r"\((\d+)\)", doc)
    assert samples and all(int(samples.group(1)) == s["dispersion"]["samples"]
                           for s in sc.values())
    assert f"`MAX_LOST_PER_CALL` ({MAX_LOST_PER_CALL})" in doc
    assert f"`LEASE_TTL` ({LEASE_TTL:g} s)" in doc
    assert f"Schema version {SCHEMA_VERSION};" in doc
    m = re.search(r"at most `MAX_SAMPLES` = 10\^(\d+) per strategy", doc)
    assert m and 10 ** int(m.group(1)) == MAX_SAMPLES


def test_mission_doc_facts_are_the_mission_files():
    """docs/missions.md's three-CMG station and docs/conventions.md's orbit radius are what
    the mission files and MissionData give."""
    from zpm_doc_numbers import within_last_digit

    from zpm_models.mission import MissionData, paper_mission

    three = MissionData.load(ROOT / "scenarios" / "missions" / "three_cmg.toml")
    paper = paper_mission()
    doc = _text("docs/missions.md")
    m = re.search(r"h_max = ([\d.]+) Nms, hdot_max = ([\d.]+) x ([\d.]+) = ([\d.]+) Nm", doc)
    assert m, "docs/missions.md: the three-CMG line moved; update this test with it"
    assert float(m.group(1)) == three.cmg.h_max and float(m.group(4)) == three.cmg.hdot_max
    assert float(m.group(3)) == paper.cmg.hdot_max
    assert within_last_digit(m.group(4), float(m.group(2)) * paper.cmg.hdot_max)
    assert within_last_digit(m.group(1), 0.75 * paper.cmg.h_max)
    np.testing.assert_allclose(three.inertia_B, 0.75 * paper.inertia_B, rtol=1e-12)
    conv = _text("docs/conventions.md")
    r = re.search(r"`r = \(μ/n²\)\^\(1/3\)` = ([\d.]+) km", conv)
    assert r and within_last_digit(r.group(1), paper.orbit_radius / 1e3)
    a = paper.aero
    exp = "([⁰¹²³⁴⁵⁶⁷⁸⁹]+)"  # a superscript exponent
    aero = re.search(rf"A = ([\d.]+) m², C_d = ([\d.]+), ρ = ([\d.]+)·10⁻{exp} kg/m³ and "
                     r"`r_cp = \[([−\d., ]+)\]` m", conv)
    assert aero, "docs/conventions.md: the aerodynamic data moved; update this test with it"
    assert (float(aero.group(1)), float(aero.group(2))) == (a.area, a.drag_coefficient)
    sup = str.maketrans("⁰¹²³⁴⁵⁶⁷⁸⁹", "0123456789")
    assert float(aero.group(3)) * 10.0 ** -int(aero.group(4).translate(sup)) == \
        pytest.approx(a.density)
    r_cp = [float(x.replace("−", "-")) for x in aero.group(5).split(",")]
    np.testing.assert_allclose(r_cp, a.r_cp_B, rtol=0, atol=0.005)
    orbit = re.search(rf"inclination ([\d.]+)° \(ISS\), `u0 = 0`, `ω_E = ([\d.]+)·10⁻{exp}` "
                      r"rad/s", conv)
    assert orbit, "docs/conventions.md: the orbit row moved; update this test with it"
    assert within_last_digit(orbit.group(1), np.degrees(a.inclination))
    assert a.arg_latitude0 == 0.0
    assert float(orbit.group(2)) * 10.0 ** -int(orbit.group(3).translate(sup)) == \
        pytest.approx(a.earth_rate, rel=1e-12)


def test_initial_momentum_errors_in_the_orbit_frame_are_the_scenarios():
    """docs/missions.md: the 4500 Nms body-x CMG error of the flyback and of Section 4.1 in
    orbit components (Eq. 13, R(s~(t0))^T dh), to the Nms printed."""
    from cosim.scenario import load_scenario
    from zpm_models.mrp import dcm

    doc = _text("docs/missions.md")
    m = re.search(r"\(Eq\. 13\), `\[([-\d, ]+)\]` Nms: along the orbit normal \(pitch\)\. In "
                  r"Section 4\.1 it is `\[([-\d, ]+)\]`", doc)
    assert m, "docs/missions.md: the orbit-frame error sentence moved; update this test with it"
    for printed, name in zip(m.groups(), ("flyback", "4.1"), strict=True):
        sc = load_scenario(name)
        nom = sc.nominal()
        dH_O = dcm(nom.sample(sc.mission.t0).sigma_BO).T @ sc.case("rtac").h_cmg_error_B
        np.testing.assert_allclose([float(x) for x in printed.split(",")], dH_O, rtol=0,
                                   atol=0.5 + 1e-9)
