"""docs/interop.md's closed-loop figures of the double-gimbal swap, against a fresh run.

Two 6000 s co-simulations (about 5 s on an idle machine). Bounds printed in the doc
("below X", "within X") must hold and be tight (the measured value above X / 2); values
printed as such must match to one unit of their last digit.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
from zpm_doc_numbers import within_last_digit

from cosim.master import Master
from cosim.scenario import load_scenario
from cosim.zpm_system import zpm_system
from zpm_models.guidance import Strategy
from zpm_models.metrics import terminal_metrics
from zpm_models.nominal import load_default_nominal

DOC = Path(__file__).resolve().parents[2] / "docs" / "interop.md"
NUM = r"([\d.]+(?:e-?\d+)?)"


def test_double_gimbal_closed_loop_figures(fmu_dir, ref_fmus):
    nom = load_default_nominal()
    case = load_scenario("4.1").case(Strategy.RTAC)
    system = zpm_system(case, nom, fmu_dir=fmu_dir, step_size=1.0)
    rec = ["cmg.h_cmg_B", "plant.sigma_BO"]
    out = {}
    for label, swap, extra in (("ref", {}, []), ("dg", {"cmg": ref_fmus["zpm_dgcmg"]},
                                                    ["cmg.singularity_measure",
                                                     "cmg.torque_error_B"])):
        with Master(system, fmu_files=swap) as m:
            m.initialize()
            res = m.run(record=rec + extra, record_every=10)
            s, w, h = (np.asarray(m.get(c, n)) for c, n in (
                ("plant", "sigma_BO"), ("plant", "omega_BI_B"), ("cmg", "h_cmg_B")))
        out[label] = (res, terminal_metrics(s, w, h, case.J_true, nom.sample(case.mission.tf),
                                            case.mission.inertia_B))
    (ref, m_ref), (dg, m_dg) = out["ref"], out["dg"]
    steer = max(np.abs(dg.data[f"cmg.torque_error_B[{i}]"]).max() for i in (1, 2, 3))
    m_min = dg.data["cmg.singularity_measure"].min()
    dh = np.abs(dg.vector("cmg", "h_cmg_B") - ref.vector("cmg", "h_cmg_B")).max()
    ds = np.abs(dg.vector("plant", "sigma_BO") - ref.vector("plant", "sigma_BO")).max()

    text = " ".join(DOC.read_text().split())
    f = re.search(rf"steering error below {NUM} Nm \(m >= {NUM}\), `h_cmg_B` within {NUM} "
                  rf"Nms and `sigma_BO` within {NUM} of the momentum-level run; terminal "
                  rf"attitude error {NUM} deg either way \(a difference of {NUM} deg\), CMG "
                  rf"momentum error {NUM} against {NUM} Nms", text)
    assert f, "docs/interop.md: the closed-loop sentence moved; update this test with it"
    b_steer, b_m, b_dh, b_ds, att, d_att, h_dg, h_ref = f.groups()
    for bound, value in ((b_steer, steer), (b_dh, dh), (b_ds, ds)):
        assert float(bound) / 2 < value <= float(bound), (bound, value)
    assert within_last_digit(d_att, abs(m_dg.attitude_error_deg - m_ref.attitude_error_deg))
    assert float(b_m) <= m_min < float(b_m) + 0.05
    assert within_last_digit(att, m_dg.attitude_error_deg)
    assert within_last_digit(h_dg, m_dg.h_cmg_error)
    assert within_last_digit(h_ref, m_ref.h_cmg_error)
