"""The co-simulation of the four FMUs against the monolithic truth model (Section 4.1)."""

import copy
import ctypes
import dataclasses
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi2 import fmi2Error, fmi2Warning

from cosim import slaves
from cosim.master import CosimError, Master
from cosim.scenario import load_scenario
from cosim.slaves import FmuLog
from cosim.ssp import Connection, SSPError
from cosim.zpm_system import RECORD, zpm_system
from zpm_models.guidance import Strategy
from zpm_models.mrp import principal_angle_between

SC = load_scenario("4.1")
STEP = 1.0  # [s] the step that meets the accuracy below


def run(case, nominal, fmu_dir, h, record=RECORD, every=20):
    system = zpm_system(case, nominal, fmu_dir=fmu_dir, step_size=h)
    with Master(system) as m:
        m.initialize()
        return m.run(record=record, record_every=every)


def final_state(res):
    return (res.vector("plant", "sigma_BO")[-1], res.vector("plant", "omega_BI_B")[-1],
            res.vector("cmg", "h_cmg_B")[-1])


@pytest.fixture(scope="module")
def fmu_dir(built_fmus):
    return built_fmus["zpm_plant"].parent


@pytest.fixture(scope="module")
def cosim_41(nominal, fmu_dir):
    return {s: run(SC.case(s), nominal, fmu_dir, STEP) for s in Strategy}


@pytest.mark.parametrize("strategy", list(Strategy))
def test_terminal_state_matches_truth(cosim_41, truth_41, strategy):
    s, w, h = final_state(cosim_41[strategy])
    x = truth_41[strategy].series["x"][-1]
    assert np.linalg.norm(h - x[6:9]) < 1.0
    assert np.degrees(principal_angle_between(s, x[0:3])) < 1e-3
    assert np.linalg.norm(w - x[3:6]) < 1e-7


def test_traditional_keeps_momentum_error_eq12(cosim_41):
    dH = np.linalg.norm(cosim_41[Strategy.TRADITIONAL].vector("guidance", "delta_H_O"), axis=1)
    assert np.all(np.abs(dH - 4500.0) <= 1.0), (dH.min(), dH.max())


def test_rtac_eliminates_the_error(cosim_41, nominal):
    _, _, h = final_state(cosim_41[Strategy.RTAC])
    assert np.linalg.norm(h - nominal.sample(6000.0).h_cmg_B) < 2.0


def test_results_converge_as_the_step_shrinks(truth_41, nominal, fmu_dir):
    """Second order in the step. At h = 1 s a higher-order term of opposite sign still
    competes (errors -0.25, +0.10, +0.026 Nms along the same direction at h = 1, 0.5,
    0.25 s), so the order is measured where the expansion holds: h = 0.5 -> 0.25 s."""
    x = truth_41[Strategy.RTAC].series["x"][-1]
    rec = ["cmg.h_cmg_B", "plant.sigma_BO", "plant.omega_BI_B"]
    err = [np.linalg.norm(final_state(run(SC.case("rtac"), nominal, fmu_dir, h, record=rec,
                                          every=10**6))[2] - x[6:9])
           for h in (STEP / 2, STEP / 4)]
    order = np.log2(err[0] / err[1])
    assert order > 1.7, err  # about second order, not the first of a ZOH
    _docs_quote_the_rtac_errors(err[0], err[1])


def _docs_quote_the_rtac_errors(err_half: float, err_quarter: float) -> None:
    """docs/fmus.md (accuracy table, RTAC at h = 0.5 s) and docs/interop.md (our master's
    row: 0.5 s, and 0.25 s) quote these two errors."""
    import re

    from zpm_doc_numbers import within_last_digit

    docs = Path(__file__).resolve().parents[1] / "docs"
    fmus = re.search(r"^\| 0\.5 s \| [\d.]+ Nms \| [\d.]+ Nms \| ([\d.]+) Nms \|$",
                     (docs / "fmus.md").read_text(), flags=re.M)
    assert fmus, "docs/fmus.md: the accuracy table moved; update this test with it"
    assert within_last_digit(fmus.group(1), err_half), (fmus.group(1), err_half)
    ours = re.search(r"^\| our master \| RTAC \| 6000 s \| [^|]+ \| ([\d.]+) / [^(]+\(0\.25 s: "
                     r"≈ ([\d.]+)\) \|$", (docs / "interop.md").read_text(), flags=re.M)
    assert ours, "docs/interop.md: our master's row moved; update this test with it"
    assert within_last_digit(ours.group(1), err_half), (ours.group(1), err_half)
    assert within_last_digit(ours.group(2), err_quarter), (ours.group(2), err_quarter)


def test_communication_points_on_an_integer_grid(cosim_41):
    t = cosim_41[Strategy.RTAC].time
    assert t[-1] == 6000.0
    np.testing.assert_array_equal(t, np.arange(t.size) * (20 * STEP))


