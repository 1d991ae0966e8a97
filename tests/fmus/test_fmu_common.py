"""What every zpm FMU must do: validate, run alone under fmpy, reproduce its reference, load
together with the others in one process, save/restore its state bit for bit, reset, and
refuse bad values with a logged error instead of a crash or a NaN."""

from __future__ import annotations

import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from cosim.fmu_build import (
    FMUS_DIR,
    BuildError,
    FmuSpec,
    build_fmu,
    check_unique,
    discover,
    load_spec,
    read_reference,
    reference_result,
    stage,
)
from zpm_models.frames import to_inertial
from zpm_models.mission import paper_mission

NAMES = [spec.folder.name for spec in discover()]  # every FMU of fmus/
FMI2_DISCARD = 2
M = paper_mission()

# inputs that make each FMU do something while its state is saved and restored
RANDOM_INPUTS = {
    "zpm_plant": {"tau_env_B": 5.0, "tau_env_dot_B": 0.01, "h_cmg_B": 3000.0,
                  "h_cmg_dot_B": 100.0},
    "zpm_environment": {"sigma_BO": 0.3, "omega_BI_B": 1e-3},
    "zpm_cmg": {"u_cmd_B": 150.0, "u_cmd_dot_B": 2.0, "omega_BI_B": 1e-3,
                "omega_dot_BI_B": 1e-6},
}


@pytest.mark.parametrize("name", NAMES)
def test_fmpy_validate_reports_no_problem(built_fmus, name):
    assert validate_fmu(str(built_fmus[name])) == []


@pytest.mark.parametrize("name", NAMES)
def test_model_description_declares_units_ranges_and_default_experiment(built_fmus, name):
    md = read_model_description(str(built_fmus[name]))
    assert float(md.defaultExperiment.startTime) == 0.0
    assert float(md.defaultExperiment.stopTime) == 6000.0
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    defined = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type == "Real":
            assert v.unit in defined, v.name
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    assert {u.variable.name for u in md.outputs} == {v.name for v in outputs}


@pytest.mark.parametrize("name", NAMES)
def test_fmpy_simulate_runs_each_fmu_alone(built_fmus, name):
    res = simulate_fmu(str(built_fmus[name]), stop_time=60.0, output_interval=0.25)
    assert len(res) == 241
    for col in res.dtype.names:
        assert np.all(np.isfinite(res[col].astype(float))), col
    # a tool that sets every start value of the modelDescription gets the same run: the
    # start values are written with round-trip precision
    res2 = simulate_fmu(str(built_fmus[name]), stop_time=60.0, output_interval=0.25,
                        apply_default_start_values=True)
    for col in res.dtype.names:
        assert np.array_equal(res[col], res2[col]), col


@pytest.mark.parametrize("name", NAMES)
def test_reference_output(built_fmus, name):
    """The default experiment reproduces fmus/<name>/<model>_ref.csv."""
    path = built_fmus[name]
    ref = read_reference(FMUS_DIR / name / f"{path.stem}_ref.csv")
    res = reference_result(path)
    assert res.dtype.names == ref.dtype.names
    for col in ref.dtype.names:
        a, b = res[col].astype(float), ref[col]
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12 * max(1.0, np.abs(b).max()),
                                   err_msg=col)


def test_all_fmus_load_and_run_together_in_one_process(make_slave):
    """Every FMU of fmus/ instantiated at once and stepped interleaved: each reproduces its
    own reference output, and its modules are its own (PythonFMU imports by name once per
    process, so a shared module name would run one FMU's code for another)."""
    slaves = {name: make_slave(name, instance_name=name).init() for name in NAMES}
    refs = {}
    for name, s in slaves.items():
        model = s.md.coSimulation.modelIdentifier
        refs[name] = read_reference(FMUS_DIR / name / f"{model}_ref.csv")
        # each instantiation imported the FMU's own modules and then forgot them by name
        assert not [m for m in sys.modules if m == name or m.startswith(name + "_")]
    for _ in range(240):  # 60 s at the default step
        for s in slaves.values():
            s.step(0.25)
    for name, s in slaves.items():
        row = refs[name][1]
        assert row["time"] == 60.0
        for col in row.dtype.names[1:]:
            np.testing.assert_allclose(float(s.get(col)), row[col], rtol=1e-9,
                                       atol=1e-12 * max(1.0, abs(row[col])), err_msg=col)


