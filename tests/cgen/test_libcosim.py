"""The C FMUs under libcosim (libcosimpy), a master we did not write: the exported .ssp of
Section 4.1 (RTAC) with the four C FMUs in it gives the run of the same .ssp with the Python
FMUs within 1e-9 relative."""

from __future__ import annotations

import copy
import shutil

import numpy as np
import pytest

from cosim.run import COMPONENT_FMUS
from cosim.scenario import load_scenario
from cosim.third_party import run_libcosim
from cosim.zpm_system import export_zpm_ssp
from zpm_models.guidance import Strategy
from zpm_models.nominal import load_default_nominal

OUT = ["cmg.h_cmg_B", "plant.sigma_BO", "plant.H_I", "guidance.u_cmd_B"]
STOP = 600.0


@pytest.mark.parametrize("cmg", ["zpm_cmg", "zpm_dgcmg"])
def test_libcosim_runs_the_c_fmus_as_the_python_fmus(built_fmus, c_fmus, tmp_path, cmg):
    """Also with the DGCMG array in the CMG's place (ZpmDgcmgC against ZpmDgcmg)."""
    pytest.importorskip("libcosimpy", reason="libcosimpy is not installed")
    # the bundled nominal (no nominal_file parameter: each guidance FMU flies its own)
    nominal = copy.copy(load_default_nominal())
    nominal.path = None
    case = load_scenario("4.1").case(Strategy.RTAC)
    res = {}
    for label, fmus in (("python", built_fmus), ("c", c_fmus)):
        d = tmp_path / label
        d.mkdir()
        for comp, model in COMPONENT_FMUS.items():  # the file names the system expects
            shutil.copy(fmus[cmg if comp == "cmg" else f"zpm_{comp}"], d / f"{model}.fmu")
        ssp = export_zpm_ssp(case, nominal, d, tmp_path / f"{label}.ssp", step_size=1.0)
        res[label] = run_libcosim(ssp, STOP, 1.0, OUT)
    for key in res["python"]:
        if key == "time":
            continue
        a, b = np.asarray(res["c"][key]), np.asarray(res["python"][key])
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9 * np.abs(b).max(), err_msg=key)
    assert np.abs(res["c"]["guidance.u_cmd_B"]).max() > 0.0
