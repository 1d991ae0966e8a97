"""Full Monte-Carlo reproductions of Tables 3-5 through the co-simulation (slow: ~4-5 min per
table on 2 cores). Run with ``.venv/bin/python -m pytest -m slow tests/campaign``."""

from __future__ import annotations

import pytest

from cosim.campaign.engine import CampaignSpec, run_campaign
from cosim.campaign.report import campaign_stats, format_mc_table, write_report
from cosim.campaign.store import ResultStore
from cosim.scenario import load_scenario


@pytest.mark.slow
@pytest.mark.parametrize("table", ["table3", "table4", "table5"])
def test_full_campaign_through_the_fmus(tmp_path, table):
    spec = CampaignSpec.from_scenario(table)  # 100 samples x 3 strategies, engine cosim
    assert spec.samples == 100 and spec.engine == "cosim"
    with ResultStore(tmp_path / "r.db") as store:
        s = run_campaign(spec, store, progress=False)
        stats = campaign_stats(store, s.campaign)
        write_report(tmp_path / "report", store)
    print(format_mc_table(stats, load_scenario(table).paper))
    assert s.failed == 0 and all(n == 100 for n in stats.n_ok.values())
    h = {st: stats.average[st]["h_cmg_error"] for st in spec.strategies}
    # What Section 4 shows in every table: the robust guidance removes most of the CMG
    # momentum error that traditional tracking keeps (RTAC / traditional: paper 4e-4, 4e-3,
    # 7e-3; ours 4e-4, 4e-3, 0.18). Table 5 keeps more: the dispersed, known inertia acts as
    # in Section 4.3, which we do not reproduce (docs/conventions.md).
    assert h["rtac"] < h["ltac"] < h["traditional"], h
    assert h["rtac"] < (0.25 if table == "table5" else 0.01) * h["traditional"], h
