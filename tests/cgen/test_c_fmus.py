"""The C FMUs generated from the zpm_models kernels (``zpm build --backend c``) against the
Python FMUs they replace: archive and validation, interface, reference experiment, state,
reset, bad values, and the guidance's nominal_file."""

from __future__ import annotations

import shutil
import zipfile

import numpy as np
import pytest
from cgen_compare import unit_scales
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from cosim.cgen.models import MODELS
from cosim.cgen.nominal import export_table
from cosim.fmu_build import FMUS_DIR, read_reference, reference_result
from cosim.interface import check_interface
from zpm_models.mrp import short_set
from zpm_models.nominal import default_nominal_path

FMI2_ERROR, FMI2_DISCARD = 3, 2
NAMES = list(MODELS)
PY_MODEL = {"zpm_plant": "ZpmPlant", "zpm_environment": "ZpmEnvironment",
            "zpm_cmg": "ZpmCmg", "zpm_guidance": "ZpmGuidance", "zpm_dgcmg": "ZpmDgcmg"}


def _worst(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-300))


@pytest.mark.parametrize("name", NAMES)
def test_validates_and_carries_sources_and_binary_but_no_python(c_fmus, name):
    fmu = c_fmus[name]
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu))
    files = md.buildConfigurations[0].sourceFileSets[0].sourceFiles
    assert files == ["zpm_cshell.c", f"{name}_gen.c"]
    with zipfile.ZipFile(fmu) as zf:
        names = set(zf.namelist())
    assert f"binaries/linux64/{md.coSimulation.modelIdentifier}.so" in names
    assert {f"sources/{f}" for f in files} | {"sources/zpm_model.h"} <= names
    assert not any(n.endswith((".py", ".npz")) for n in names)
    assert md.coSimulation.needsExecutionTool is False


@pytest.mark.parametrize("name", NAMES)
def test_interface_equals_the_python_fmus(c_fmus, built_fmus, name):
    py, c = built_fmus[name], c_fmus[name]
    assert check_interface(py, c, compare_start=True) == []
    vr = {v.name: (v.valueReference, v.type) for v in read_model_description(str(py))
          .modelVariables}
    assert vr == {v.name: (v.valueReference, v.type) for v in read_model_description(str(c))
                  .modelVariables}


@pytest.mark.parametrize("name", NAMES)
def test_reference_experiment_equals_the_python_fmus_reference(c_fmus, name):
    """``fmpy simulate`` over the default experiment (6000 s, h = 0.25 s), every output at
    every 60 s sample within 1e-9 of the Python FMU's reference output (measured 2026-12-16:
    plant 2.0e-13, environment 1.7e-12, CMG 0, guidance 7.5e-16, DGCMG 5.4e-12), relative
    to the largest output of its unit: the DGCMG's ``u_B = h_dot + omega x h`` cancels to
    round-off in this experiment (u_cmd = 0), where only the size of its terms counts."""
    res = reference_result(c_fmus[name])
    ref = read_reference(FMUS_DIR / name / f"{PY_MODEL[name]}_ref.csv")
    assert len(res) == len(ref) == 101
    scale = unit_scales(read_model_description(str(c_fmus[name])),
                        {col: ref[col] for col in ref.dtype.names[1:]})
    moved = 0
    for col in ref.dtype.names:
        a, b = res[col].astype(float), ref[col]
        assert _worst(a, b) <= 1e-9 or np.abs(a - b).max() <= 1e-9 * scale.get(col, 0.0), col
        moved += not np.all(b == b[0])
    assert moved >= 3  # the comparison is not between constants


STATE_CASES = {  # inputs, the step before the saved state, the steps after, what moves
    "zpm_plant": ({"h_cmg_dot_B": [5.0, -3.0, 2.0], "tau_env_B": [1.0, 0.5, -0.2]}, 30.0, 7.5,
                  "sigma_BO[1]"),
    "zpm_dgcmg": ({"u_cmd_B": [120.0, -60.0, 40.0], "u_cmd_dot_B": [0.2, 0.1, -0.3]}, 10.0,
                  2.5, "outer_gimbal_angle[1]"),  # the gimbal angles and the extrapolation
}


