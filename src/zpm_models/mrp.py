"""Modified Rodrigues Parameters, the one attitude convention of the project.

Convention (Schaub and Junkins 2003, used everywhere in zpm-cosim):

* ``sigma_BO = e tan(theta/4)`` (Eq. 1): the principal rotation (axis e, angle theta) that
  takes frame o into frame b.
* ``dcm(sigma_BO) = [BO] = R_o^b`` maps orbit-frame components to body-frame components:
  ``v_B = R_o^b v_O``. It equals ``I + (8 [s x]^2 - 4 (1 - s^2) [s x]) / (1 + s^2)^2``.
* Kinematics (Eq. 2): ``sigma_dot = T(sigma) omega_BO_B`` with
  ``T = 1/4 [(1 - s^2) I + 2 [s x] + 2 s s^T]`` and
  ``T^-1 = 16 / (1 + s^2)^2 T^T`` (the identity noted under Eq. 30).
* Quaternions are scalar first, ``q = [q0, q1, q2, q3]`` with ``sigma = q_vec / (1 + q0)``.
* The short set has ``|sigma| <= 1``; the shadow set ``-sigma / |sigma|^2`` is the same
  attitude.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .elementary import gt, if_else
from .vec3 import Mat, Vec, add, dot, lin, scale, xyz
from .vec3 import cross as cross3

__all__ = [
    "T_dot",
    "T_dot_times",
    "T_inverse",
    "T_inverse_times",
    "T_matrix",
    "T_times",
    "cross",
    "dcm",
    "dcm_rows",
    "mrp_compose",
    "mrp_from_axis_angle",
    "mrp_from_dcm",
    "mrp_from_quat",
    "mrp_relative",
    "principal_angle",
    "principal_angle_between",
    "quat_from_mrp",
    "shadow",
    "short_set",
    "short_set_kernel",
    "skew",
]


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` of two 3-vectors; several times faster than ``np.cross`` on this size.

    Real or complex (complex-step safe, see ``GuidanceController.command_and_rate``)."""
    return np.array(cross3(xyz(a), xyz(b)))


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrix ``[v x]`` such that ``skew(v) @ w == cross(v, w)``."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def dcm_rows(s: Vec) -> Mat:
    """Kernel of :func:`dcm`: the rows of ``[BO] = R_o^b`` of the MRP ``s`` (3-tuple of
    floats, complex numbers or CasADi symbols)."""
    s1, s2, s3 = s
    ss = s1 * s1 + s2 * s2 + s3 * s3
    d = 1.0 / (1.0 + ss) ** 2
    a = 8.0 * d  # [s x]^2 = s s^T - ss I
    b = 4.0 * (1.0 - ss) * d
    diag = 1.0 - a * ss
    return (
        (diag + a * s1 * s1, a * s1 * s2 + b * s3, a * s1 * s3 - b * s2),
        (a * s2 * s1 - b * s3, diag + a * s2 * s2, a * s2 * s3 + b * s1),
        (a * s3 * s1 + b * s2, a * s3 * s2 - b * s1, diag + a * s3 * s3),
    )


def dcm(sigma: np.ndarray) -> np.ndarray:
    """Direction cosine matrix ``[BO] = R_o^b`` of the MRP ``sigma = sigma_BO`` (real or
    complex); :func:`dcm_rows` as an array."""
    return np.array(dcm_rows(xyz(sigma)))


def short_set_kernel(s: Vec) -> tuple[Vec, Any]:
    """Kernel of :func:`short_set`: ``(s or its shadow -s / |s|^2, switched)`` with
    ``switched = |s| > 1``."""
    ss = dot(s, s)
    switched = gt(ss, 1.0)
    d = if_else(switched, ss, 1.0)
    return if_else(switched, (-s[0] / d, -s[1] / d, -s[2] / d), s), switched


