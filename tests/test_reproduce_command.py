"""``zpm reproduce``: the commands of the reproduction, in order, and their breakdown.

The campaigns and the report are replaced by recorders here (they are tested on their
own in tests/campaign and tests/test_cli_commands.py); what is checked is what
``reproduce`` adds: which commands it runs with which options, that their exit codes add
up, and the printed breakdown.
"""

from __future__ import annotations

import pytest

from cosim.cli import main


@pytest.fixture
def recorded(monkeypatch):
    calls = []

    def fake(name, code):
        def run(args):
            calls.append((name, vars(args).copy()))
            return code
        return run

    codes = {"mc": 0, "report": 0}
    monkeypatch.setattr("cosim.commands.mc.run", lambda a: fake("mc", codes["mc"])(a))
    monkeypatch.setattr("cosim.commands.report.run",
                        lambda a: fake("report", codes["report"])(a))
    return calls, codes


def test_runs_the_three_tables_then_the_cosim_report_into_one_store(recorded, tmp_path,
                                                                     capsys):
    calls, _ = recorded
    out = tmp_path / "repro"
    assert main(["reproduce", "--workers", "2", "--samples", "3", "--out", str(out)]) == 0
    assert [c[0] for c in calls] == ["mc", "mc", "mc", "report"]
    mc = [c[1] for c in calls[:3]]
    assert [a["scenario"] for a in mc] == ["table3", "table4", "table5"]
    assert {a["db"] for a in mc} == {out / "campaigns.db"}
    assert all(a["workers"] == 2 and a["samples"] == 3 and not a["resume"] for a in mc)
    rep = calls[3][1]
    assert rep["db"] == out / "campaigns.db" and rep["out"] == out / "report"
    assert rep["single_runs"] == "cosim" and rep["processes"] == 2
    text = capsys.readouterr().out
    for part in ("zpm mc table3", "zpm mc table4", "zpm mc table5",
                 "zpm report --single-runs cosim", "total", "whole reproduction",
                 "load average"):
        assert part in text, part


def test_exit_code_counts_the_problems_of_every_part(recorded, tmp_path):
    _, codes = recorded
    codes["mc"], codes["report"] = 2, 1
    assert main(["reproduce", "--out", str(tmp_path / "r")]) == 3 * 2 + 1


def test_bad_workers_is_refused_naming_the_option(recorded, tmp_path, capsys):
    calls, _ = recorded
    assert main(["reproduce", "--workers", "0", "--out", str(tmp_path / "r")]) == 2
    assert "workers" in capsys.readouterr().err and calls == []


@pytest.mark.parametrize("backend", ["python", "c"])
def test_the_backend_goes_to_every_part(recorded, tmp_path, capsys, backend):
    calls, _ = recorded
    argv = ["reproduce", "--out", str(tmp_path / "r")]
    assert main(argv + (["--backend", backend] if backend == "c" else [])) == 0
    assert [c[1]["backend"] for c in calls] == [backend] * 4
    assert f"reproduction ({backend} FMUs)" in capsys.readouterr().out


def test_the_cpu_of_a_maneuver_in_the_workers_comes_from_each_campaigns_summary(
        monkeypatch, tmp_path, capsys):
    from types import SimpleNamespace

    cpu = iter([3.0, 6.0, 9.0])

    def mc(args):
        args.summary = SimpleNamespace(sample_cpu_time=next(cpu), setup_cpu_time=1.0, ok=6)
        return 0

    monkeypatch.setattr("cosim.commands.mc.run", mc)
    monkeypatch.setattr("cosim.commands.report.run", lambda a: 0)
    assert main(["reproduce", "--out", str(tmp_path / "r")]) == 0
    lines = {ln.split("  ")[0]: ln.split() for ln in capsys.readouterr().out.splitlines()}
    assert [lines[f"zpm mc {t}"][-1] for t in ("table3", "table4", "table5")] == \
        ["0.50", "1.00", "1.50"]
    # a part's CPU holds its workers' (maneuvers and setups): the shared cluster's workers
    # are no finished children of this process until the last campaign ends
    for t, worker in (("table3", 4.0), ("table4", 7.0), ("table5", 10.0)):
        assert worker <= float(lines[f"zpm mc {t}"][4]) < worker + 0.5
    assert lines["zpm report --single-runs cosim"][-1] == "-"


@pytest.mark.slow
def test_a_small_real_reproduction_ends_without_an_error_on_stderr(tmp_path):
    """``zpm reproduce`` once ended a good run with a worker's ``Failed to communicate with
    scheduler during heartbeat`` traceback (its heartbeat still running while the shared
    cluster closed). The whole command, for real on one sample per strategy: exit 0, and
    nothing on stderr but the campaigns' summaries and the report's line (~40 s idle)."""
    import subprocess
    import sys

    out = tmp_path / "repro"
    done = subprocess.run([sys.executable, "-m", "cosim.cli", "reproduce", "--samples", "1",
                           "--workers", "2", "--out", str(out)],
                          capture_output=True, text=True, timeout=900, check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    for bad in ("Traceback", "heartbeat", "ERROR", "WARNING"):
        assert bad not in done.stderr, done.stderr[-3000:]
    assert done.stderr.count("campaign table") == 3 and (out / "report" / "report.md").is_file()
