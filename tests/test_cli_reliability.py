"""Bad input on the command line (issue 15, items 9-11): one-line errors naming the option,
never a traceback; steps checked against the horizon and the tracking loop of Eq. 32;
strict JSON; scenario names and SSP sources confined."""

from __future__ import annotations

import json
import math
import sqlite3
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cosim.cli import main
from cosim.commands import run as run_cmd
from cosim.scenario import SCENARIO_DIR, Scenario, ScenarioError, load_scenario
from cosim.ssp import SSPError, read_ssd, to_xml
from cosim.step_check import (
    MAX_COMM_STEPS,
    POLE_TOLERANCE,
    _loop,
    check_step,
    tracking_step_limits,
)
from cosim.zpm_system import zpm_system

GAINS = load_scenario("4.1").mission.gains


def _cli(capsys, *argv: str) -> tuple[int, str]:
    """Exit code and stderr of ``zpm argv``; argparse errors exit 2 as well."""
    try:
        code = main(list(argv))
    except SystemExit as exc:
        code = int(exc.code or 0)
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return code, err


# ---------------------------------------------------------------- the tracking loop bound
def _sampled_pd(h: float, steps: int) -> np.ndarray:
    """Independent check: iterate the sampled loop of Eq. 26-27 from a unit attitude error
    (double integrator, command held over a step and applied one step late)."""
    kp, kd = -GAINS.omega_n**2, -2.0 * GAINS.omega_n * GAINS.zeta
    x, v_applied = np.array([1.0, 0.0]), 0.0
    out = []
    for _ in range(steps):
        v_next = kp * x[0] + kd * x[1]
        x = np.array([x[0] + h * x[1] + 0.5 * h * h * v_applied, x[1] + h * v_applied])
        v_applied = v_next
        out.append(abs(x[0]))
    return np.array(out)


def test_step_bounds_come_from_the_gains_and_bound_the_sampled_loop():
    lim = tracking_step_limits(GAINS.omega_n, GAINS.zeta)
    assert 0 < lim.accurate < lim.stable
    # Below the bound the error decays, above it grows: an iteration, not the eigenvalues.
    assert _sampled_pd(0.95 * lim.stable, 4000)[-1] < 1e-3
    assert _sampled_pd(1.05 * lim.stable, 4000)[-1] > 1e3
    # Scaling: the bounds are fixed multiples of 1/omega_n for a given damping.
    other = tracking_step_limits(GAINS.omega_n * 4, GAINS.zeta)
    assert other.stable == pytest.approx(lim.stable / 4, rel=1e-6)
    assert other.accurate == pytest.approx(lim.accurate / 4, rel=1e-6)
    # At the accuracy bound the dominant pole is off by POLE_TOLERANCE of its step motion.
    s = GAINS.omega_n * complex(-GAINS.zeta, math.sqrt(1 - GAINS.zeta**2))
    z = np.exp(s * lim.accurate)
    poles = np.linalg.eigvals(_loop(lim.accurate, GAINS.omega_n, GAINS.zeta))
    assert min(abs(poles - z)) / abs(z - 1) == pytest.approx(POLE_TOLERANCE, rel=1e-6)


def test_check_step_refuses_unstable_and_warns_inaccurate_with_the_bound():
    lim = tracking_step_limits(GAINS.omega_n, GAINS.zeta)
    assert check_step(1.0, 6000.0, GAINS.omega_n, GAINS.zeta) is None  # the default step
    warning = check_step(4.0, 6000.0, GAINS.omega_n, GAINS.zeta)
    assert warning and f"{lim.accurate:.3g} s" in warning and "--step" in warning
    with pytest.raises(ValueError, match=rf"--step: 6000 s .*unstable from {lim.stable:.3g}"):
        check_step(6000.0, 6000.0, GAINS.omega_n, GAINS.zeta)
    with pytest.raises(ValueError, match="longer than the maneuver"):
        check_step(7000.0, 6000.0, GAINS.omega_n, GAINS.zeta)
    with pytest.raises(ValueError, match=f"at most {MAX_COMM_STEPS}"):
        check_step(1e-300, 6000.0, GAINS.omega_n, GAINS.zeta)
    for bad in (math.inf, math.nan, 0.0, -1.0):
        with pytest.raises(ValueError, match="--step: must be a positive finite"):
            check_step(bad, 6000.0, GAINS.omega_n, GAINS.zeta)


@pytest.mark.parametrize("argv, option", [
    (["--step", "6000"], "--step"), (["--step", "inf"], "--step"),
    (["--step", "nan"], "--step"), (["--step", "1e-300"], "--step"),
    (["--step", "0"], "--step"), (["--record-every", "0"], "--record-every"),
    (["--record-every", "-5"], "--record-every"), (["--record-every", "nan"], "--record-every"),
    (["--record-every", "1e9"], "--record-every")])
def test_zpm_run_refuses_bad_steps_before_running(capsys, tmp_path, argv, option):
    code, err = _cli(capsys, "run", "4.1", "--out", str(tmp_path / "o"), *argv)
    assert code == 2 and option in err, err
    assert "FMU" not in err and not (tmp_path / "o" / "metrics.json").exists()


def test_metrics_json_is_strict(tmp_path):
    assert run_cmd._finite_or_none({"a": 1.0, "b": math.inf, "c": math.nan}) == {
        "a": 1.0, "b": None, "c": None}
    with pytest.raises(ValueError):
        run_cmd._write_json(tmp_path / "m.json", {"x": math.inf})
    assert list(tmp_path.iterdir()) == []  # no half-written or temporary file left
    run_cmd._write_json(tmp_path / "m.json", {"x": None})
    json.loads((tmp_path / "m.json").read_text(), parse_constant=lambda c: 1 / 0)


