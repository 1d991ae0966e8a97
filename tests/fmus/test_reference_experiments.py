"""The FMUs' closed-form reference experiments (fmus/*/<Model>_<name>.toml and _ref.csv):
the CSVs are the closed forms of tests/zpm_reference_experiments.py (written from no code
under test), and each built FMU, run alone through fmpy's ``simulate_fmu``, reproduces them.
Unlike the default experiments' <Model>_ref.csv (written by the FMU itself, u_cmd = 0),
these reach the CMG's rate limit and envelope and change the plant's momentum by a known
torque."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu
from zpm_reference_experiments import (
    EXPERIMENTS,
    declared_starts,
    read_csv,
    sym3_of,
    vec3_of,
)

IDS = [f"{ex.model}_{ex.name}" for ex in EXPERIMENTS]


def _run(ex, fmu: Path, extra: tuple[str, ...] = ()) -> np.ndarray:
    spec = ex.spec()
    e = spec["experiment"]
    names = [n for n in read_csv(ex).dtype.names if n != "time"]
    return simulate_fmu(str(fmu), start_time=e["start_time"], stop_time=e["stop_time"],
                        step_size=e["step_size"], output_interval=e["step_size"],
                        start_values=spec["start_values"], output=[*names, *extra])


def _scale(ref: np.ndarray, name: str) -> float:
    """Magnitude of the vector a column belongs to (its components share one tolerance)."""
    stem = name.split("[")[0]
    cols = [n for n in ref.dtype.names if n.split("[")[0] == stem]
    return max(1.0, max(float(np.abs(ref[n]).max()) for n in cols))


@pytest.mark.parametrize("ex", EXPERIMENTS, ids=IDS)
def test_reference_csv_is_the_closed_form(built_fmus, ex):
    ref = read_csv(ex)
    exp = ex.expected(declared_starts(str(built_fmus[ex.folder])))
    assert list(ref.dtype.names) == list(exp)
    for n in ref.dtype.names:
        np.testing.assert_allclose(ref[n], exp[n], rtol=1e-15, atol=1e-12 * _scale(ref, n),
                                   err_msg=f"{ex.csv.name}: {n} (python "
                                           "tests/zpm_reference_experiments.py rewrites it)")


@pytest.mark.parametrize("ex", EXPERIMENTS, ids=IDS)
def test_fmu_reproduces_the_closed_form(built_fmus, ex):
    ref = read_csv(ex)
    res = _run(ex, built_fmus[ex.folder])
    np.testing.assert_array_equal(res["time"], ref["time"])
    for n in ref.dtype.names[1:]:
        a = res[n].astype(float)
        if n.endswith("_active"):  # flags: exact
            np.testing.assert_array_equal(a, ref[n], err_msg=n)
        else:  # RK4 is exact on these motions: only rounding is left
            np.testing.assert_allclose(a, ref[n], rtol=1e-12, atol=1e-12 * _scale(ref, n),
                                       err_msg=n)


def test_cmg_experiment_rides_the_rate_limit_then_the_envelope():
    """The experiment exercises both limits, each over many communication points."""
    ex = next(e for e in EXPERIMENTS if e.model == "ZpmCmg")
    ref = read_csv(ex)
    rate, env = ref["rate_active"].astype(bool), ref["envelope_active"].astype(bool)
    assert rate.sum() > 100 and env.sum() > 50 and not (rate & env).any()
    assert (rate | env).all()
    hdot = np.linalg.norm(np.column_stack([ref[f"h_cmg_dot_B[{k}]"] for k in (1, 2, 3)]),
                          axis=1)
    start = ex.spec()["start_values"]
    assert np.linalg.norm(vec3_of(start, "u_cmd_B")) > 3 * hdot.max()  # really clipped


def test_torque_free_plant_keeps_its_rotational_energy(built_fmus):
    """h_cmg constant in the body and no torque: T = omega^T J omega / 2 is constant
    (omega . (omega x H) = 0), a second invariant beside H_I."""
    ex = next(e for e in EXPERIMENTS if e.name == "torque_free")
    res = _run(ex, built_fmus[ex.folder], extra=("omega_BI_B[1]", "omega_BI_B[2]",
                                                  "omega_BI_B[3]"))
    J = sym3_of(declared_starts(str(built_fmus[ex.folder])), "J_B")
    w = np.column_stack([res[f"omega_BI_B[{k}]"] for k in (1, 2, 3)])
    T = 0.5 * np.einsum("ti,ij,tj->t", w, J, w)
    assert np.ptp(w, axis=0).max() > 1e-4  # the body rate does change (nutation)
    np.testing.assert_allclose(T, T[0], rtol=1e-10)
