"""zpm_models.case: the one initial state both engines start from."""

import numpy as np
import pytest

from cosim.zpm_system import case_parameters
from zpm_models.case import Case
from zpm_models.mission import MissionDataError, paper_mission
from zpm_models.mrp import dcm, mrp_from_axis_angle
from zpm_models.nominal import load_default_nominal

NOM = load_default_nominal()
M = paper_mission()


def test_the_initial_state_is_the_nominal_rotated_by_the_attitude_error_plus_the_errors():
    err = mrp_from_axis_angle(np.array([1.0, 2.0, -0.5]), np.radians(3.0))
    case = Case(M, attitude_error_BO=err, omega_error_B=[1e-4, 0.0, -2e-4],
                h_cmg_error_B=[4500.0, 0.0, 0.0])
    x0 = case.initial_state(NOM)
    nom0 = NOM.sample(M.t0)
    # sigma(t0) = err (+) sigma~(t0): the body frame is the nominal one turned by err
    assert np.allclose(dcm(x0[0:3]), dcm(err) @ dcm(nom0.sigma_BO), atol=1e-14)
    assert np.array_equal(x0[3:6], nom0.omega_BI_B + np.array([1e-4, 0.0, -2e-4]))
    assert np.array_equal(x0[6:9], nom0.h_cmg_B + np.array([4500.0, 0.0, 0.0]))
    assert np.array_equal(Case(M).initial_state(NOM)[3:9],
                          np.concatenate((nom0.omega_BI_B, nom0.h_cmg_B)))


def test_the_fmu_parameters_carry_the_same_initial_state():
    case = Case(M, omega_error_B=[1e-4, 2e-4, 3e-4], h_cmg_error_B=[10.0, -20.0, 30.0])
    x0 = case.initial_state(NOM)
    p = case_parameters(case, NOM)
    got = [p["plant"][f"sigma0_BO[{i}]"] for i in (1, 2, 3)] + \
        [p["plant"][f"omega0_BI_B[{i}]"] for i in (1, 2, 3)] + \
        [p["cmg"][f"h0_cmg_B[{i}]"] for i in (1, 2, 3)]
    assert got == x0.tolist()


def test_a_bad_error_vector_names_the_field():
    with pytest.raises(MissionDataError, match="omega_error_B"):
        Case(M, omega_error_B=[0.0, np.nan, 0.0])
