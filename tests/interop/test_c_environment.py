"""ZpmEnvironmentC, the environment FMU in C generated from zpm_models.environment (not
built by PythonFMU, ``zpm build --backend c``), can replace ZpmEnvironment: same interface
(checked by cosim.interface.check_interface), same outputs at sampled attitudes, rates,
times and parameters (and equal to zpm_models.environment), the same handling of bad values;
and a replacement whose interface differs is refused with every difference named."""

from __future__ import annotations

import zipfile
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from cosim.cgen.build import c_model_description
from cosim.cgen.models import MODELS
from cosim.interface import InterfaceError, check_interface, interface, require_interface
from zpm_models.environment import EnvironmentModel
from zpm_models.mission import paper_mission
from zpm_models.mrp import short_set

M = paper_mission()
OUTPUTS = ("tau_env_B", "tau_gg_B", "tau_aero_B", "tau_dist_B", "tau_modelled_B",
           "tau_env_dot_B")
FMI2_ERROR, FMI2_DISCARD = 3, 2


def test_fmpy_validate_reports_no_problem(c_env_fmu):
    assert validate_fmu(str(c_env_fmu)) == []
    with zipfile.ZipFile(c_env_fmu) as zf:
        names = set(zf.namelist())
    assert "binaries/linux64/ZpmEnvironmentC.so" in names
    assert "sources/zpm_cshell.c" in names and "sources/zpm_environment_gen.c" in names
    assert not any(n.startswith("resources/") for n in names)  # no Python inside


def test_model_description_is_the_python_fmus_with_the_c_identity(ref_fmus, c_env_fmu):
    """The C FMU's modelDescription.xml is that of the ZpmEnvironment built today, with its
    own name, GUID, capabilities and sources: the two interfaces cannot drift apart."""
    with zipfile.ZipFile(ref_fmus["zpm_environment"]) as zf:
        ref = zf.read("modelDescription.xml").decode()
    with zipfile.ZipFile(c_env_fmu) as zf:
        text = zf.read("modelDescription.xml").decode()
    assert text == c_model_description(MODELS["zpm_environment"], ref)
    root = ET.fromstring(text)
    assert root.get("modelName") == "ZpmEnvironmentC"
    assert root.find("CoSimulation").get("needsExecutionTool") == "false"


def test_interface_equals_zpm_environment_with_the_same_start_values(ref_fmus, c_env_fmu):
    ref = ref_fmus["zpm_environment"]
    assert check_interface(ref, c_env_fmu, compare_start=True) == []
    require_interface(ref, c_env_fmu)
    a, b = interface(ref), interface(c_env_fmu)
    assert a == b
    assert len(a) == 47 and sum(v["causality"] == "output" for v in a.values()) == 18


def _random_parameters(rng: np.random.Generator) -> dict:
    J = np.array(M.inertia_B) * rng.uniform(0.8, 1.2)
    J[0, 1] = J[1, 0] = J[0, 1] * rng.uniform(0.5, 1.5)
    return {"J_B[1,1]": J[0, 0], "J_B[1,2]": J[0, 1], "J_B[1,3]": J[0, 2],
            "J_B[2,2]": J[1, 1], "J_B[2,3]": J[1, 2], "J_B[3,3]": J[2, 2],
            "orbit_rate": M.orbit_rate * rng.uniform(0.9, 1.1),
            "density": 10 ** rng.uniform(-12, -10),
            "drag_coefficient": rng.uniform(1.5, 2.5), "area": rng.uniform(300, 700),
            "r_cp_B": rng.normal(0, 5, 3), "inclination": rng.uniform(0, np.pi),
            "arg_latitude0": rng.uniform(-1, 1), "rotating_atmosphere": bool(rng.integers(2)),
            "v_d_B": rng.normal(0, 1.5, 3), "t0": 0.0, "tf": rng.uniform(3000, 8000)}


def _model(p: dict) -> EnvironmentModel:
    J = np.array([[p["J_B[1,1]"], p["J_B[1,2]"], p["J_B[1,3]"]],
                  [p["J_B[1,2]"], p["J_B[2,2]"], p["J_B[2,3]"]],
                  [p["J_B[1,3]"], p["J_B[2,3]"], p["J_B[3,3]"]]])
    a = M.aero
    mission = M.replace(orbit_rate=p["orbit_rate"], inertia_B=J, tf=p["tf"],
                        aero=a.__class__(area=p["area"], drag_coefficient=p["drag_coefficient"],
                                         density=p["density"], r_cp_B=p["r_cp_B"],
                                         rotating_atmosphere=p["rotating_atmosphere"],
                                         inclination=p["inclination"],
                                         arg_latitude0=p["arg_latitude0"]))
    return EnvironmentModel.from_mission(mission, v_d_B=p["v_d_B"])


