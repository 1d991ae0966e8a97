"""SSP system descriptions: schema-valid round trips, export, third-party reading, loading."""

import subprocess
import sys

import numpy as np
import pytest

from cosim.master import Master
from cosim.scenario import load_scenario
from cosim.ssp import SSPError, from_xml, read_ssd, to_xml, write_ssd
from cosim.zpm_system import export_zpm_ssp, zpm_system

SC = load_scenario("4.1")


@pytest.fixture(scope="module")
def fmu_dir(built_fmus):
    return built_fmus["zpm_plant"].parent


def test_ssd_round_trip(tmp_path, nominal, fmu_dir):
    system = zpm_system(SC.case("ltac"), nominal, fmu_dir=fmu_dir, step_size=0.5)
    path = write_ssd(system, tmp_path / "zpm.ssd")
    back = read_ssd(path)
    assert back.connections == system.connections
    assert back.step_size == 0.5 and back.stop_time == 6000.0
    for a, b in zip(back.components, system.components, strict=True):
        assert a.name == b.name and a.source == b.source
        assert a.parameters == b.parameters  # full precision, types kept
    assert back.component("guidance").parameters["strategy"] == 1
    assert back.component("plant").parameters["quadratic_cmg_ramp"] is True


def test_invalid_document_is_rejected_with_the_schema_error(nominal, fmu_dir):
    xml = to_xml(zpm_system(SC.case("rtac"), nominal, fmu_dir=fmu_dir))
    with pytest.raises(SSPError, match=r"not a valid SSP.*Connexions"):
        from_xml(xml.replace(b"ssd:Connections", b"ssd:Connexions"))
    with pytest.raises(SSPError, match="not well-formed"):
        from_xml(xml[:-40])


def test_exported_ssp_is_read_by_fmpy_and_runs_in_our_master(tmp_path, nominal, fmu_dir):
    from fmpy.ssp.ssd import read_ssd as fmpy_read_ssd

    case = SC.case("rtac")
    ssp = export_zpm_ssp(case, nominal, fmu_dir, tmp_path / "zpm.ssp", step_size=1.0)
    ssd = fmpy_read_ssd(str(ssp))  # a third-party reader, with its schema validation
    assert {c.name for c in ssd.system.elements} == {"plant", "environment", "cmg",
                                                      "guidance"}
    assert len(ssd.system.connections) == len(zpm_system(case, nominal).connections)
    rec = ["cmg.h_cmg_B", "plant.sigma_BO"]
    with Master.load(ssp) as m:
        m.initialize()
        a = m.run(stop_time=300.0, record=rec, record_every=100)
    with Master(zpm_system(case, nominal, fmu_dir=fmu_dir, step_size=1.0)) as m:
        m.initialize()
        b = m.run(stop_time=300.0, record=rec, record_every=100)
    np.testing.assert_array_equal(a.vector("cmg", "h_cmg_B"), b.vector("cmg", "h_cmg_B"))


def test_zpm_run_cli_writes_results(tmp_path, built_fmus):
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "cosim.cli", "run", "4.1", "--strategy",
                           "rtac", "--out", str(out), "--record-every", "100"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "Robust tracking, RTAC" in proc.stdout and "(0.6874)" in proc.stdout
    data = np.genfromtxt(out / "rtac.csv", delimiter=",", names=True)
    assert data["time"][-1] == 6000.0 and data.size == 61
    import json
    m = json.loads((out / "metrics.json").read_text())["metrics"]["rtac"]
    assert m["h_cmg_error"] < 2.0


def test_zpm_run_rejects_a_monte_carlo_scenario():
    proc = subprocess.run([sys.executable, "-m", "cosim.cli", "run", "table3"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "zpm mc" in proc.stderr