# ---------------------------------------------------------------- one-line errors
def test_one_line_errors_instead_of_tracebacks(capsys, tmp_path):
    folder = tmp_path / "a.toml"
    folder.mkdir()
    code, err = _cli(capsys, "run", str(folder))
    assert code == 2 and "is a directory" in err
    code, err = _cli(capsys, "run", str(tmp_path))
    assert code == 2 and "is a directory" in err
    afile = tmp_path / "file"
    afile.write_text("x")
    code, err = _cli(capsys, "run", "4.1", "--out", str(afile))
    assert code == 2 and "--out" in err and "not a folder" in err
    code, err = _cli(capsys, "run", "4.1", "--out", "/proc/zpm-cannot-be-here")
    assert code == 2 and "--out: cannot create folder" in err
    code, err = _cli(capsys, "mc", "table3", "--connect-timeout", "nan", "--db",
                     str(tmp_path / "r.db"))
    assert code == 2 and "--connect-timeout" in err
    store = tmp_path / "other-columns.db"
    con = sqlite3.connect(store)
    con.executescript("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);"
                      "INSERT INTO meta VALUES ('schema_version', '2');"
                      "CREATE TABLE campaign (id INTEGER PRIMARY KEY, what TEXT);")
    con.close()
    code, err = _cli(capsys, "report", "--db", str(store), "--single-runs", "none",
                     "--out", str(tmp_path / "rep"))
    assert code == 2 and "table 'campaign' has columns" in err


# ---------------------------------------------------------------- confinement
def test_scenario_name_is_a_plain_folder_name(tmp_path, capsys):
    data = {"name": "../../..", "title": "t"}
    with pytest.raises(ScenarioError, match="'name' must be"):
        Scenario.from_dict(data)
    for bad in ("a/b", "..", ".hidden", "", "x" * 65, "a\\b"):
        with pytest.raises(ScenarioError, match="'name'"):
            Scenario.from_dict({**data, "name": bad})
    for good in ("4.1", "table3", "my-run_2"):
        assert Scenario.from_dict({**data, "name": good}).name == good
    text = (SCENARIO_DIR / "4.1.toml").read_text()
    evil = tmp_path / "evil.toml"
    evil.write_text(text.replace('name = "4.1"', 'name = "../../escaped"'))
    assert "escaped" in evil.read_text()
    code, err = _cli(capsys, "run", str(evil))
    assert code == 2 and "'name' must be" in err
    assert not (tmp_path.parent.parent / "escaped").exists()


def test_ssp_sources_are_confined_to_the_archive(tmp_path, nominal):
    sc = load_scenario("4.1")
    for source in ("../../x.fmu", "/etc/x.fmu", "resources/../../x.fmu",
                   "file:///x.fmu", "resources/missing.fmu"):
        system = zpm_system(sc.case("rtac"), nominal, fmu_dir="resources")
        system.components[0].source = source
        path = tmp_path / "evil.ssp"
        with zipfile.ZipFile(path, "w") as z:
            z.writestr("SystemStructure.ssd", to_xml(system))
            for c in system.components[1:]:
                z.writestr(c.source, b"not really an fmu")
        with pytest.raises(SSPError, match=r"source .* is not a file inside the archive"):
            read_ssd(path)
    system = zpm_system(sc.case("rtac"), nominal, fmu_dir="resources")
    system.components[0].source = "./" + system.components[0].source
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("SystemStructure.ssd", to_xml(system))
        for c in system.components:
            z.writestr(c.source.removeprefix("./"), b"x")
    assert [c.name for c in read_ssd(path).components] == [c.name for c in system.components]
    Path(path).write_bytes(b"not a zip")
    with pytest.raises(SSPError, match="not an SSP"):
        read_ssd(path)


def test_zpm_truth_checks_its_options_before_running(capsys, tmp_path):
    for argv, needle in ((["--rtol", "nan"], "rtol"), (["--rtol", "2"], "rtol"),
                         (["--method", "warp"], "method: must be one of"),
                         (["--out", str(tmp_path)], "--out"),
                         (["--out", str(tmp_path / "no" / "m.json")], "--out")):
        code, err = _cli(capsys, "truth", "4.1", *argv)
        assert code == 2 and needle in err, err


def test_zpm_run_warns_loudly_above_the_accuracy_bound(capsys, tmp_path, monkeypatch,
                                                       built_fmus):
    fmu_dir = built_fmus["zpm_plant"].parent
    monkeypatch.setattr("cosim.run.ensure_fmus", lambda rebuild=False: fmu_dir)
    lim = tracking_step_limits(GAINS.omega_n, GAINS.zeta)
    code, err = _cli(capsys, "run", "4.1", "--strategy", "traditional", "--step", "4",
                     "--out", str(tmp_path))
    assert code == 0, err
    assert "WARNING --step: 4 s exceeds" in err and f"{lim.accurate:.3g} s" in err
    data = json.loads((tmp_path / "metrics.json").read_text(),
                      parse_constant=lambda c: pytest.fail(f"non-strict JSON: {c}"))
    assert data["step_size"] == 4.0 and "exceeds" in data["warnings"][0]
    assert set(data["metrics"]) == {"traditional"}