def test_coupled_fmus_change_momentum_only_by_the_environment(make_slave):
    """Environment -> CMG -> plant, Gauss-Seidel with ramps, in one process: the total
    inertial momentum changes by the integrated environmental torque, whatever the CMG."""
    env = make_slave("zpm_environment").init()
    cmg = make_slave("zpm_cmg").init()
    plant = make_slave("zpm_plant").init()
    h = 0.25
    H0 = plant.get("H_I")
    tau_I = []
    for _ in range(2400):
        s, w, wd = plant.get("sigma_BO"), plant.get("omega_BI_B"), plant.get("omega_dot_BI_B")
        env.set("sigma_BO", s)
        env.set("omega_BI_B", w)
        tau, taud = env.get("tau_env_B"), env.get("tau_env_dot_B")
        tau_I.append(to_inertial(tau, s, plant.t, M.orbit_rate))
        h_k = cmg.get("h_cmg_B")
        cmg.set("omega_BI_B", w)
        cmg.set("omega_dot_BI_B", wd)
        cmg.set("u_cmd_B", [20.0, -10.0, 5.0])
        cmg.step(h)
        plant.set("tau_env_B", tau)
        plant.set("tau_env_dot_B", taud)
        plant.set("h_cmg_B", h_k)
        plant.set("h_cmg_dot_B", cmg.get("h_cmg_dot_mean_B"))
        plant.step(h)
        env.step(h)
    s = plant.get("sigma_BO")
    tau_I.append(to_inertial(env.get("tau_env_B"), s, plant.t, M.orbit_rate))
    np.testing.assert_allclose(plant.get("h_cmg_used_B"), cmg.get("h_cmg_B"), rtol=1e-13)
    tau_I = np.array(tau_I)
    dH = h * (tau_I[1:] + tau_I[:-1]).sum(axis=0) / 2.0  # trapezoid
    np.testing.assert_allclose(plant.get("H_I") - H0, dH, rtol=1e-4)
    assert np.linalg.norm(dH) > 100.0  # the environment did change the momentum


def _drive(slave, name, rng, n):
    """n steps of 0.5 s with random inputs; returns the outputs after each step. FMUs not in
    RANDOM_INPUTS get every Real input perturbed by 5 percent of its start value."""
    out = []
    starts = {v.name: float(v.start) for v in slave.md.modelVariables
              if v.causality == "input" and v.type == "Real"}
    for _ in range(n):
        if name in RANDOM_INPUTS:
            for var, scale in RANDOM_INPUTS[name].items():
                slave.set(var, rng.uniform(-scale, scale, 3))
        else:
            for var, x0 in starts.items():
                slave.set(var, x0 * (1.0 + 0.05 * rng.uniform(-1, 1)) + 1e-6 * rng.normal())
        slave.step(0.5)
        out.append(slave.outputs())
    return out


def _same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert x.keys() == y.keys()
        for k in x:
            assert np.array_equal(np.asarray(x[k]), np.asarray(y[k])), k


@pytest.mark.parametrize("name", NAMES)
def test_state_save_restore_is_bit_exact(make_slave, name):
    s = make_slave(name).init()
    _drive(s, name, np.random.default_rng(1), 10)
    t_saved = s.t
    state = s.fmu.getFMUstate()
    first = _drive(s, name, np.random.default_rng(2), 10)
    s.fmu.setFMUstate(state)
    s.t = t_saved
    again = _drive(s, name, np.random.default_rng(2), 10)
    _same(first, again)
    # and through serialization
    blob = s.fmu.serializeFMUstate(state)
    s.fmu.freeFMUstate(state)
    state2 = s.fmu.deSerializeFMUstate(blob)
    s.fmu.setFMUstate(state2)
    s.t = t_saved
    _same(first, _drive(s, name, np.random.default_rng(2), 10))
    s.fmu.freeFMUstate(state2)


