"""Figures and facts in README.md and docs/ that the code can recompute cheaply."""

from __future__ import annotations

import re
from pathlib import Path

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
    plan = re.search(r"CasADi/IPOPT: (\d+) iterations, about [\d.]+ s of CPU; "
                     r"`--max-wall-time`, default ([\d.]+) s", text)
    assert plan, "README: the zpm plan row moved; update this test with it"
    assert int(plan.group(1)) == nominal.metadata["solve"]["iterations"]
    assert float(plan.group(2)) == _option_default("plan", "--max-wall-time")
    truth = re.search(r"one ODE, (\w+), rtol ([\de.-]+)\)", text)
    assert truth, "README: the zpm truth row moved; update this test with it"
    assert truth.group(1) == SolverSettings.method
    assert float(truth.group(2)) == SolverSettings.rtol
