"""``zpm run X.ssd`` checks its step against the guidance's own tracking gains (Eq. 32),
the SSD's binding or the FMU's start value, as ``zpm run SCENARIO --step`` does."""

import json

import pytest

from cosim.cli import main
from cosim.scenario import load_scenario
from cosim.ssp import write_ssd
from cosim.ssp_run import tracking_gains
from cosim.step_check import tracking_step_limits
from cosim.zpm_system import zpm_system

SC = load_scenario("4.1")


@pytest.fixture(scope="module")
def fmu_dir(built_fmus):
    return built_fmus["zpm_plant"].parent


def _ssd(tmp_path, nominal, fmu_dir, step, **guidance):
    system = zpm_system(SC.case("rtac"), nominal, fmu_dir=fmu_dir, step_size=step)
    system.component("guidance").parameters.update(guidance)
    return write_ssd(system, tmp_path / "zpm.ssd"), system


def test_gains_are_the_binding_else_the_fmu_start_value(tmp_path, nominal, fmu_dir):
    _, system = _ssd(tmp_path, nominal, fmu_dir, 1.0, omega_n=0.5)
    system.component("guidance").parameters.pop("zeta", None)
    omega_n, zeta = tracking_gains(system, tmp_path)
    assert omega_n == 0.5
    assert zeta == pytest.approx(SC.mission.gains.zeta)  # the FMU's start value


def test_a_step_the_bound_gains_make_unstable_is_refused_and_nothing_written(
        tmp_path, nominal, fmu_dir, capsys):
    omega_n = 0.5
    stable = tracking_step_limits(omega_n, SC.mission.gains.zeta).stable
    assert stable < 1.0  # the paper's 0.01 rad/s would allow 49 s
    path, _ = _ssd(tmp_path, nominal, fmu_dir, 1.0, omega_n=omega_n)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out)]) == 2
    assert "too coarse for the tracking loop" in capsys.readouterr().err
    assert not out.exists()


def test_a_step_beyond_the_accurate_bound_runs_with_the_warning_recorded(
        tmp_path, nominal, fmu_dir):
    accurate = tracking_step_limits(SC.mission.gains.omega_n, SC.mission.gains.zeta).accurate
    step = 2.0
    assert step > accurate
    path, _ = _ssd(tmp_path, nominal, fmu_dir, step)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out)]) == 0
    warnings = json.loads((out / "metrics.json").read_text())["warnings"]
    assert any("expect degraded tracking" in w for w in warnings)
