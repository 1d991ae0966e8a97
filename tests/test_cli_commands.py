"""Every ``zpm`` command run once, in-process, and what it writes checked.

Kept fast: the FMUs come from the session's build (``ensure_fmus`` is pointed at it),
``truth`` runs a 300 s scenario file, ``report`` co-simulates at a 10 s step.
"""

from __future__ import annotations

import csv
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cosim.cli import main
from cosim.scenario import load_scenario
from zpm_models.mission import MissionData, paper_mission

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
SHORT = (SCENARIOS / "4.1.toml").read_text() + "\n[mission]\ntf = 300.0  # first 300 s\n"


@pytest.fixture
def fmus_here(built_fmus, monkeypatch):
    """``ensure_fmus`` returns the session's freshly built FMUs (no build into the repo)."""
    fmu_dir = built_fmus["zpm_plant"].parent
    monkeypatch.setattr("cosim.run.ensure_fmus", lambda *a, **k: fmu_dir)
    return fmu_dir


def test_mission_prints_and_round_trips(tmp_path, capsys):
    path = tmp_path / "m.toml"
    assert main(["mission", "--write", str(path)]) == 0
    first = capsys.readouterr().out
    assert MissionData.load(path).fingerprint() == paper_mission().fingerprint()
    assert f"h_max = {paper_mission().cmg.h_max:g} Nms" in first
    assert main(["mission", "--file", str(path)]) == 0
    assert capsys.readouterr().out.splitlines()[1:] == first.splitlines()[2:]


def test_truth_on_a_scenario_file(tmp_path, capsys, nominal):
    sc_file = tmp_path / "short.toml"
    sc_file.write_text(SHORT)
    out = tmp_path / "truth.json"
    assert main(["truth", str(sc_file), "--strategy", "traditional", "--out", str(out)]) == 0
    table = capsys.readouterr().out
    assert "Traditional tracking" in table and "RTAC" not in table
    data = json.loads(out.read_text())
    assert list(data) == ["traditional"]
    # traditional tracking keeps the initial 4500 Nms error (Eq. 12), even after 300 s
    assert data["traditional"]["h_cmg_error"] == pytest.approx(4500.0, abs=1.0)
    assert data["traditional"]["attitude_error_deg"] < 1e-3
    assert not list(tmp_path.glob("*.tmp"))


