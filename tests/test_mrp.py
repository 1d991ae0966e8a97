"""MRP convention: DCM properties, Eq. 2 kinematics, T^-1 identity, quaternions, shadow sets."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from zpm_models.mrp import (
    T_dot,
    T_inverse,
    T_matrix,
    dcm,
    mrp_from_dcm,
    mrp_from_quat,
    mrp_relative,
    principal_angle,
    principal_angle_between,
    quat_from_mrp,
    shadow,
    short_set,
    skew,
)

vec = st.lists(st.floats(-1.5, 1.5, allow_nan=False), min_size=3, max_size=3).map(np.array)


def rot_axis_angle(e, theta):
    """Independent DCM (Euler's formula) of the rotation taking o into b, [BO]."""
    e = np.asarray(e, float) / np.linalg.norm(e)
    c, s = np.cos(theta), np.sin(theta)
    return c * np.eye(3) + (1 - c) * np.outer(e, e) - s * skew(e)


@given(vec)
def test_dcm_is_proper_orthogonal(s):
    C = dcm(s)
    np.testing.assert_allclose(C @ C.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(C) == pytest.approx(1.0, abs=1e-12)


def test_dcm_matches_axis_angle_definition_eq1():
    e = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    theta = np.radians(130.0)
    sigma = e * np.tan(theta / 4)
    np.testing.assert_allclose(dcm(sigma), rot_axis_angle(e, theta), atol=1e-14)
    assert principal_angle(sigma) == pytest.approx(theta, rel=1e-13)


def test_rotation_about_z_by_90_deg_maps_x_to_minus_y():
    # Frame b is o turned +90 deg about z: o's x axis has body components [0, -1, 0].
    sigma = np.array([0.0, 0.0, np.tan(np.pi / 8)])
    np.testing.assert_allclose(dcm(sigma) @ [1, 0, 0], [0, -1, 0], atol=1e-15)


@settings(max_examples=50)
@given(vec, vec)
def test_T_matches_finite_difference_of_dcm_kinematics(s, w):
    """Eq. 2: d[BO]/dt = -[w x][BO] together with sigma_dot = T w."""
    h = 1e-6
    sd = T_matrix(s) @ w
    dC = (dcm(s + h * sd) - dcm(s - h * sd)) / (2 * h)
    np.testing.assert_allclose(dC, -skew(w) @ dcm(s), atol=1e-7 * (1 + np.linalg.norm(w)))


@given(vec)
def test_T_inverse_identity_under_eq30(s):
    np.testing.assert_allclose(T_inverse(s) @ T_matrix(s), np.eye(3), atol=1e-12)
    np.testing.assert_allclose(T_inverse(s), np.linalg.inv(T_matrix(s)), rtol=1e-9, atol=1e-12)


@given(vec, vec)
def test_T_dot_is_derivative_of_T(s, sd):
    h = 1e-6
    fd = (T_matrix(s + h * sd) - T_matrix(s - h * sd)) / (2 * h)
    np.testing.assert_allclose(T_dot(s, sd), fd, atol=1e-8)


@given(vec)
def test_quaternion_round_trip(s):
    s = short_set(s) if np.linalg.norm(s) > 1e-9 else s
    q = quat_from_mrp(s)
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-14)
    np.testing.assert_allclose(mrp_from_quat(q), s, atol=1e-12)
    np.testing.assert_allclose(dcm(mrp_from_quat(-q)), dcm(s), atol=1e-12)  # -q: same attitude


@given(vec)
def test_dcm_round_trip(s):
    s = short_set(s) if np.linalg.norm(s) > 1e-9 else s
    np.testing.assert_allclose(mrp_from_dcm(dcm(s)), s, atol=1e-10)


@given(vec.filter(lambda v: np.linalg.norm(v) > 1e-3))
def test_shadow_set_is_same_attitude(s):
    np.testing.assert_allclose(dcm(shadow(s)), dcm(s), atol=1e-10)
    assert np.linalg.norm(short_set(s)) <= 1.0 + 1e-15
    np.testing.assert_allclose(shadow(shadow(s)), s, rtol=1e-12, atol=1e-300)  # subnormals


def test_shadow_switch_at_180_deg():
    e = np.array([0.0, 1.0, 0.0])
    s_in = e * np.tan(np.radians(179.0) / 4)
    s_out = e * np.tan(np.radians(181.0) / 4)
    assert np.linalg.norm(short_set(s_in)) < 1.0
    switched = short_set(s_out)
    assert np.linalg.norm(switched) < 1.0
    assert principal_angle(switched) == pytest.approx(np.radians(179.0), rel=1e-12)


@given(vec, vec)
def test_relative_attitude_composes_dcms(a, b):
    np.testing.assert_allclose(dcm(mrp_relative(a, b)), dcm(a) @ dcm(b).T, atol=1e-10)


def test_principal_angle_between_small_rotation_is_accurate():
    base = np.array([0.1, -0.2, 0.3])
    e = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    tiny = np.radians(1e-5)
    other = mrp_from_dcm(rot_axis_angle(e, tiny) @ dcm(base))
    assert principal_angle_between(other, base) == pytest.approx(tiny, rel=1e-5)


def test_shadow_of_zero_is_an_error():
    with pytest.raises(ValueError, match="sigma"):
        shadow(np.zeros(3))


@given(vec, vec)
def test_compose_is_dcm_product(a, b):
    from zpm_models.mrp import mrp_compose
    np.testing.assert_allclose(dcm(mrp_compose(a, b)), dcm(a) @ dcm(b), atol=1e-10)


def test_axis_angle():
    from zpm_models.mrp import mrp_from_axis_angle
    s = mrp_from_axis_angle([0, 0, 2.0], np.radians(5.0))
    assert principal_angle(s) == pytest.approx(np.radians(5.0), rel=1e-13)
    with pytest.raises(ValueError, match="axis"):
        mrp_from_axis_angle([0, 0, 0], 1.0)
