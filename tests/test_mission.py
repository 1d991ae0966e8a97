"""Mission data of Section 4: values, validation errors and file round trips."""

import numpy as np
import pytest

from zpm_models.frames import omega_OI_B
from zpm_models.mission import MissionData, MissionDataError, paper_mission


def test_paper_values():
    m = paper_mission()
    assert m.orbit_rate == 1.1461e-3
    assert m.inertia_B[0, 0] == 24180443 and m.inertia_B[1, 2] == -1171169
    assert m.cmg.h_max == 19524 and m.cmg.hdot_max == 271.16
    assert m.gains.k_p == pytest.approx(-1e-4) and m.gains.k_d == pytest.approx(-0.01414)
    np.testing.assert_allclose(m.boundary.sigmaf_BO, [-0.03636, -0.02063, -0.41360])
    # ISS-like orbit: radius near 6.72e6 m, i.e. altitude about 350 km
    assert 6.65e6 < m.orbit_radius < 6.8e6


def test_immutable():
    m = paper_mission()
    with pytest.raises(AttributeError):
        m.orbit_rate = 1.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        m.inertia_B[0, 0] = 1.0


@pytest.mark.parametrize("which", ["initial", "terminal"])
def test_table1_states_are_lvlh_hold(which):
    m = paper_mission()
    b = m.boundary
    s, w = (b.sigma0_BO, b.omega0_BI_B) if which == "initial" else (b.sigmaf_BO, b.omegaf_BI_B)
    err = np.linalg.norm(w - omega_OI_B(s, m.orbit_rate))
    assert err < 1e-4 * m.orbit_rate


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"inertia_B": [[1, 2, 0], [0, 1, 0], [0, 0, 1]]}, "symmetric"),
        ({"inertia_B": [[1, 0, 0], [0, -1, 0], [0, 0, 1]]}, "positive definite"),
        ({"inertia_B": [[1, 0], [0, 1]]}, "shape"),
        ({"inertia_B": [[np.nan, 0, 0], [0, 1, 0], [0, 0, 1]]}, "finite"),
        ({"orbit_rate": -1e-3}, "orbit_rate"),
        ({"orbit_rate": float("nan")}, "orbit_rate"),
        ({"cmg": {"h_max": -1.0}}, "cmg.h_max"),
        ({"cmg": {"hdot_max": 0.0}}, "cmg.hdot_max"),
        ({"cmg": {"h_max": 100.0}}, "h0_cmg_B"),
        ({"tf": -5.0}, "tf"),
        ({"boundary": {"sigma0_BO": [1, 2]}}, "sigma0_BO"),
        ({"boundary": {"omega0_BI_B": [0, float("inf"), 0]}}, "omega0_BI_B"),
        ({"boundary": {"sigmaf_BO": [2.0, 0, 0]}}, "sigmaf_BO"),
        ({"gains": {"omega_n": 0.0}}, "gains.omega_n"),
        ({"plan_rate_factor": 1.5}, "plan_rate_factor"),
        ({"aero": {"density": -1.0}}, "aero.density"),
        ({"cmg": {"h_maxx": 1.0}}, "unknown key"),
    ],
)
def test_invalid_data_names_the_field(changes, field):
    with pytest.raises(MissionDataError, match=field):
        MissionData.from_dict(changes)


def test_error_message_gives_allowed_range():
    with pytest.raises(MissionDataError, match=r"cmg.h_max: must be in \(0, inf\]"):
        MissionData.from_dict({"cmg": {"h_max": -3}})


def test_unknown_top_level_key():
    with pytest.raises(MissionDataError, match="unknown key"):
        MissionData.from_dict({"orbit_rat": 1e-3})


@pytest.mark.parametrize("suffix", [".json", ".toml"])
def test_file_round_trip(tmp_path, suffix):
    m = paper_mission().replace(tf=5000.0).with_inertia_scale(1.1)
    p = tmp_path / f"mission{suffix}"
    m.save(p)
    back = MissionData.load(p)
    assert back.fingerprint() == m.fingerprint()
    np.testing.assert_allclose(back.inertia_B, 1.1 * paper_mission().inertia_B)


def test_principal_moment_scaling_keeps_axes():
    m = paper_mission()
    w, _V = np.linalg.eigh(m.inertia_B)
    scaled = m.with_inertia_scale([0.95, 1.0, 1.05]).inertia_B
    np.testing.assert_allclose(np.linalg.eigvalsh(scaled), w * [0.95, 1.0, 1.05], rtol=1e-12)