def test_run_with_plot_and_step(tmp_path, fmus_here, capsys):
    out = tmp_path / "r"
    rc = main(["run", "4.1", "--strategy", "rtac", "--step", "2", "--record-every", "20",
               "--plot", "--out", str(out)])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "h = 2 s" in printed and "(0.6874)" in printed  # ours beside the paper's
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["step_size"] == 2.0 and list(metrics["metrics"]) == ["rtac"]
    # the 2 s step still eliminates most of the 4500 Nms (Table 2: 0.69 Nms at the paper's)
    assert metrics["metrics"]["rtac"]["h_cmg_error"] < 5.0
    with open(out / "rtac.csv") as f:
        rows = list(csv.DictReader(f))
    t = np.array([float(r["time"]) for r in rows])
    np.testing.assert_array_equal(t, np.arange(0.0, 6000.1, 20.0))
    assert "cmg.h_cmg_B[1]" in rows[0] and "guidance.delta_H_O[3]" in rows[0]
    h_end = np.array([float(rows[-1][f"cmg.h_cmg_B[{i}]"]) for i in (1, 2, 3)])
    nominal_end = np.array([float(rows[-1][f"guidance.h_cmg_nominal_B[{i}]"])
                            for i in (1, 2, 3)])
    assert np.linalg.norm(h_end - nominal_end) == pytest.approx(
        metrics["metrics"]["rtac"]["h_cmg_error"], rel=1e-9)
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert pngs == ["fig2_sigma1.png", "fig3_sigma2.png", "fig4_sigma3.png",
                    "fig5_h_norm.png", "fig6_dH_norm.png"]
    assert all((out / p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)


def test_run_rejects_a_bad_step(tmp_path, fmus_here, capsys):
    # the argument parser refuses it, naming the option; main returns its exit code
    assert main(["run", "4.1", "--step", "-1", "--out", str(tmp_path)]) == 2
    assert "--step" in capsys.readouterr().err
    assert not (tmp_path / "4.1").exists()


def test_export_ssp(tmp_path, fmus_here, capsys):
    from cosim.ssp import from_xml

    out = tmp_path / "x.ssp"
    assert main(["export-ssp", "4.2", "--strategy", "ltac", "--step", "0.5",
                 "--out", str(out)]) == 0
    assert str(out) in capsys.readouterr().out
    with zipfile.ZipFile(out) as z:
        names = set(z.namelist())
        system = from_xml(z.read("SystemStructure.ssd"))
    assert {f"resources/{i}.fmu" for i in ("ZpmPlant", "ZpmEnvironment", "ZpmCmg",
                                           "ZpmGuidance")} <= names
    assert system.step_size == 0.5
    env = system.component("environment").parameters
    assert [env[f"v_d_B[{i}]"] for i in (1, 2, 3)] == [4.0, 4.0, 4.0]  # Sec. 4.2, Eq. 33
    assert system.component("guidance").parameters["strategy"] == 1  # LTAC


def test_build_one_fmu_and_list(tmp_path, capsys):
    assert main(["build", "--list"]) == 0
    listed = capsys.readouterr().out
    assert "zpm_plant" in listed and "zpm_guidance" in listed
    assert main(["build", "zpm_environment", "--dest", str(tmp_path)]) == 0
    assert "fmpy validate: no problems" in capsys.readouterr().out
    from fmpy import read_model_description

    md = read_model_description(str(tmp_path / "ZpmEnvironment.fmu"))
    assert md.coSimulation.modelIdentifier == "ZpmEnvironment"


def test_build_c(tmp_path, capsys, built_fmus):
    """``zpm build-c`` is ``zpm build --backend c``: C FMUs with the Python FMUs' variables."""
    import shutil

    from fmpy import read_model_description

    if shutil.which("gcc") is None:
        pytest.skip("gcc not installed")
    assert main(["build-c", "zpm_environment", "--dest", str(tmp_path)]) == 0
    assert "fmpy validate: no problems" in capsys.readouterr().out
    md_c = read_model_description(str(tmp_path / "ZpmEnvironmentC.fmu"))
    md_py = read_model_description(str(built_fmus["zpm_environment"]))
    # a drop-in replacement: the Python environment's variables, same references
    assert [(v.name, v.valueReference, v.causality) for v in md_c.modelVariables] == \
        [(v.name, v.valueReference, v.causality) for v in md_py.modelVariables]
    assert main(["build", "--backend", "c", "--list"]) == 0
    assert "ZpmGuidanceC" in capsys.readouterr().out
    assert main(["build-c", "no_such_fmu", "--dest", str(tmp_path)]) == 1
    assert "no C backend for ['no_such_fmu']" in capsys.readouterr().out


def test_report_with_cosim_single_runs(tmp_path, fmus_here, capsys):
    from cosim.campaign.store import ResultStore

    db = tmp_path / "c.db"
    with ResultStore(db):
        pass
    out = tmp_path / "rep"
    rc = main(["report", "--db", str(db), "--out", str(out), "--single-runs", "cosim",
               "--step", "10", "--processes", "1"])
    assert rc == 0
    md = (out / "report.md").read_text()
    assert "co-simulation of the four FMUs, communication step 10 s" in md
    assert "No campaign in the results store." in md
    for sc in ("4.1", "4.2", "4.3"):
        assert load_scenario(sc).title in md
    figs = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert len([f for f in figs if f.startswith("fig")]) == 11  # Figures 2-12
    for f in figs:
        assert f"figures/{f}" in md
