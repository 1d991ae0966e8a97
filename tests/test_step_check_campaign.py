"""The campaign's communication step is checked against the scenario's tracking gains
(Eq. 32 via :mod:`cosim.step_check`), not the paper's: a scenario with a faster tracking
loop refuses a step the paper's gains take, and a slower one takes a step they refuse."""

from __future__ import annotations

from pathlib import Path

import pytest
import tomli_w

from cosim.campaign.cosim_engine import CosimCampaignRunner
from cosim.campaign.engine import CampaignError, CampaignSpec
from cosim.scenario import load_scenario
from cosim.step_check import tracking_step_limits
from zpm_models.mission import paper_mission

PAPER = paper_mission().gains


def _mc_scenario(tmp_path: Path, omega_n: float) -> Path:
    p = tmp_path / f"w{omega_n:g}.toml"
    p.write_text(tomli_w.dumps({
        "name": "gains", "title": "own tracking gains", "strategies": ["rtac"],
        "gains": {"omega_n": omega_n}, "dispersion": {"samples": 1, "h_cmg_error": 100.0}}))
    return p


def test_campaign_step_is_refused_by_the_scenarios_gains_not_the_papers(tmp_path):
    fast, slow = 3.0 * PAPER.omega_n, 0.25 * PAPER.omega_n
    paper_lim = tracking_step_limits(PAPER.omega_n, PAPER.zeta)
    fast_lim = tracking_step_limits(fast, PAPER.zeta)
    step = 0.5 * (fast_lim.stable + paper_lim.stable)  # stable for the paper, not for fast
    assert fast_lim.stable < step < paper_lim.stable
    CampaignSpec.from_scenario("table3", samples=1, engine_options={"step_size": step})
    with pytest.raises(CampaignError, match=rf"step_size: {step:g} s is too coarse.*"
                       rf"omega_n = {fast:g} rad/s"):
        CampaignSpec.from_scenario(_mc_scenario(tmp_path, fast), engine_options={
            "step_size": step})
    # a slower loop takes a step the paper's gains refuse
    coarse = 1.2 * paper_lim.stable
    assert coarse < tracking_step_limits(slow, PAPER.zeta).stable and coarse <= 100.0
    with pytest.raises(CampaignError, match="too coarse"):
        CampaignSpec.from_scenario("table3", samples=1, engine_options={"step_size": coarse})
    spec = CampaignSpec.from_scenario(_mc_scenario(tmp_path, slow),
                                      engine_options={"step_size": coarse})
    assert spec.engine_options["step_size"] == coarse


def test_each_sample_is_checked_against_its_own_case(tmp_path):
    """A runner built with a step the case's gains cannot take refuses the case itself
    (before touching an FMU), whatever campaign handed it over."""
    fast = 3.0 * PAPER.omega_n
    step = 0.5 * (tracking_step_limits(fast, PAPER.zeta).stable
                  + tracking_step_limits(PAPER.omega_n, PAPER.zeta).stable)
    runner = CosimCampaignRunner(step_size=step)  # no scenario known: accepted
    case = load_scenario(_mc_scenario(tmp_path, fast)).sample_case("rtac", 0)[0]
    with pytest.raises(ValueError, match=rf"engine option step_size: .*omega_n = {fast:g}"):
        runner.run(case)