@pytest.mark.parametrize("name", list(STATE_CASES))
def test_state_save_restore_serialize_and_reset(c_fmus, make_instance, name):
    inputs, h0, h, moving = STATE_CASES[name]
    p = make_instance(c_fmus[name]).init(**inputs)
    start = p.outputs()
    p.step(h0)
    state = p.fmu.getFMUstate()
    t_saved = p.t
    for _ in range(3):
        p.step(h)
    first = p.outputs()
    blob = p.fmu.serializeFMUstate(state)
    p.fmu.freeFMUstate(state)
    p.fmu.setFMUstate(p.fmu.deSerializeFMUstate(blob))
    p.t = t_saved
    for _ in range(3):
        p.step(h)
    again = p.outputs()
    for k in first:
        assert np.array_equal(first[k], again[k]), k
    assert not np.array_equal(first[moving], start[moving])  # it moved
    with pytest.raises(FMICallException):
        p.fmu.deSerializeFMUstate(b"\0" * len(blob))
    p.fmu.reset()
    p.t = 0.0
    fresh = p.init(**inputs).outputs()
    for k in start:
        assert np.array_equal(fresh[k], start[k]), k


def test_bad_values_give_fmi2error_naming_the_variable(c_fmus, make_instance):
    c = make_instance(c_fmus["zpm_cmg"])
    c.fmu.setupExperiment(startTime=0.0)
    c.fmu.enterInitializationMode()
    with pytest.raises(FMICallException) as exc:
        c.set("extrapolation_order", 3)
    assert exc.value.status == FMI2_ERROR
    assert any("extrapolation_order = 3 rejected: must be finite and in [1, 2]" in m
               for m in c.errors()), c.errors()
    with pytest.raises(FMICallException):
        c.fmu.setReal([c.vr["extrapolation_order"]], [1.0])  # an Integer, not a Real
    assert any("is extrapolation_order, a Integer variable, not Real" in m
               for m in c.errors())
    with pytest.raises(FMICallException):
        c.fmu.getReal([2**32 - 1])
    assert any("unknown value reference 4294967295" in m for m in c.errors())
    with pytest.raises(FMICallException):
        c.set("h_cmg_B", [1.0, 2.0, 3.0])  # an output
    c.fmu.reset()
    c.init(u_cmd_B=[10.0, 0.0, 0.0]).step(1.0)
    with pytest.raises(FMICallException):
        c.set("u_cmd_B[1]", float("inf"))
    with pytest.raises(FMICallException) as exc:
        c.fmu.doStep(c.t, 1.0)
    assert exc.value.status == FMI2_DISCARD
    assert any("u_cmd_B[1] holds a rejected value" in m for m in c.errors())
    c.set("u_cmd_B[1]", 10.0)  # a valid value clears it
    c.step(1.0)
    with pytest.raises(FMICallException):  # more sub-steps than fmu_common.MAX_SUBSTEPS
        c.fmu.doStep(c.t, 1e6)


# ---------------------------------------------------------------------- guidance
def _guidance_pair(c_fmus, built_fmus, make_instance, **values):
    c = make_instance(c_fmus["zpm_guidance"], "c").init(**values)
    py = make_instance(built_fmus["zpm_guidance"], "py").init(**values)
    return c, py


OUTS = ("u_cmd_B", "u_cmd_dot_B", "delta_H_O", "delta_sigma_BO", "sigma_hat_BO",
        "sigma_nominal_BO", "h_cmg_nominal_B")