def test_outputs_equal_zpm_environment_and_zpm_models(ref_fmus, c_env_fmu, make_instance):
    """Four random parameter sets x 25 samples (attitude, rate, time reached by variable
    communication steps): every output of the C FMU equals the Python FMU's to 1e-12
    relative, and zpm_models.environment to 1e-12."""
    rng = np.random.default_rng(11)
    worst = 0.0
    for _ in range(4):
        p = _random_parameters(rng)
        c = make_instance(c_env_fmu, "c").init(**p)
        py = make_instance(ref_fmus["zpm_environment"], "py").init(**p)
        model = _model(p)
        for t in np.sort(rng.uniform(0.0, 7000.0, 25)):
            for inst in (c, py):
                inst.step(t - inst.t)
            s, w = short_set(rng.normal(0, 0.6, 3)), rng.normal(0, 2e-3, 3)
            for inst in (c, py):
                inst.set("sigma_BO", s)
                inst.set("omega_BI_B", w)
            for name in OUTPUTS:
                a, b = c.get(name), py.get(name)
                scale = max(np.abs(b).max(), 1e-30)
                worst = max(worst, float(np.abs(a - b).max() / scale))
                np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * scale, err_msg=name)
            parts = model.parts_B(s, c.t)
            for key, name in (("gg", "tau_gg_B"), ("aero", "tau_aero_B"),
                              ("dist", "tau_dist_B"), ("total", "tau_env_B")):
                ref = parts[key]
                np.testing.assert_allclose(c.get(name), ref, rtol=1e-12,
                                           atol=1e-12 * max(np.abs(ref).max(), 1e-30))
    assert worst <= 1e-12


def test_bad_values_are_refused_with_the_variable_named(c_env_fmu, make_instance):
    c = make_instance(c_env_fmu).init()
    c.step(0.5)
    before = c.outputs()
    with pytest.raises(FMICallException) as exc:
        c.set("sigma_BO[2]", float("nan"))
    assert exc.value.status == FMI2_ERROR
    assert any("sigma_BO[2] = nan rejected" in m for m in c.errors()), c.errors()
    with pytest.raises(FMICallException) as exc:
        c.fmu.doStep(c.t, 0.5)
    assert exc.value.status == FMI2_DISCARD
    assert any("sigma_BO[2]" in m and "refused" in m for m in c.errors())
    after = c.outputs()
    for k in before:  # the refused value was not stored: outputs of the last valid input
        assert np.array_equal(np.asarray(before[k]), np.asarray(after[k])), k
    c.set("sigma_BO", [0.1, 0.2, 0.0])  # a valid value clears the error
    c.step(0.5)
    with pytest.raises(FMICallException):
        c.set("density", 1e-11)  # fixed parameter after initialization
    assert any("after initialization" in m for m in c.errors())


@pytest.mark.parametrize(("name", "value", "fragment"), [
    ("orbit_rate", 0.0, "orbit_rate = 0.0 rejected: must be finite and in (0, "),
    ("density", -1e-11, "density = -1e-11 rejected: must be finite and in [0, "),
])
def test_out_of_range_parameters_are_refused(c_env_fmu, make_instance, name, value,
                                             fragment):
    """The declared ranges (mission.RANGES through zpm_models.interfaces): refused when set,
    with fmi2Error, exitInitializationMode fails, doStep is refused until fmi2Reset."""
    c = make_instance(c_env_fmu)
    c.fmu.setupExperiment(startTime=0.0)
    c.fmu.enterInitializationMode()
    with pytest.raises(FMICallException) as exc:
        c.set(name, value)
    assert exc.value.status == FMI2_ERROR
    assert any(fragment in m for m in c.errors()), c.errors()
    with pytest.raises(FMICallException):
        c.fmu.exitInitializationMode()
    with pytest.raises(FMICallException) as exc:
        c.fmu.doStep(0.0, 0.5)
    assert exc.value.status == FMI2_DISCARD
    c.fmu.reset()  # back to the start values: usable again
    c.init().step(0.5)


def test_state_save_restore_and_serialization(c_env_fmu, make_instance):
    c = make_instance(c_env_fmu).init(v_d_B=[1.0, 2.0, 3.0])
    c.step(100.0)
    state = c.fmu.getFMUstate()
    t_saved = c.t
    c.step(700.0)
    c.set("sigma_BO", [0.3, 0.1, -0.2])
    first = c.outputs()
    blob = c.fmu.serializeFMUstate(state)
    c.fmu.freeFMUstate(state)
    c.fmu.setFMUstate(c.fmu.deSerializeFMUstate(blob))
    c.t = t_saved
    c.step(700.0)
    c.set("sigma_BO", [0.3, 0.1, -0.2])
    again = c.outputs()
    for k in first:
        assert np.array_equal(first[k], again[k]), k