def test_unknown_variable_is_an_error_naming_the_connection(nominal, fmu_dir):
    system = zpm_system(SC.case("rtac"), nominal, fmu_dir=fmu_dir)
    system.connections[0] = dataclasses.replace(system.connections[0],
                                                start_connector="sigma_XY[1]")
    with pytest.raises(SSPError, match=r"plant.sigma_XY\[1\] -> environment.sigma_BO\[1\]"):
        Master(system)


def test_unconnected_input_is_an_error(nominal, fmu_dir):
    system = zpm_system(SC.case("rtac"), nominal, fmu_dir=fmu_dir)
    system.connections = [c for c in system.connections if c.end_connector != "tau_env_B[2]"]
    with pytest.raises(SSPError, match=r"plant.*tau_env_B\[2\].*not connected"):
        Master(system)


def test_type_mismatch_and_double_feed_are_errors(nominal, fmu_dir):
    system = zpm_system(SC.case("rtac"), nominal, fmu_dir=fmu_dir)
    system.connections.append(Connection("cmg", "envelope_active", "plant", "tau_env_B[1]"))
    with pytest.raises(SSPError, match=r"type mismatch|already fed"):
        Master(system)


def test_algebraic_loop_is_detected(nominal, fmu_dir):
    system = zpm_system(SC.case("rtac"), nominal, fmu_dir=fmu_dir)
    # guidance -> environment -> guidance through feedthrough outputs only
    system.connections = [c for c in system.connections
                          if not (c.end_element == "environment" and c.end_connector ==
                                  "sigma_BO[1]")]
    system.connections.append(Connection("guidance", "sigma_hat_BO[1]", "environment",
                                         "sigma_BO[1]"))
    system.connections = [c for c in system.connections
                          if not (c.end_element == "guidance" and c.end_connector ==
                                  "h_cmg_dot_B[1]")]
    # (an input of the same unit, N.m: the wiring refuses a unit mismatch first)
    system.connections.append(Connection("environment", "tau_env_B[1]", "guidance",
                                         "h_cmg_dot_B[1]"))
    with pytest.raises(SSPError, match="algebraic loop"):
        Master(system)


def test_bad_parameter_error_names_component_variable_and_time(nominal, fmu_dir):
    system = zpm_system(SC.case("rtac"), nominal, fmu_dir=fmu_dir)
    system.component("cmg").parameters["h_max"] = -5.0
    with Master(system) as m, pytest.raises(CosimError, match=r"cmg.*h_max.*-5"):
        m.initialize()
        m.run(stop_time=10.0, step_size=1.0)


def test_master_reuses_instances_after_reset(nominal, fmu_dir):
    case = SC.case("ltac")
    system = zpm_system(case, nominal, fmu_dir=fmu_dir, step_size=1.0)
    with Master(system) as m:
        m.initialize()
        a = m.run(stop_time=200.0, record=["cmg.h_cmg_B"], record_every=50)
        m.initialize()
        b = m.run(stop_time=200.0, record=["cmg.h_cmg_B"], record_every=50)
    np.testing.assert_array_equal(a.vector("cmg", "h_cmg_B"), b.vector("cmg", "h_cmg_B"))


def test_an_fmu_error_is_known_by_its_log_status_not_by_its_words():
    """PythonFMU's setters return fmi2OK even when they refuse a value, so the status of
    the log message is the signal; a warning that happens to say "rejected" is not."""
    log = FmuLog()
    log(None, None, fmi2Warning, b"logStatusWarning", b"an old value was rejected")
    assert log.errors == []
    log(None, None, fmi2Error, b"logStatusError", b"x is a fixed parameter")
    assert log.errors == ["x is a fixed parameter"]


def test_a_refused_set_without_the_word_rejected_is_an_error(nominal, fmu_dir):
    """Changing a fixed parameter after initialization: the FMU logs an error status with a
    message that does not say "rejected" (missed by the master before)."""
    system = zpm_system(SC.case("rtac"), nominal, fmu_dir=fmu_dir)
    with Master(system) as m:
        m.initialize()
        plant = m.comps["plant"]
        vr = plant.variables["orbit_rate"].valueReference
        with pytest.raises(CosimError, match=r"plant at t = 0 s: orbit_rate is a fixed "
                                             r"parameter.*after initialization"):
            slaves.set_values(plant, [vr], [2e-3], "Real", 0.0, "orbit_rate")