@pytest.mark.parametrize("strategy", [0, 1, 2])
def test_guidance_equals_python_at_random_states_and_another_inertia(
        c_fmus, built_fmus, make_instance, strategy):
    """Every strategy, J_ctrl != the planned J (the Section 4.3 target offset D(t) of
    zpm_models.target), states and rates drawn around the nominal, times across and beyond
    [t0, tf]: the C outputs, u_cmd_dot_B by forward AD, equal the Python FMU's (complex
    step) within 1e-9 relative."""
    rng = np.random.default_rng(strategy)
    J = {"J_ctrl_B[1,1]": 1.1 * 2.4e7, "J_ctrl_B[2,2]": 1.05 * 1.5e7,
         "J_ctrl_B[3,3]": 0.95 * 3.2e7, "J_ctrl_B[1,2]": 1.2e5}
    c, py = _guidance_pair(c_fmus, built_fmus, make_instance, strategy=strategy, **J)
    assert c.errors() == [] and py.errors() == []
    for t in np.sort(rng.uniform(0.0, 6300.0, 12)):
        for inst in (c, py):
            inst.step(t - inst.t)
        vals = {"sigma_BO": short_set(rng.normal(0, 0.3, 3)),
                "omega_BI_B": rng.normal(0, 1e-3, 3), "h_cmg_B": rng.normal(0, 4000, 3),
                "omega_dot_BI_B": rng.normal(0, 1e-5, 3), "h_cmg_dot_B": rng.normal(0, 5, 3)}
        for inst in (c, py):
            for k, x in vals.items():
                inst.set(k, x)
        for name in OUTS:
            a, b = c.get(name), py.get(name)
            if strategy == 0 and name == "delta_sigma_BO":
                assert np.all(a == 0.0) and np.all(b == 0.0)
                continue
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9 * np.abs(b).max(),
                                       err_msg=f"{name} at t = {t}")


def test_guidance_nominal_file_as_the_python_fmu(c_fmus, built_fmus, make_instance,
                                                 tmp_path):
    """An absolute .npz flies the table beside it (python -m cosim.cgen.nominal), the
    shipped default the table in the FMU's resources; a table not exported from the named
    file, a missing table, and an orbit_rate other than the nominal's are refused."""
    other = tmp_path / "flyback_v1.npz"
    shutil.copy(default_nominal_path().with_name("flyback_v1.npz"), other)
    export_table(other, f"{other}.seg")
    from zpm_models.nominal import NominalTrajectory

    n = NominalTrajectory.load(other).mission.orbit_rate
    c, py = _guidance_pair(c_fmus, built_fmus, make_instance, nominal_file=str(other),
                           orbit_rate=n)
    assert c.errors() == [] and py.errors() == []
    c.step(1234.5)
    py.step(1234.5)
    for name in OUTS:
        np.testing.assert_allclose(c.get(name), py.get(name), rtol=1e-9,
                                   atol=1e-9 * np.abs(py.get(name)).max(), err_msg=name)
    # the default by its absolute path: the bundled table (exported from that very file)
    make_instance(c_fmus["zpm_guidance"]).init(nominal_file=str(default_nominal_path()))
    # a table exported from another file
    stale = tmp_path / "stale.npz"
    shutil.copy(default_nominal_path(), stale)
    shutil.copy(f"{other}.seg", f"{stale}.seg")
    for bad, fragment in ((stale, "was not exported from this file"),
                          (tmp_path / "none.npz", "no table")):
        g = make_instance(c_fmus["zpm_guidance"])
        with pytest.raises(FMICallException):
            g.init(nominal_file=str(bad))
        assert any(fragment in m for m in g.errors()), g.errors()
        with pytest.raises(FMICallException) as exc:
            g.fmu.doStep(0.0, 1.0)
        assert exc.value.status == FMI2_DISCARD
    g = make_instance(c_fmus["zpm_guidance"])
    with pytest.raises(FMICallException):
        g.init(orbit_rate=1.01 * n)
    assert any(m.startswith("orbit_rate = ") and "disagrees with the orbit rate" in m
               for m in g.errors()), g.errors()
