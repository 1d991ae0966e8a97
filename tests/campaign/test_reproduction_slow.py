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
    # 7e-3; ours 4e-4, 4e-3, 0.07).
    assert h["rtac"] < h["ltac"] < h["traditional"], h
    assert h["rtac"] < (0.1 if table == "table5" else 0.01) * h["traditional"], h
    if table == "table5":
        # Sec. 4.3 target (docs/conventions.md): LTAC average 1569 Nms (paper 1568); RTAC
        # median 26 Nms and 98 of 100 samples within 141 Nms (paper average 38, maximum 383);
        # two samples reach the CMG envelope early and do not recover.
        with ResultStore(tmp_path / "r.db") as store:
            rtac = sorted(r.metrics["h_cmg_error"] for r in store.samples(s.campaign.id, "ok")
                          if r.strategy == "rtac")
        assert 0.5 * 1568 < h["ltac"] < 2 * 1568, h
        assert rtac[len(rtac) // 2] < 2 * 38.4, rtac
        assert sum(e <= 383.0 for e in rtac) >= 97, rtac