@pytest.mark.parametrize("backend", ["fmi", "python"])
def test_raw_transfers_keep_every_variable_type(nominal, fmu_dir, backend):
    """The stepping's raw calls (ctypes buffers) set and get Integer and Boolean variables
    with their own FMI functions on both backends (the Python backend once sent them all
    through set_real)."""
    system = zpm_system(SC.case("rtac"), nominal, fmu_dir=fmu_dir)
    cases = [("guidance", "strategy", "Integer", ctypes.c_int, 1),
             ("plant", "quadratic_cmg_ramp", "Boolean", ctypes.c_int, 0),
             ("environment", "rotating_atmosphere", "Boolean", ctypes.c_int, 0),
             ("cmg", "extrapolation_order", "Integer", ctypes.c_int, 1),
             ("plant", "orbit_rate", "Real", ctypes.c_double, 1.25e-3)]
    with Master(system, backend=backend) as m:
        m._instantiate()
        got = {}
        for comp_name, var, typ, ctype, value in cases:
            comp = m.comps[comp_name]
            s = comp.slave
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
            vr = (ctypes.c_uint * 1)(comp.variables[var].valueReference)
            assert getattr(s.dll, f"fmi2Set{typ}")(s.component, vr, 1, (ctype * 1)(value)) == 0
            out = (ctype * 1)()
            assert getattr(s.dll, f"fmi2Get{typ}")(s.component, vr, 1, out) == 0
            got[var] = out[0]
            assert comp.log.errors == [], comp.log.errors
    assert got == {var: value for _, var, _, _, value in cases}


def _guidance_with_another_nominal(fmu_dir, dest):
    """A copy of the four FMUs whose guidance carries a (valid) nominal with other data."""
    import io
    import json
    import shutil
    import zipfile

    from zpm_models.nominal import content_hash

    dest.mkdir()
    for f in fmu_dir.glob("*.fmu"):
        shutil.copy(f, dest / f.name)
    src = fmu_dir / "ZpmGuidance.fmu"
    with zipfile.ZipFile(src) as z:
        member = next(n for n in z.namelist() if n.endswith(".npz"))
        with np.load(io.BytesIO(z.read(member))) as f:
            arrays = {k: f[k] for k in f.files}
        entries = {n: z.read(n) for n in z.namelist() if n != member}
    meta = json.loads(str(arrays.pop("metadata_json")))
    arrays["H_O"] = arrays["H_O"] + 1e-9  # a different plan, still a valid file
    meta["content_hash"] = content_hash(arrays)
    buf = io.BytesIO()
    np.savez(buf, metadata_json=np.array(json.dumps(meta)), **arrays)
    with zipfile.ZipFile(dest / "ZpmGuidance.fmu", "w") as z:
        for n, data in entries.items():
            z.writestr(n, data)
        z.writestr(member, buf.getvalue())
    return meta["content_hash"]


def test_the_runner_uses_and_records_the_nominal_the_guidance_fmu_carries(nominal, fmu_dir,
                                                                           tmp_path):
    from cosim.run import CampaignRunner, CosimRunner

    other = _guidance_with_another_nominal(fmu_dir, tmp_path / "fmus")
    assert other != nominal.metadata["content_hash"]
    runner = CosimRunner(tmp_path / "fmus")
    assert runner.nominal.metadata["content_hash"] == other
    assert np.array_equal(runner.nominal.sample(100.0).H_O, nominal.sample(100.0).H_O + 1e-9)
    camp = CampaignRunner(step_size=2.0, fmu_dir=str(tmp_path / "fmus"))
    camp.setup()
    try:
        assert camp.nominal_version.startswith(f"{other}/mission=")
        assert camp.nominal_version.endswith("/h=2")
    finally:
        camp.close()
    # a nominal from a file is flown by its path (issue 14); one without a path must be the
    # FMU's own
    assert CosimRunner(tmp_path / "fmus", nominal=nominal).nominal is nominal
    in_memory = copy.copy(nominal)
    in_memory.path = None
    with pytest.raises(ValueError, match=r"nominal: .*not that of the nominal the guidance "
                                         r"FMU .* carries"):
        CosimRunner(tmp_path / "fmus", nominal=in_memory)


def test_a_step_that_does_not_fit_the_interval_is_refused_naming_it(nominal, fmu_dir):
    system = zpm_system(SC.case("rtac"), nominal, fmu_dir=fmu_dir)
    with Master(system) as m:
        with pytest.raises(SSPError, match=r"7\.0 s is not a whole number of steps of 0\.3 s"):
            m.run(stop_time=7.0, step_size=0.3)
        with pytest.raises(SSPError, match=r"step_size = -1\.0 s: must be positive"):
            m.run(stop_time=7.0, step_size=-1.0)
        assert m.run(stop_time=7.0, step_size=0.5, record=["plant.sigma_BO"]).time[-1] == 7.0


def test_the_master_is_split_by_concern_into_short_functions():
    """Master (life cycle) stays under 200 lines; no function of the master's modules, the
    runner or the backends is longer than 80 lines."""
    import ast
    from pathlib import Path

    import cosim

    root = Path(cosim.__file__).parent
    files = ["master.py", "wiring.py", "slaves.py", "stepping.py", "recording.py",
             "python_backend.py", "signals.py", "run.py", "third_party.py"]
    long = []
    for name in files:
        for node in ast.walk(ast.parse((root / name).read_text())):
            if not isinstance(node, ast.FunctionDef | ast.ClassDef):
                continue
            n = node.end_lineno - node.lineno + 1
            if isinstance(node, ast.FunctionDef) and n > 80:
                long.append(f"{name}:{node.name} ({n} lines)")
            if isinstance(node, ast.ClassDef) and node.name == "Master":
                assert n < 200, n
    assert long == []