@pytest.mark.parametrize("name", NAMES)
def test_reset_and_reuse_reproduces_the_first_run(make_slave, name):
    s = make_slave(name).init()
    first = _drive(s, name, np.random.default_rng(3), 5)
    for _ in range(3):
        s.fmu.reset()
        s.init()
        _same(first, _drive(s, name, np.random.default_rng(3), 5))


def test_outputs_are_consistent_in_initialization_mode(make_slave):
    """The outputs are InitialUnknowns: read in initialization mode they follow the
    parameters and inputs set so far."""
    w0, h0 = np.array([1e-3, -2e-3, 5e-4]), np.array([100.0, 200.0, -300.0])
    p = make_slave("zpm_plant")
    p.fmu.setupExperiment(startTime=0.0)
    p.fmu.enterInitializationMode()
    p.set("omega0_BI_B", w0)
    p.set("h_cmg_B", h0)
    np.testing.assert_allclose(p.get("H_B"), np.array(M.inertia_B) @ w0 + h0, rtol=1e-14)
    np.testing.assert_allclose(p.get("omega_BI_B"), w0, rtol=1e-12)
    p.fmu.exitInitializationMode()
    c = make_slave("zpm_cmg")
    c.fmu.setupExperiment(startTime=0.0)
    c.fmu.enterInitializationMode()
    c.set("h0_cmg_B", h0)
    np.testing.assert_array_equal(c.get("h_cmg_B"), h0)
    c.fmu.exitInitializationMode()
    e = make_slave("zpm_environment")
    e.fmu.setupExperiment(startTime=0.0)
    e.fmu.enterInitializationMode()
    e.set("v_d_B", [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(e.get("tau_dist_B"), np.zeros(3))  # profile is 0 at t0
    e.set("sigma_BO", [0.1, 0.2, 0.3])
    from zpm_models.environment import EnvironmentModel

    ref = EnvironmentModel.from_mission(M).gravity_gradient_B(np.array([0.1, 0.2, 0.3]))
    np.testing.assert_allclose(e.get("tau_gg_B"), ref, rtol=1e-12)
    e.fmu.exitInitializationMode()


# ---------------------------------------------------------------------- bad values
def _assert_refused(s, *fragments):
    before = s.outputs()
    with pytest.raises(FMICallException) as exc:
        s.fmu.doStep(s.t, 0.5)
    assert exc.value.status == FMI2_DISCARD
    log = "\n".join(s.errors())
    for f in fragments:
        assert f in log, (f, log)
    after = s.outputs()
    for k in before:  # state and outputs untouched, nothing NaN
        assert np.array_equal(np.asarray(before[k]), np.asarray(after[k])), k
        assert np.all(np.isfinite(np.asarray(after[k], dtype=float))), k


@pytest.mark.parametrize(("name", "var"), [("zpm_plant", "tau_env_B[2]"),
                                           ("zpm_plant", "h_cmg_dot_B[1]"),
                                           ("zpm_environment", "sigma_BO[3]"),
                                           ("zpm_cmg", "u_cmd_B[1]")])
@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_input_is_refused_and_logged(make_slave, name, var, bad):
    s = make_slave(name).init()
    s.step(0.5)
    s.set(var, bad)
    assert any(var in m and repr(bad) in m for m in s.errors())
    _assert_refused(s, var, repr(bad))
    s.set(var, 1e-3)  # a valid value clears the error
    s.step(0.5)


@pytest.mark.parametrize("name", NAMES)
def test_every_fmu_refuses_a_nan_in_each_input(make_slave, name):
    s = make_slave(name).init()
    inputs = [v for v in s.md.modelVariables if v.causality == "input" and v.type == "Real"]
    assert inputs
    for v in inputs:
        s.set(v.name, float("nan"))
        _assert_refused(s, v.name, "nan")
        s.set(v.name, float(v.start))
        s.messages.clear()
    s.step(0.5)


@pytest.mark.parametrize(("name", "var", "value", "fragment"), [
    ("zpm_plant", "tau_env_B", [1e308, 1e308, 0.0], "not finite"),
    ("zpm_environment", "sigma_BO", [1e200, 0.0, 0.0], "not finite"),
])
def test_finite_inputs_that_overflow_are_refused(make_slave, name, var, value, fragment):
    s = make_slave(name).init()
    s.step(0.5)
    s.messages.clear()
    before = s.outputs()
    s.set(var, value)
    if name == "zpm_environment":  # direct feedthrough: the last valid outputs stay
        for k, x in s.outputs().items():
            assert np.array_equal(np.asarray(x), np.asarray(before[k])), k
    _assert_refused(s, fragment)


@pytest.mark.parametrize(("name", "var", "value"), [
    ("zpm_plant", "orbit_rate", -1e-3), ("zpm_plant", "J_B[2,2]", 0.0),
    ("zpm_plant", "max_internal_step", 0.0), ("zpm_plant", "omega0_BI_B[1]", 3.0),
    ("zpm_environment", "inclination", 4.0), ("zpm_environment", "density", -1.0),
    ("zpm_environment", "earth_mu", 0.0),
    ("zpm_cmg", "hdot_max", 0.0), ("zpm_cmg", "h_max", -5.0),
])
def test_parameter_out_of_range_is_refused_and_logged(make_slave, name, var, value):
    s = make_slave(name).init(**{var: value})
    _assert_refused(s, var, repr(value), "rejected")


@pytest.mark.parametrize(("name", "values", "fragment"), [
    ("zpm_plant", {"J_B[1,2]": 4e7}, "positive definite"),
    ("zpm_plant", {"J_B[1,1]": 1e6, "J_B[1,2]": 0.0, "J_B[1,3]": 0.0, "J_B[2,3]": 0.0},
     "J1 + J2 >= J3"),
    ("zpm_environment", {"tf": -1.0}, "tf = -1.0"),
    ("zpm_cmg", {"h0_cmg_B": [20000.0, 0.0, 0.0]}, "h0_cmg_B"),
])
def test_inconsistent_parameters_are_refused(make_slave, name, values, fragment):
    s = make_slave(name).init(**values)
    _assert_refused(s, fragment)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("h", [0.0, -0.25, float("nan")])
def test_non_positive_step_size_is_refused(make_slave, name, h):
    s = make_slave(name).init()
    with pytest.raises(FMICallException) as exc:
        s.fmu.doStep(0.0, h)
    assert exc.value.status == FMI2_DISCARD
    assert any("step_size" in m and repr(h) in m for m in s.errors())
    s.step(0.25)  # the instance is still usable


@pytest.mark.parametrize("name", NAMES)
def test_parameter_change_after_initialization_is_refused(make_slave, name):
    s = make_slave(name).init()
    par = next(v.name for v in s.md.modelVariables
               if v.causality == "parameter" and v.type == "Real")
    s.set(par, 1.0)
    _assert_refused(s, par, "after initialization")


def test_step_from_the_wrong_time_is_refused(make_slave):
    s = make_slave("zpm_plant").init()
    with pytest.raises(FMICallException):
        s.fmu.doStep(10.0, 0.5)
    assert any("does not match" in m for m in s.errors())


# ---------------------------------------------------------------------- value references
def _unknown_refs(s):
    n = len(s.md.modelVariables)
    return [n, n + 7, 2**31 - 1, 2**32 - 1]  # 2**32-1 reached Python as -1, the last variable


FMI2_ERROR = 3


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("kind", ["Real", "Integer", "Boolean", "String"])
def test_unknown_value_references_are_errors_in_get_and_set(make_slave, name, kind):
    """Every unknown reference, for every type, in get and in set: the call returns
    fmi2Error (the PythonFMU shim checks them against the modelDescription before PythonFMU,
    which hands 2**32-1 to Python as -1, the last variable) with a message naming it;
    nothing is stored and the instance goes on."""
    s = make_slave(name).init()
    before = s.outputs()
    get = getattr(s.fmu, f"get{kind}")
    put = getattr(s.fmu, f"set{kind}")
    value = {"Real": 1.0, "Integer": 1, "Boolean": True, "String": "x"}[kind]
    for vr in _unknown_refs(s):
        for call, op in ((lambda vr=vr: get([vr]), "get"),
                         (lambda vr=vr: put([vr], [value]), "set")):
            s.messages.clear()
            with pytest.raises(FMICallException) as exc:
                call()
            assert exc.value.status == FMI2_ERROR
            assert any(f"{op}{kind}: unknown value reference {vr}" in m
                       for m in s.errors()), (vr, s.errors())
    for k, x in s.outputs().items():
        assert np.array_equal(np.asarray(x), np.asarray(before[k])), k
    s.step(0.25)


@pytest.mark.parametrize("name", NAMES)
def test_a_reference_of_another_type_is_an_error(make_slave, name):
    s = make_slave(name).init()
    real = next(v for v in s.md.modelVariables if v.type == "Real")
    for call, kind in ((s.fmu.getInteger, "Integer"), (s.fmu.getBoolean, "Boolean")):
        with pytest.raises(FMICallException) as exc:
            call([real.valueReference])
        assert exc.value.status == FMI2_ERROR
        assert any(f"value reference {real.valueReference} is a Real variable, not {kind}"
                   in m for m in s.errors()), s.errors()


@pytest.mark.parametrize("name", NAMES)
def test_the_slave_class_checks_value_references_too(built_fmus, extracted, name):
    """Without the shim (the Python backend, the win64 binary) ZpmSlave checks them: an
    unknown or mistyped reference reads a neutral value, is not stored, is logged as an
    error naming it, and the next doStep is refused (PythonFMU 0.7 cannot return
    fmi2Error from Python)."""
    from cosim.python_backend import PythonSlave

    md = read_model_description(str(built_fmus[name]))
    logged = []
    s = PythonSlave(extracted[name], md.coSimulation.modelIdentifier, "py",
                    logger=lambda env, inst, status, cat, msg: logged.append((status, msg)))
    obj = s.obj
    obj.setup_experiment(0.0)
    obj.enter_initialization_mode()
    obj.exit_initialization_mode()
    n = len(md.modelVariables)
    real = next(v.valueReference for v in md.modelVariables if v.type == "Real")
    assert obj.get_real([-1]) == [0.0]  # 2**32-1, as PythonFMU passes it on
    assert obj.get_integer([n]) == [0]
    assert obj.get_boolean([real]) == [False]
    assert obj.get_string([0]) == [""]
    obj.set_real([-1], [1.0])
    assert obj.do_step(0.0, 0.25) is False
    errors = [m.decode() for st, m in logged if st >= FMI2_ERROR]
    for fragment in ("getReal: unknown value reference 4294967295",
                     f"getInteger: unknown value reference {n}",
                     f"getBoolean: value reference {real} is", "getString: value reference 0",
                     "setReal: unknown value reference 4294967295"):
        assert any(fragment in m for m in errors), (fragment, errors)


# ---------------------------------------------------------------------- crafted FMU states
def _crafted(s, edit):
    """Serialize the instance's state, edit the decoded JSON, deserialize and set it."""
    import json

    state = s.fmu.getFMUstate()
    data = json.loads(bytes(s.fmu.serializeFMUstate(state)).decode())
    s.fmu.freeFMUstate(state)
    blob = edit(data)
    raw = blob if isinstance(blob, bytes) else json.dumps(blob).encode()
    s.fmu.setFMUstate(s.fmu.deSerializeFMUstate(raw))


@pytest.mark.parametrize(("edit", "fragment"), [
    (lambda d: {**d, "extra": {**d["extra"], "log": 1}}, "extra: expected the keys"),
    (lambda d: {**d, "step": 1}, "expected the keys"),
    (lambda d: {**d, "v": d["v"][:-1]}, "v: expected a list"),
    (lambda d: {**d, "v": ["1.0", *d["v"][1:]]}, "expected a finite Real"),
    (lambda d: {**d, "v": [float("nan"), *d["v"][1:]]}, "expected a finite Real"),
    (lambda d: {**d, "time": float("inf")}, "time: expected a finite Real"),
    (lambda d: {**d, "initialized": 1}, "initialized: expected a Boolean"),
    (lambda d: {**d, "errors": {"x": 1}}, "errors: expected a table"),
    (lambda d: [1, 2], "expected the keys"),
    (lambda d: b"\xff not json", "not a serialized state"),
])
def test_a_crafted_fmu_state_is_refused_and_the_instance_survives(make_slave, edit, fragment):
    """fmi2SetFMUstate restores only the declared state, validated: a crafted state (an
    attribute such as ``log``, a missing value, a string or NaN for a Real, garbage bytes)
    is refused with a message, state and outputs are kept, and the instance keeps working
    (setting ``log`` used to make the next call fatal)."""
    s = make_slave("zpm_plant").init()
    s.step(0.5)
    s.messages.clear()
    before = s.outputs()
    _crafted(s, edit)
    assert any("setFMUstate: invalid state refused" in m and fragment in m
               for m in s.errors()), s.errors()
    _assert_refused(s, "setFMUstate")
    for k, x in s.outputs().items():
        assert np.array_equal(np.asarray(x), np.asarray(before[k])), k
    _crafted(s, lambda d: {**d, "errors": {}})  # a valid state clears the refusal
    s.step(0.5)


def test_every_fmu_state_attribute_is_restored_with_its_type(make_slave):
    """A state whose STATE_ATTRS entry has the wrong type (a list for a number) is refused."""
    s = make_slave("zpm_cmg").init()
    _crafted(s, lambda d: {**d, "extra": {**d["extra"], "_hmax": [1.0]}})
    assert any("_hmax: expected a finite Real" in m for m in s.errors()), s.errors()


# ---------------------------------------------------------------------- build tool
def test_colliding_module_names_are_refused(tmp_path):
    a = load_spec(FMUS_DIR / "zpm_plant")
    b = FmuSpec(folder=tmp_path / "other", script=a.script)
    with pytest.raises(BuildError, match="zpm_plant"):
        check_unique([a, b])
    c = FmuSpec(folder=tmp_path / "third", script="zpm_plant_x.py")  # zpm_plant_ prefix
    with pytest.raises(BuildError, match="prefix"):
        check_unique([a, c])


def test_bundled_fmus_hold_only_their_own_module_names(built_fmus):
    tops = {}
    for name, path in built_fmus.items():
        with zipfile.ZipFile(path) as zf:
            tops[name] = {n.split("/")[1].removesuffix(".py") for n in zf.namelist()
                          if n.startswith("resources/") and n.count("/") >= 1}
            tops[name] -= {"pythonfmu", "slavemodule.txt"}
            src = zf.read(f"resources/{name}.py").decode()
            assert "zpm_models" not in src and "fmu_common" not in src
        assert all(t == name or t.startswith(name + "_") for t in tops[name]), tops[name]
    names = list(tops)
    for i, x in enumerate(names):
        for y in names[i + 1:]:
            assert not tops[x] & tops[y]


def test_shared_interface_module_is_bundled_under_each_fmus_name(built_fmus, tmp_path):
    """ZpmCmg and ZpmDgcmg share fmus/_common/cmg_interface.py (the input extrapolation),
    each its own renamed copy; a missing or misnamed shared module is refused."""
    for name in ("zpm_cmg", "zpm_dgcmg"):
        with zipfile.ZipFile(built_fmus[name]) as zf:
            src = zf.read(f"resources/{name}.py").decode()
            assert f"from {name}_cmg_interface import input_curvature" in src
            assert f"resources/{name}_cmg_interface.py" in zf.namelist()
    folder = tmp_path / "fmus" / "zpm_x"
    folder.mkdir(parents=True)
    (folder / "zpm_x.py").write_text("")
    for shared, what in (("nope", "not found"), ("Bad-Name", "must be a module name"),
                         ("fmu_common", "other than fmu_common")):
        (folder / "fmu.toml").write_text(f'[fmu]\nscript = "zpm_x.py"\nshared = ["{shared}"]\n')
        with pytest.raises(BuildError, match=f"shared module .*{what}"):
            load_spec(folder)


def _fake_fmu(tmp_path: Path, models: list[str], data: list[str]) -> tuple[FmuSpec, Path]:
    """A tiny FMU that reads a bundled data file and uses a bundled model module."""
    mdir = tmp_path / "models"
    (mdir / "data").mkdir(parents=True)
    (mdir / "gain.py").write_text("from .helper import twice\nK = twice(21.0)\n")
    (mdir / "helper.py").write_text("def twice(x):\n    return 2.0 * x\n")
    (mdir / "data" / "offset.txt").write_text("0.5\n")
    folder = tmp_path / "zpm_probe"
    folder.mkdir()
    (folder / "zpm_probe.py").write_text('''
from pathlib import Path
from fmu_common import ZpmSlave
import zpm_models.gain as gain

# module-level I/O next to a bundled module: safe only because ZpmSlave makes every
# instantiation import the FMU's modules afresh from its own resources folder
OFFSET = float((Path(gain.__file__).parent / "data" / "offset.txt").read_text())


class ZpmProbe(ZpmSlave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        offset = float(self.data_path("offset.txt").read_text())
        self.vr_mode = self.integer("mode", "parameter", 1, "strategy 0, 1 or 2", lo=0, hi=2)
        self.vr_neg = self.boolean("negate", "parameter", False, "negate y")
        self.vr_y = self.real("y", "output", 0.0, "1", "K + offset + mode", depends=())
        self.vr_on = self.boolean("positive", "output", False, "y > 0", depends=())
        self._offset = offset

    def initialize(self):
        assert self._offset == OFFSET
        y = gain.K + self._offset + self._v[self.vr_mode]
        self._v[self.vr_y] = -y if self._v[self.vr_neg] else y
        self._v[self.vr_on] = self._v[self.vr_y] > 0

    def step(self, t, h):
        pass
''')
    (folder / "fmu.toml").write_text(
        f'[fmu]\nscript = "zpm_probe.py"\nmodels = {models!r}\ndata = {data!r}\n')
    return load_spec(folder), mdir


def test_build_bundles_extra_modules_and_data_files(tmp_path):
    """Bundled modules and data; also simulated repeatedly in one process (each fmpy run
    extracts to a fresh folder and deletes it: data must be found through the instance's
    resources, ZpmSlave.data_path)."""
    spec, mdir = _fake_fmu(tmp_path, ["gain", "helper"], ["*.txt"])
    fmu = build_fmu(spec, tmp_path / "out", models_dir=mdir)
    with zipfile.ZipFile(fmu) as zf:
        assert "resources/zpm_probe_models/data/offset.txt" in zf.namelist()
    assert validate_fmu(str(fmu)) == []
    res = simulate_fmu(str(fmu), stop_time=1.0, output_interval=0.5)
    assert res["y"][-1] == 43.5 and res["positive"][-1]
    res = simulate_fmu(str(fmu), stop_time=1.0, output_interval=0.5,
                       start_values={"mode": 2, "negate": True})
    assert res["y"][-1] == -44.5 and not res["positive"][-1]
    # fmpy ends a run at the last successful time when doStep discards (PythonFMU sets the
    # fmi2Terminated status): the run stops at t = 0 with the error logged
    messages = []
    res = simulate_fmu(str(fmu), stop_time=1.0, output_interval=0.5, start_values={"mode": 3},
                       debug_logging=True, logger=lambda *a: messages.append(a[-1].decode()))
    assert res["time"].max() == 0.0
    assert any("mode = 3 rejected" in m for m in messages), messages


def test_build_refuses_a_module_that_is_not_bundled(tmp_path):
    spec, mdir = _fake_fmu(tmp_path, ["gain"], [])
    with pytest.raises(BuildError, match=r"\.helper"):
        stage(spec, tmp_path / "stage", mdir)


# ---------------------------------------------------------------------- coupling accuracy
def _u_cmd(t):
    return np.array([3.0 * np.sin(2e-3 * t), -2.0 * np.cos(3e-3 * t), 1.5 * np.sin(1e-3 * t + 1)])


def _u_cmd_dot(t):
    return np.array([6e-3 * np.cos(2e-3 * t), 6e-3 * np.sin(3e-3 * t),
                     1.5e-3 * np.cos(1e-3 * t + 1)])


def _cosimulate(make_slave, h, T, ramps=True):
    """The docs/fmus.md scheme with a prescribed smooth command (no limit reached)."""
    env = make_slave("zpm_environment").init()
    cmg = make_slave("zpm_cmg").init()
    plant = make_slave("zpm_plant").init()
    z = np.zeros(3)
    for k in range(round(T / h)):
        t = k * h
        s, w, wd = plant.get("sigma_BO"), plant.get("omega_BI_B"), plant.get("omega_dot_BI_B")
        env.set("sigma_BO", s)
        env.set("omega_BI_B", w)
        tau, taud = env.get("tau_env_B"), env.get("tau_env_dot_B")
        h_k = cmg.get("h_cmg_B")
        cmg.set("omega_BI_B", w)
        cmg.set("omega_dot_BI_B", wd if ramps else z)
        cmg.set("u_cmd_B", _u_cmd(t))
        cmg.set("u_cmd_dot_B", _u_cmd_dot(t) if ramps else z)
        cmg.step(h)
        plant.set("tau_env_B", tau)
        plant.set("tau_env_dot_B", taud if ramps else z)
        plant.set("h_cmg_B", h_k)
        plant.set("h_cmg_dot_B", cmg.get("h_cmg_dot_mean_B"))
        plant.step(h)
        env.step(h)
    return cmg.get("h_cmg_B"), plant.get("sigma_BO")


def test_coupled_fmus_converge_at_second_order_to_the_monolithic_solution(make_slave):
    """Eq. 2-4 with the environment torque solved monolithically (DOP853, rtol 1e-12) against
    the co-simulation: with the rate outputs used as ramps the error in h_cmg_B falls by 4
    per halving of h (measured: 2.5e-3, 6.4e-4, 1.6e-4 Nms at h = 1, 0.5, 0.25 s over
    1200 s); holding the inputs instead is first order (0.41 Nms at 0.25 s)."""
    from scipy.integrate import solve_ivp

    from zpm_models.dynamics import rhs_full
    from zpm_models.environment import EnvironmentModel

    env_m = EnvironmentModel.from_mission(M)
    J = np.array(M.inertia_B)
    b = M.boundary
    T = 600.0
    x0 = np.concatenate((b.sigma0_BO, b.omega0_BI_B, b.h0_cmg_B))
    sol = solve_ivp(lambda t, x: rhs_full(x, _u_cmd(t), env_m.total_B(x[:3], t), J,
                                          M.orbit_rate),
                    (0.0, T), x0, method="DOP853", rtol=1e-12, atol=1e-12, max_step=10.0)
    h_ref = sol.y[6:, -1]
    err = {}
    for h in (1.0, 0.5):
        hc, _ = _cosimulate(make_slave, h, T)
        err[h] = float(np.linalg.norm(hc - h_ref))
    assert err[1.0] < 5e-3
    assert 3.5 < err[1.0] / err[0.5] < 4.5, err
    hc_hold, _ = _cosimulate(make_slave, 1.0, T, ramps=False)
    assert np.linalg.norm(hc_hold - h_ref) > 30 * err[1.0]


def test_fmus_run_without_the_project_installed(built_fmus, tmp_path):
    """In a fresh interpreter whose zpm_models and cosim cannot be imported (the editable
    install's finder removed), every FMU still runs: it bundles what it needs."""
    import json
    import subprocess

    code = """
import json, sys
sys.meta_path = [f for f in sys.meta_path if "editable" not in repr(f).lower()]
root = sys.argv[2]
sys.path = [p for p in sys.path if p not in ("", ".", root, root + "/src")]
for mod in ("zpm_models", "cosim"):
    try:
        __import__(mod)
    except ImportError:
        pass
    else:
        raise SystemExit(f"{mod} is importable: the test proves nothing")
from fmpy import simulate_fmu
out = {}
for name, path in json.loads(sys.argv[1]).items():
    res = simulate_fmu(path, stop_time=5.0, output_interval=0.25)
    out[name] = float(res[res.dtype.names[1]][-1])
assert not any(m == "zpm_models" or m.startswith("zpm_models.") for m in sys.modules)
print(json.dumps(out))
"""
    paths = {n: str(p) for n, p in built_fmus.items()}
    root = str(FMUS_DIR.parent)
    proc = subprocess.run([sys.executable, "-c", code, json.dumps(paths), root], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert set(out) == set(built_fmus)
    assert all(np.isfinite(x) for x in out.values())