def mrp_from_dcm(C: np.ndarray) -> np.ndarray:
    """Short-set MRP of a proper orthogonal DCM (via the quaternion, Shepperd's method)."""
    C = np.asarray(C, dtype=float)
    tr = np.trace(C)
    b2 = np.array([(1 + tr), (1 + 2 * C[0, 0] - tr), (1 + 2 * C[1, 1] - tr),
                   (1 + 2 * C[2, 2] - tr)]) / 4.0
    i = int(np.argmax(b2))
    q = np.empty(4)
    q[i] = np.sqrt(b2[i])
    if i == 0:
        q[1] = (C[1, 2] - C[2, 1]) / (4 * q[0])
        q[2] = (C[2, 0] - C[0, 2]) / (4 * q[0])
        q[3] = (C[0, 1] - C[1, 0]) / (4 * q[0])
    elif i == 1:
        q[0] = (C[1, 2] - C[2, 1]) / (4 * q[1])
        q[2] = (C[0, 1] + C[1, 0]) / (4 * q[1])
        q[3] = (C[2, 0] + C[0, 2]) / (4 * q[1])
    elif i == 2:
        q[0] = (C[2, 0] - C[0, 2]) / (4 * q[2])
        q[1] = (C[0, 1] + C[1, 0]) / (4 * q[2])
        q[3] = (C[1, 2] + C[2, 1]) / (4 * q[2])
    else:
        q[0] = (C[0, 1] - C[1, 0]) / (4 * q[3])
        q[1] = (C[2, 0] + C[0, 2]) / (4 * q[3])
        q[2] = (C[1, 2] + C[2, 1]) / (4 * q[3])
    return mrp_from_quat(q)


def quat_from_mrp(sigma: np.ndarray) -> np.ndarray:
    """Scalar-first unit quaternion of an MRP: ``q0 = (1 - s^2)/(1 + s^2)``."""
    s = np.asarray(sigma, dtype=float)
    s2 = s @ s
    return np.concatenate(([(1.0 - s2) / (1.0 + s2)], 2.0 * s / (1.0 + s2)))


