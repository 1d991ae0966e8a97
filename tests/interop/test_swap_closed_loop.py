"""Swapping components of the closed loop (master, plant, environment, CMG, guidance) on the
Section 4.1 scenario (RTAC, 6000 s, h = 1 s): ZpmEnvironmentC (written in C) for
ZpmEnvironment gives the same run to rounding; ZpmDgcmg (double-gimbal CMGs with SR
steering) for the momentum-level ZpmCmg changes the result only by its steering error; a
replacement with another interface is refused before the run, naming the variables."""

from __future__ import annotations

import numpy as np
import pytest

from cosim.interface import InterfaceError, require_interface
from cosim.master import Master
from cosim.run import RECORD
from cosim.scenario import load_scenario
from cosim.zpm_system import case_parameters, zpm_system
from zpm_models.guidance import Strategy
from zpm_models.metrics import terminal_metrics
from zpm_models.nominal import load_default_nominal

H = 1.0
REPLACES = {"environment": "zpm_environment", "cmg": "zpm_cmg"}


@pytest.fixture(scope="module")
def runs(ref_fmus, c_env_fmu, fmu_dir):
    nom = load_default_nominal()
    case = load_scenario("4.1").case(Strategy.RTAC)
    system = zpm_system(case, nom, fmu_dir=fmu_dir, step_size=H)
    out = {}
    for label, swap in (("reference", {}), ("c_environment", {"environment": c_env_fmu}),
                        ("dgcmg", {"cmg": ref_fmus["zpm_dgcmg"]})):
        for comp, fmu in swap.items():  # what a master should check before swapping
            require_interface(ref_fmus[REPLACES[comp]], fmu, allow_extra_outputs=True,
                              allow_extra_parameters=True)
        extra = ["cmg.singularity_measure", "cmg.torque_error_B"] if label == "dgcmg" else []
        with Master(system, fmu_files=swap) as m:
            m.initialize(start_time=case.mission.t0,
                         parameters=case_parameters(case, nom, max_internal_step=H))
            res = m.run(stop_time=case.mission.tf, step_size=H, record=RECORD + extra,
                        record_every=10)
            s, w, h = (np.asarray(m.get(c, n)) for c, n in (
                ("plant", "sigma_BO"), ("plant", "omega_BI_B"), ("cmg", "h_cmg_B")))
        metrics = terminal_metrics(s, w, h, case.J_true, nom.sample(case.mission.tf),
                                   case.mission.inertia_B)
        out[label] = (res, metrics)
    return out


def test_the_c_environment_gives_the_same_closed_loop_to_rounding(runs):
    """ZpmEnvironment now evaluates the shared kernels of zpm_models.environment, whose
    operation order differs from the hand-written C in the last bits (the C is to be
    generated from those kernels); the closed loops agree to rounding."""
    ref, m_ref = runs["reference"]
    res, m = runs["c_environment"]
    assert set(res.data) == set(ref.data)
    for col, x in ref.data.items():
        np.testing.assert_allclose(res.data[col], x, rtol=1e-12,
                                   atol=1e-12 * max(1.0, np.abs(x).max()), err_msg=col)
    for k in ("attitude_error_deg", "omega_error", "h_cmg_error", "H_error"):
        assert getattr(m, k) == pytest.approx(getattr(m_ref, k), rel=1e-9), k


def test_the_double_gimbal_array_changes_the_run_only_by_its_steering_error(runs):
    """Measured (2026-12-16): the SR steering error stays below 1.6e-4 Nm (m >= 0.96 along
    the run); h_cmg_B differs from the momentum-level run by at most 1.7e-3 Nms, sigma_BO by
    7.5e-10, the terminal attitude error by 2.3e-9 deg (docs/interop.md)."""
    ref, m_ref = runs["reference"]
    res, m = runs["dgcmg"]
    err = max(np.abs(res.data[f"cmg.torque_error_B[{i}]"]).max() for i in (1, 2, 3))
    assert 0.0 < err < 1e-3
    assert res.data["cmg.singularity_measure"].min() > 0.5
    dh = max(np.abs(res.data[f"cmg.h_cmg_B[{i}]"] - ref.data[f"cmg.h_cmg_B[{i}]"]).max()
             for i in (1, 2, 3))
    ds = max(np.abs(res.data[f"plant.sigma_BO[{i}]"] - ref.data[f"plant.sigma_BO[{i}]"]).max()
             for i in (1, 2, 3))
    assert 0.0 < dh < 0.05 and ds < 1e-7
    assert abs(m.attitude_error_deg - m_ref.attitude_error_deg) < 1e-6
    assert abs(m.h_cmg_error - m_ref.h_cmg_error) < 0.01
    # the run is still the paper's: terminal errors as with the momentum-level array
    assert m.attitude_error_deg < 0.01 and m.h_cmg_error < 1.0


def test_a_replacement_with_another_interface_is_refused_before_the_run(ref_fmus):
    with pytest.raises(InterfaceError) as exc:
        require_interface(ref_fmus["zpm_environment"], ref_fmus["zpm_cmg"])
    text = str(exc.value)
    assert "missing variable tau_env_B[1]" in text and "extra variable u_cmd_B[1]" in text
    # the double-gimbal array replaces the CMG only if extra outputs are allowed
    with pytest.raises(InterfaceError, match="extra variable singularity_measure"):
        require_interface(ref_fmus["zpm_cmg"], ref_fmus["zpm_dgcmg"])
