"""Section 4.1 (RTAC, 6000 s, h = 1 s) through our master with the C FMUs: all four, and a
mixed system (C plant and guidance, Python environment and CMG), equal the Python FMUs' run
(every recorded column and the terminal metrics) within 1e-9 relative; and the DGCMG array
swapped for the CMG, ZpmDgcmgC against ZpmDgcmg, with its gimbal and singularity outputs
recorded too."""

from __future__ import annotations

import numpy as np
import pytest

from cosim.master import Master
from cosim.run import RECORD
from cosim.scenario import load_scenario
from cosim.zpm_system import case_parameters, zpm_system
from zpm_models.guidance import Strategy
from zpm_models.metrics import terminal_metrics
from zpm_models.nominal import load_default_nominal

H = 1.0
COMPONENT = {"plant": "zpm_plant", "environment": "zpm_environment", "cmg": "zpm_cmg",
             "guidance": "zpm_guidance"}
MIXED = ("plant", "guidance")
DGCMG_RECORD = [f"cmg.{n}" for n in (
    "singularity_measure", "torque_error_B", "envelope_active", "rate_active",
    "gimbal_rate_active", *(f"{k}_gimbal_{q}[{i}]" for q in ("angle", "rate")
                            for k in ("outer", "inner") for i in range(1, 5)))]


@pytest.fixture(scope="module")
def runs(built_fmus, c_fmus):
    nom = load_default_nominal()
    case = load_scenario("4.1").case(Strategy.RTAC)
    system = zpm_system(case, nom, fmu_dir=built_fmus["zpm_plant"].parent, step_size=H)
    c = {comp: c_fmus[folder] for comp, folder in COMPONENT.items()}
    out = {}
    for label, swap in (("python", {}), ("c", c),
                        ("mixed", {k: c[k] for k in MIXED}),
                        ("dgcmg_python", {"cmg": built_fmus["zpm_dgcmg"]}),
                        ("dgcmg_c", {"cmg": c_fmus["zpm_dgcmg"]})):
        record = RECORD + (DGCMG_RECORD if label.startswith("dgcmg") else [])
        with Master(system, fmu_files=swap) as m:
            m.initialize(start_time=case.mission.t0,
                         parameters=case_parameters(case, nom, max_internal_step=H))
            res = m.run(stop_time=case.mission.tf, step_size=H, record=record,
                        record_every=10)
            s, w, h = (np.asarray(m.get(comp, n)) for comp, n in (
                ("plant", "sigma_BO"), ("plant", "omega_BI_B"), ("cmg", "h_cmg_B")))
        out[label] = (res, terminal_metrics(s, w, h, case.J_true, nom.sample(case.mission.tf),
                                            case.mission.inertia_B))
    return out


@pytest.mark.parametrize(("label", "ref_label"), [("c", "python"), ("mixed", "python"),
                                                  ("dgcmg_c", "dgcmg_python")])
def test_the_c_fmus_give_the_python_closed_loop(runs, label, ref_label):
    """Measured 2026-12-16: worst recorded column 5.5e-14 (all C) / 4.8e-14 (mixed) of its
    range; terminal metrics within 1.6e-11 relative. ZpmDgcmgC gives ZpmDgcmg's run to the
    bit (0): the same kernels, CasADi keeping their operation order, the same libm."""
    ref, m_ref = runs[ref_label]
    res, m = runs[label]
    assert set(res.data) == set(ref.data)
    worst = 0.0
    for col, x in ref.data.items():
        x, y = np.asarray(x, float), np.asarray(res.data[col], float)
        scale = max(np.abs(x).max(), 1e-300)
        np.testing.assert_allclose(y, x, rtol=1e-9, atol=1e-9 * scale, err_msg=col)
        worst = max(worst, float(np.abs(y - x).max() / scale))
    print(f"{label}: worst recorded column {worst:.2g} of its largest value")
    for k in ("attitude_error_deg", "omega_error", "h_cmg_error", "H_error"):
        assert getattr(m, k) == pytest.approx(getattr(m_ref, k), rel=1e-9), k
    # the paper's run: RTAC reaches the target attitude and momentum
    assert m.attitude_error_deg < 0.01 and m.h_cmg_error < 1.0