def mrp_from_quat(q: np.ndarray) -> np.ndarray:
    """Short-set MRP of a (not necessarily normalised) scalar-first quaternion."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q)
    if q[0] < 0.0:  # -q is the same attitude; this choice gives |sigma| <= 1
        q = -q
    return q[1:] / (1.0 + q[0])


def shadow(sigma: np.ndarray) -> np.ndarray:
    """Shadow MRP ``-sigma / |sigma|^2``: the same attitude, the other rotation sense."""
    s = np.asarray(sigma, dtype=float)
    s2 = s @ s
    if s2 == 0.0:
        raise ValueError("sigma: the zero MRP has no shadow set (it is at infinity)")
    return -s / s2


def short_set(sigma: np.ndarray) -> np.ndarray:
    """Return ``sigma`` if ``|sigma| <= 1``, else its shadow set."""
    s = np.asarray(sigma, dtype=float)
    return shadow(s) if s @ s > 1.0 else s


def T_matrix(sigma: np.ndarray) -> np.ndarray:
    """Kinematic matrix of Eq. 2: ``sigma_dot = T(sigma) (omega - omega_o)``."""
    s1, s2, s3 = float(sigma[0]), float(sigma[1]), float(sigma[2])
    c = 1.0 - (s1 * s1 + s2 * s2 + s3 * s3)
    return 0.25 * np.array([
        [c + 2.0 * s1 * s1, 2.0 * (s1 * s2 - s3), 2.0 * (s1 * s3 + s2)],
        [2.0 * (s2 * s1 + s3), c + 2.0 * s2 * s2, 2.0 * (s2 * s3 - s1)],
        [2.0 * (s3 * s1 - s2), 2.0 * (s3 * s2 + s1), c + 2.0 * s3 * s3],
    ])


def T_times(s: Vec, x: Vec) -> Vec:
    """``T(s) x = 1/4 [(1 - s^2) x + 2 s x x + 2 (s . x) s]`` on 3-tuples (vec3 hot path)."""
    s1, s2, s3 = s
    x1, x2, x3 = x
    m = 1.0 - (s1 * s1 + s2 * s2 + s3 * s3)
    k = 2.0 * (s1 * x1 + s2 * x2 + s3 * x3)
    return (0.25 * (m * x1 + 2.0 * (s2 * x3 - s3 * x2) + k * s1),
            0.25 * (m * x2 + 2.0 * (s3 * x1 - s1 * x3) + k * s2),
            0.25 * (m * x3 + 2.0 * (s1 * x2 - s2 * x1) + k * s3))


def T_inverse_times(s: Vec, x: Vec) -> Vec:
    """``T(s)^-1 x = 4 / (1 + s^2)^2 [(1 - s^2) x - 2 s x x + 2 (s . x) s]`` on 3-tuples."""
    ss = dot(s, s)
    return scale(4.0 / (1.0 + ss) ** 2,
                 add(lin(1.0 - ss, x, -2.0, cross3(s, x)), scale(2.0 * dot(s, x), s)))


def T_inverse(sigma: np.ndarray) -> np.ndarray:
    """``T(sigma)^-1 = 16 / (1 + s^2)^2 T(sigma)^T`` (Schaub and Junkins; under Eq. 30)."""
    s = np.asarray(sigma, dtype=float)
    return 16.0 / (1.0 + s @ s) ** 2 * T_matrix(s).T


def T_dot_times(s: Vec, sd: Vec, x: Vec) -> Vec:
    """``dT/dt x`` along ``sd = sigma_dot`` on 3-tuples (floats, complex, CasADi symbols or
    arrays): ``1/2 [-(s . sd) x + (s . x) sd + sd x x + (sd . x) s]`` (Eq. 25, 30)."""
    return scale(0.5, add(add(lin(-dot(s, sd), x, dot(s, x), sd), cross3(sd, x)),
                          scale(dot(sd, x), s)))


def T_dot(sigma: np.ndarray, sigma_dot: np.ndarray) -> np.ndarray:
    """Time derivative of ``T(sigma)`` along ``sigma_dot`` (needed by Eq. 25 and 30): the
    matrix of :func:`T_dot_times`."""
    s, sd = xyz(np.asarray(sigma, dtype=float)), xyz(np.asarray(sigma_dot, dtype=float))
    return np.array([T_dot_times(s, sd, e) for e in np.eye(3).tolist()]).T


def mrp_relative(sigma_BO: np.ndarray, sigma_RO: np.ndarray) -> np.ndarray:
    """Short-set MRP ``sigma_BR`` of frame b relative to frame r, both given relative to o.

    ``[BR] = [BO] [RO]^T``; computed through quaternions for accuracy at small angles.
    """
    qb = quat_from_mrp(sigma_BO)
    qr = quat_from_mrp(sigma_RO)
    # q_BR = q_BO (x) q_RO^-1 in the Schaub convention ([BR] = [BO][OR]).
    qr_inv = np.array([qr[0], -qr[1], -qr[2], -qr[3]])
    q = _quat_mult(qb, qr_inv)
    return mrp_from_quat(q)


def mrp_compose(sigma_outer: np.ndarray, sigma_inner: np.ndarray) -> np.ndarray:
    """Short-set MRP of the successive rotation ``dcm(outer) @ dcm(inner)``.

    E.g. ``mrp_compose(sigma_BR, sigma_RO)`` is ``sigma_BO``.
    """
    return mrp_from_quat(_quat_mult(quat_from_mrp(sigma_outer), quat_from_mrp(sigma_inner)))


def mrp_from_axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """MRP ``e tan(theta/4)`` (Eq. 1) of a rotation by ``angle`` [rad] about ``axis``."""
    e = np.asarray(axis, dtype=float)
    norm = float(np.linalg.norm(e))
    if not norm > 0.0:
        raise ValueError(f"axis: must be a non-zero vector, got {e.tolist()}")
    return short_set(e / norm * np.tan(angle / 4.0))


def _quat_mult(q2: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """Quaternion of the successive rotation ``[C2][C1]`` (Schaub's composition)."""
    a0, av = q2[0], q2[1:]
    b0, bv = q1[0], q1[1:]
    return np.concatenate(([a0 * b0 - av @ bv], a0 * bv + b0 * av - cross(av, bv)))


def principal_angle(sigma: np.ndarray) -> float:
    """Principal rotation angle [rad] in [0, pi] of an MRP (either set)."""
    s = short_set(sigma)
    return float(4.0 * np.arctan(np.linalg.norm(s)))


def principal_angle_between(sigma_a: np.ndarray, sigma_b: np.ndarray) -> float:
    """Principal angle [rad] of the attitude error between two attitudes (Tables 2-5)."""
    return principal_angle(mrp_relative(sigma_a, sigma_b))
