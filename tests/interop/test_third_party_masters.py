"""The exported .ssp under masters we did not write: fmpy.ssp and libcosim (libcosimpy).

Both are non-iterative Jacobi masters with held inputs (cosim/third_party.py): every FMU
steps from the values of the previous communication point, so the direct-feedthrough
chains (plant -> environment -> plant, plant -> guidance -> CMG) lag one step and our
``after-step`` connection (the CMG's mean rate into the plant) is taken as a point value.
The rate inputs stay connected, but they carry the lagged values, and the scheme is first
order: the terminal errors halve with the step. Measured against the truth model (Section
4.1, docs/interop.md "Third-party masters"), terminal |h_c - h_c,truth| [Nms] and attitude
[deg]:

    master    strategy     T      h = 1 s          h = 0.5 s
    libcosim  RTAC         6000  129.7  / 0.0143   65.8 / 0.0070
    fmpy.ssp  RTAC         6000  129.7  / 0.0143
    libcosim  RTAC          600   26.8  / 0.038    12.1 / 0.020
    fmpy.ssp  RTAC          600  119.8  / 0.045    55.6 / 0.024
    libcosim  traditional  6000  153.0  / 0.0098
    fmpy.ssp  traditional  6000  150.1  / 0.0098
    libcosim  traditional   600   22.6  / 0.0109   11.4 / 0.0055
    fmpy.ssp  traditional   600   21.7  / 0.0126   10.9 / 0.0063

(our master: 0.09-0.15 Nms / 2.4e-4 deg at h = 1 s, second order). fmpy.ssp is worse early on
because every connector starts at 0.0: for one step the environment and the guidance see
sigma = omega = 0 and the plant no torque (with the start compensation of
``fmpy_start_compensation``; without it the total momentum starts 6.5e3 Nms short). Under
RTAC the guidance removes that momentum error by t = 6000 s and the two masters agree.

The tolerances are first-order bounds ``C h`` with ``C`` the measured error per second of
step (the larger of the h = 1 s and 0.5 s values of err / h) times a margin of 1.5; the
order itself is checked between h = 1 and 0.5 s. A 6000 s run at h = 1 s takes 5-25 s
under fmpy.ssp on this (loaded) machine and 5-10 s under libcosim: the traditional one under
fmpy.ssp is marked slow (its 600 s run is fast), to keep this file near a minute.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim.master import Master
from cosim.scenario import load_scenario
from cosim.ssp import read_ssd
from cosim.third_party import (
    fmpy_parameter_set,
    fmpy_start_compensation,
    run_fmpy_ssp,
    run_libcosim,
    to_nanoseconds,
)
from cosim.zpm_system import export_zpm_ssp, zpm_system
from zpm_models.guidance import Strategy
from zpm_models.mrp import principal_angle_between
from zpm_models.truth import TruthResult

SC = load_scenario("4.1")
OUT = ["cmg.h_cmg_B", "plant.sigma_BO"]
SHORT = 600.0  # [s] horizon of the fast fmpy.ssp runs
MARGIN = 1.5
# Measured terminal error per second of communication step (first order: err = C h):
# (master, strategy, horizon) -> (C for |h_c error| [Nms/s], C for the attitude [deg/s]).
C = {
    ("libcosim", Strategy.RTAC, 6000.0): (131.6, 0.0143),
    ("fmpy", Strategy.RTAC, 6000.0): (131.6, 0.0143),
    ("libcosim", Strategy.RTAC, SHORT): (26.8, 0.0404),
    ("fmpy", Strategy.RTAC, SHORT): (119.8, 0.0480),
    ("libcosim", Strategy.TRADITIONAL, 6000.0): (153.0, 0.0098),
    ("fmpy", Strategy.TRADITIONAL, 6000.0): (150.1, 0.0098),
    ("libcosim", Strategy.TRADITIONAL, SHORT): (22.8, 0.0109),
    ("fmpy", Strategy.TRADITIONAL, SHORT): (21.8, 0.0126),
}
OURS_TOL = (1.0, 1e-3)  # our master at h = 1 s against the truth (tests/test_cosim.py)


def _libcosim() -> None:
    pytest.importorskip("libcosimpy", reason="libcosimpy (PyPI wheel with the libcosim "
                        "native library) is not installable/importable on this platform")


@pytest.fixture(scope="module")
def ssp(tmp_path_factory: pytest.TempPathFactory, nominal, fmu_dir: Path
        ) -> dict[Strategy, Path]:
    """The exported .ssp of Section 4.1, unchanged from `zpm export-ssp`."""
    d = tmp_path_factory.mktemp("ssp")
    return {s: export_zpm_ssp(SC.case(s), nominal, fmu_dir, d / f"{s.name.lower()}.ssp",
                              step_size=1.0) for s in (Strategy.RTAC, Strategy.TRADITIONAL)}


@pytest.fixture(scope="module")
def ours(nominal, fmu_dir: Path) -> dict[Strategy, dict[float, tuple[np.ndarray, np.ndarray]]]:
    """Our master at h = 1 s: strategy -> time (600 s, 6000 s) -> (h_cmg_B, sigma_BO)."""
    res = {}
    for s in (Strategy.RTAC, Strategy.TRADITIONAL):
        with Master(zpm_system(SC.case(s), nominal, fmu_dir=fmu_dir, step_size=1.0)) as m:
            m.initialize()
            r = m.run(record=OUT, record_every=int(SHORT))
        h, sig = r.vector("cmg", "h_cmg_B"), r.vector("plant", "sigma_BO")
        res[s] = {float(t): (h[k], sig[k]) for k, t in enumerate(r.time)}
    return res


def _truth(truth: TruthResult, t: float) -> tuple[np.ndarray, np.ndarray]:
    k = int(np.argmin(np.abs(truth.t - t)))
    assert truth.t[k] == t
    x = truth.series["x"][k]
    return x[6:9], x[0:3]


def _errors(res: dict[str, np.ndarray], ref: tuple[np.ndarray, np.ndarray]
            ) -> tuple[float, float]:
    dh = float(np.linalg.norm(res["cmg.h_cmg_B"][-1] - ref[0]))
    da = float(np.degrees(principal_angle_between(res["plant.sigma_BO"][-1], ref[1])))
    return dh, da


def _run(master: str, path: Path, stop: float, h: float) -> dict[str, np.ndarray]:
    fn = run_libcosim if master == "libcosim" else run_fmpy_ssp
    res = fn(path, stop, h, OUT)
    assert res["time"][-1] == pytest.approx(stop, abs=1e-9)
    assert res["cmg.h_cmg_B"].shape == (1, 3)
    return res


def _check(master: str, strategy: Strategy, stop: float, h: float, res: dict[str, np.ndarray],
           truth_41: dict[Strategy, TruthResult], ours: dict) -> tuple[float, float]:
    ch, ca = C[(master, strategy, stop)]
    tol_h, tol_a = MARGIN * ch * h, MARGIN * ca * h
    eh, ea = _errors(res, _truth(truth_41[strategy], stop))
    assert eh < tol_h and ea < tol_a, (master, strategy, stop, h, eh, ea)
    oh, oa = _errors(res, ours[strategy][stop])
    assert oh < tol_h + OURS_TOL[0] and oa < tol_a + OURS_TOL[1], (oh, oa)
    return eh, ea


# ----------------------------------------------------------------------------- libcosim
@pytest.mark.parametrize("strategy", [Strategy.RTAC, Strategy.TRADITIONAL])
def test_libcosim_full_maneuver_within_first_order_bound(ssp, truth_41, ours, strategy):
    _libcosim()
    res = _run("libcosim", ssp[strategy], 6000.0, 1.0)
    _check("libcosim", strategy, 6000.0, 1.0, res, truth_41, ours)


def test_libcosim_is_first_order(ssp, truth_41, ours):
    _libcosim()
    e1 = _check("libcosim", Strategy.RTAC, SHORT, 1.0,
                _run("libcosim", ssp[Strategy.RTAC], SHORT, 1.0), truth_41, ours)
    e2 = _check("libcosim", Strategy.RTAC, SHORT, 0.5,
                _run("libcosim", ssp[Strategy.RTAC], SHORT, 0.5), truth_41, ours)
    order = np.log2(e1[0] / e2[0])
    assert 0.8 < order < 1.3, (e1, e2)  # not the ~2 of our master
    assert 0.8 < np.log2(e1[1] / e2[1]) < 1.3, (e1, e2)


def test_libcosim_applies_the_ssd_parameters_and_consistent_start(ssp, nominal, fmu_dir):
    """libcosim propagates the initial outputs to the inputs (the plant's h_cmg_B is the
    CMG's h0 at the first step, so the total momentum starts right: it matches our master's
    after one step) and applies the SSD's parameters (the traditional strategy makes no
    attitude adjustment, RTAC does)."""
    _libcosim()
    out = ["plant.H_I", "guidance.delta_sigma_BO"]
    a = run_libcosim(ssp[Strategy.RTAC], 1.0, 1.0, out)
    b = run_libcosim(ssp[Strategy.TRADITIONAL], 1.0, 1.0, out)
    with Master(zpm_system(SC.case("rtac"), nominal, fmu_dir=fmu_dir, step_size=1.0)) as m:
        m.initialize()
        ref = m.run(stop_time=1.0, record=["plant.H_I"], record_every=1)
    assert np.linalg.norm(a["plant.H_I"][-1] - ref.vector("plant", "H_I")[-1]) < 1e-3
    assert np.linalg.norm(b["guidance.delta_sigma_BO"][-1]) == 0.0
    assert np.linalg.norm(a["guidance.delta_sigma_BO"][-1]) > 1e-6


def test_nanosecond_guard():
    assert to_nanoseconds(0.5, "step_size", positive=True) == 500_000_000
    assert to_nanoseconds(0.1, "step_size", positive=True) == 100_000_000
    assert to_nanoseconds(6000.0, "stop_time") == 6_000_000_000_000
    assert to_nanoseconds(1e-9, "step_size", positive=True) == 1
    for bad in (0.0, 4e-10, -1.0):
        with pytest.raises(ValueError, match=r"step_size = .* rounds to"):
            to_nanoseconds(bad, "step_size", positive=True)
    with pytest.raises(ValueError, match=r"step_size = 1.5e-09 s is not a whole number"):
        to_nanoseconds(1.5e-9, "step_size", positive=True)
    with pytest.raises(ValueError, match="stop_time = nan"):
        to_nanoseconds(float("nan"), "stop_time")
    # what libcosimpy itself does with a step in seconds: int(0.5) == 0 ns
    assert int(0.5) == 0


def test_libcosimpy_itself_truncates_a_step_in_seconds_to_zero(ssp):
    """Why the guard: libcosimpy passes int(0.5) = 0 ns, libcosim refuses it and libcosimpy
    reports a misleading 'check if path is correct'."""
    _libcosim()
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.ERROR)
    with pytest.raises(AssertionError, match="Unable to create execution"):
        CosimExecution.from_ssp_file(str(ssp[Strategy.RTAC]), step_size=0.5)


def test_libcosim_wrapper_refuses_bad_steps_before_libcosim(ssp):
    _libcosim()
    with pytest.raises(ValueError, match=r"step_size = 4e-10 s rounds to 0 ns"):
        run_libcosim(ssp[Strategy.RTAC], 10.0, 4e-10, OUT)
    with pytest.raises(ValueError, match="not a whole number of steps"):
        run_libcosim(ssp[Strategy.RTAC], 10.0, 0.3, OUT)
    with pytest.raises(ValueError, match=r"stop_time = 1\.5e-09 s is not a whole number"):
        run_libcosim(ssp[Strategy.RTAC], 1.5e-9, 1.0, OUT)


# ----------------------------------------------------------------------------- fmpy.ssp
def test_fmpy_parameter_set_carries_the_ssd_bindings(ssp):
    system = read_ssd(ssp[Strategy.RTAC])
    pset = fmpy_parameter_set(system)
    values = {p.name: p.value for p in pset.parameters}
    assert values["guidance.strategy"] == 2 and isinstance(values["guidance.strategy"], int)
    assert values["plant.quadratic_cmg_ramp"] is True
    n = sum(len(c.parameters) for c in system.components)
    assert len(values) == n
    comp = fmpy_start_compensation(system)
    over = {p.name: p.value for p in fmpy_parameter_set(system, comp).parameters}
    assert over["plant.omega0_BI_B[1]"] != values["plant.omega0_BI_B[1]"]
    assert over["cmg.h0_cmg_B[1]"] == values["cmg.h0_cmg_B[1]"]


def test_fmpy_wrapper_refuses_a_step_fmpy_would_overrun(ssp):
    with pytest.raises(ValueError, match=r"step_size = 0\.1 s: .* 11 steps"):
        run_fmpy_ssp(ssp[Strategy.RTAC], 1.0, 0.1, OUT)
    with pytest.raises(ValueError, match="not a whole number of steps"):
        run_fmpy_ssp(ssp[Strategy.RTAC], 10.0, 0.3, OUT)


def test_fmpy_start_values_zero_need_the_momentum_compensation(ssp, nominal, fmu_dir):
    """fmpy.ssp's connectors start at 0.0, so the plant's h_cmg_B input is 0 at its first
    doStep and H_B would start |h0| (6.5e3 Nms) short; the compensation keeps the total
    momentum within one step's torque of our master's."""
    out = ["plant.H_I"]
    with Master(zpm_system(SC.case("rtac"), nominal, fmu_dir=fmu_dir, step_size=1.0)) as m:
        m.initialize()
        ref = m.run(stop_time=3.0, record=out, record_every=1).vector("plant", "H_I")[1:]
    good = run_fmpy_ssp(ssp[Strategy.RTAC], 3.0, 1.0, out, series=True)
    bad = run_fmpy_ssp(ssp[Strategy.RTAC], 3.0, 1.0, out, series=True,
                       compensate_start=False)
    np.testing.assert_array_equal(good["time"], [1.0, 2.0, 3.0])
    assert np.all(np.linalg.norm(good["plant.H_I"] - ref, axis=1) < 50.0)
    assert np.all(np.linalg.norm(bad["plant.H_I"] - ref, axis=1) > 6000.0)


def test_fmpy_ssp_is_first_order(ssp, truth_41, ours):
    e1 = _check("fmpy", Strategy.RTAC, SHORT, 1.0,
                _run("fmpy", ssp[Strategy.RTAC], SHORT, 1.0), truth_41, ours)
    e2 = _check("fmpy", Strategy.RTAC, SHORT, 0.5,
                _run("fmpy", ssp[Strategy.RTAC], SHORT, 0.5), truth_41, ours)
    assert 0.8 < np.log2(e1[0] / e2[0]) < 1.3, (e1, e2)
    assert 0.8 < np.log2(e1[1] / e2[1]) < 1.3, (e1, e2)


def test_fmpy_ssp_traditional_short(ssp, truth_41, ours):
    _check("fmpy", Strategy.TRADITIONAL, SHORT, 1.0,
           _run("fmpy", ssp[Strategy.TRADITIONAL], SHORT, 1.0), truth_41, ours)


@pytest.mark.parametrize("strategy", [
    Strategy.RTAC, pytest.param(Strategy.TRADITIONAL, marks=pytest.mark.slow)])
def test_fmpy_ssp_full_maneuver_within_first_order_bound(ssp, truth_41, ours, strategy):
    res = _run("fmpy", ssp[strategy], 6000.0, 1.0)
    _check("fmpy", strategy, 6000.0, 1.0, res, truth_41, ours)