# ---------------------------------------------------------------------- broken copies
def _broken_copy(ref_fmu, tmp_path):
    """ZpmEnvironment's modelDescription with one output renamed, one unit changed, one
    causality changed, one variable removed, an extra input and a new direct dependency."""
    with zipfile.ZipFile(ref_fmu) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
    mv = root.find("ModelVariables")
    svs = {sv.get("name"): sv for sv in mv}
    svs["tau_env_B[1]"].set("name", "tau_total_B[1]")
    svs["tau_aero_B[2]"][0].set("unit", "N.m.s")
    svs["density"].set("causality", "input")
    svs["density"].set("variability", "continuous")
    svs["density"].attrib.pop("initial")
    # removing a variable renumbers the indices of ModelStructure: drop the last one
    last = list(mv)[-1]
    mv.remove(last)
    ms = root.find("ModelStructure")
    for group in ms:
        for u in list(group):
            if u.get("index") == str(len(mv) + 1):
                group.remove(u)
    # an extra input replaces nothing: rename a parameter into one
    svs["earth_mu"].set("name", "solar_flux")
    svs["earth_mu"].set("causality", "input")
    svs["earth_mu"].set("variability", "continuous")
    svs["earth_mu"].attrib.pop("initial")
    # tau_dist_B[1] (index 36: no dependencies) now depends on sigma_BO[1] (index 24)
    for u in ms.find("Outputs"):
        if u.get("index") == str(list(mv).index(svs["tau_dist_B[1]"]) + 1):
            u.set("dependencies", "24")
            u.set("dependenciesKind", "dependent")
    path = tmp_path / "modelDescription.xml"
    path.write_text(ET.tostring(root, "unicode"))
    return path


def test_a_replacement_with_another_interface_is_refused_naming_each_difference(ref_fmus,
                                                                               tmp_path):
    ref = ref_fmus["zpm_environment"]
    broken = _broken_copy(ref, tmp_path)
    problems = check_interface(ref, broken)
    text = "\n".join(problems)
    assert "missing variable tau_env_B[1] (output Real, N.m)" in problems
    assert "extra variable tau_total_B[1] (output Real, N.m)" in problems
    assert "unit of tau_aero_B[2]: N.m.s, expected N.m" in problems
    assert "causality of density: input, expected parameter" in problems
    assert "missing variable tau_env_dot_B[3] (output Real, N.m/s)" in problems
    assert "missing variable earth_mu (parameter Real, m3/s2)" in problems
    assert "extra variable solar_flux (input Real, m3/s2)" in problems
    assert any(p.startswith("dependencies of tau_dist_B[1]") and "sigma_BO[1]" in p
               for p in problems), text
    assert len(problems) == 8, text
    with pytest.raises(InterfaceError) as exc:
        require_interface(ref, broken)
    assert exc.value.problems == problems and "tau_env_B[1]" in str(exc.value)
    # extra outputs may be allowed (a richer model), extra inputs never
    relaxed = check_interface(ref, broken, allow_extra_outputs=True)
    assert "extra variable tau_total_B[1] (output Real, N.m)" not in relaxed
    assert "extra variable solar_flux (input Real, m3/s2)" in relaxed


def test_the_cmg_cannot_replace_the_environment(ref_fmus):
    problems = check_interface(ref_fmus["zpm_environment"], ref_fmus["zpm_cmg"])
    assert "missing variable sigma_BO[1] (input Real, 1)" in problems
    assert "extra variable u_cmd_B[1] (input Real, N.m)" in problems
    assert "missing variable tau_env_B[3] (output Real, N.m)" in problems


def test_generated_tables_follow_the_model_description(c_env_fmu):
    """zpm_model.h (from zpm_models.interfaces) lists the variables in value-reference
    order, as the modelDescription.xml (from the Python FMU) does."""
    from fmpy import read_model_description

    md = read_model_description(str(c_env_fmu))
    with zipfile.ZipFile(c_env_fmu) as zf:
        h = zf.read("sources/zpm_model.h").decode()
    table = h[h.index("VAR_NAME[N_VARS]"):h.index("};", h.index("VAR_NAME[N_VARS]"))]
    names = [line.strip().strip(",").strip('"') for line in table.splitlines()[1:]]
    assert names == [v.name for v in sorted(md.modelVariables, key=lambda v: v.valueReference)]
    assert "#define N_VARS 47" in h and f'#define MODEL_GUID "{md.guid}"' in h
