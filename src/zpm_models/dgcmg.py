"""A double-gimbal CMG array with a singularity-robust steering law (ISS-like: four DGCMGs).

Replaces the momentum-level array of :mod:`zpm_models.cmg` by gimbal kinematics: the
delivered torque departs from the command near singular gimbal configurations.

Geometry
--------
CMG ``i`` (``i = 1..4``) has a wheel of constant momentum ``h_w`` (about 4880 Nms on the
ISS; the default ``h_max / 4 = 4881`` Nms makes the array's saturation sphere the
momentum envelope of Eq. 5). Its outer gimbal axis ``o_i`` is fixed in the body; ``a_i``,
``b_i`` complete a right-handed body-fixed triad ``(a_i, b_i, o_i)``. With the outer gimbal
angle ``alpha_i`` (about ``o_i``) and the inner gimbal angle ``beta_i`` (about the inner
gimbal axis ``g_i``, carried by the outer gimbal) the spin axis is

    c_i = cos(alpha_i) a_i + sin(alpha_i) b_i,   g_i = -sin(alpha_i) a_i + cos(alpha_i) b_i
    s_i = cos(beta_i) c_i + sin(beta_i) o_i

and the array momentum (body frame) ``h(delta) = h_w sum_i s_i``, ``delta = [alpha_1..4,
beta_1..4]``. Its Jacobian ``A = dh/d delta`` (3 x 8) has the columns

    dh/d alpha_i = h_w cos(beta_i) g_i,   dh/d beta_i = h_w (-sin(beta_i) c_i + cos(beta_i) o_i)

The default outer gimbal axes are the four normals of a regular tetrahedron (our choice;
the ISS mounts all four on the Z1 truss with two pairs of parallel outer axes).

Steering (Nakamura and Hanafusa 1986; Bedrossian, Paradiso, Bergmann and Rowell 1990)
--------
From the commanded torque ``u_cmd`` (docs/conventions.md: the torque the station applies
to the array, ``h_dot = u - omega x h``, Eq. 4):

1. ``h_dot_cmd = u_cmd - omega x h``, limited by the envelope and rate limits of Eq. 5-6
   exactly as the momentum-level array does (:func:`zpm_models.cmg.limit_cmg_torque`);
2. singularity-robust inverse, with ``A_n = A / h_w`` (dimensionless),
   ``m = sqrt(det(A_n A_n^T))`` (0 at a singular configuration) and
   ``lambda = lambda0 exp(-mu m)``:

       delta_dot = A_n^T (A_n A_n^T + lambda I)^-1 h_dot_cmd / h_w

3. gimbal-rate limit: if ``max_j |delta_dot_j| > delta_dot_max`` the whole vector is scaled
   down (the torque keeps its direction);
4. delivered: ``h_dot = A delta_dot`` and ``u = h_dot + omega x h``; the torque error is
   ``u - u_cmd``.

Away from singularities ``lambda`` is negligible and ``u = u_cmd`` to ``~lambda / sigma^2``;
at a singular configuration the array cannot produce momentum rate along the singular
direction ``e`` (the left null vector of ``A``): that component of the command is lost.
Two known singular configurations are provided: saturation (all spin axes along ``e``,
``|h| = 4 h_w``) and the internal one with two spin axes along ``e`` and two along ``-e``
(``h = 0``, yet no torque along ``e``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from .cmg import limit_cmg_torque, limit_h_dot
from .elementary import cos, exp, fabs, fmax, gt, if_else, is_symbolic, logic_or, sin, sqrt
from .mission import DGCMG_RANGES, CMGLimits, check_scalar
from .mrp import cross
from .vec3 import cross as cross3

__all__ = ["DGCMGArray", "DGCMGOutput", "SteeringOutput", "command_kernel",
           "gimbal_angles_kernel", "momentum_kernel", "tetrahedron_axes", "wrap_angle"]

N_CMG = 4


def tetrahedron_axes() -> np.ndarray:
    """Default outer gimbal axes (4, 3): the normals of a regular tetrahedron, body frame."""
    return np.array([[1.0, 1.0, 1.0], [1.0, -1.0, -1.0], [-1.0, 1.0, -1.0],
                     [-1.0, -1.0, 1.0]]) / math.sqrt(3.0)


def _triads(outer: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Reference axes ``a_i`` and ``b_i = o_i x a_i`` perpendicular to each outer axis."""
    a = np.empty_like(outer)
    for i, o in enumerate(outer):
        e = np.eye(3)[int(np.argmin(np.abs(o)))]  # the body axis least parallel to o
        v = e - (e @ o) * o
        a[i] = v / np.linalg.norm(v)
    return a, np.cross(outer, a)


class SteeringOutput(NamedTuple):
    """Result of the steering law for one configuration and one momentum-rate command."""

    delta_dot: np.ndarray  # (8,) [rad/s] gimbal rates [alpha_dot_1..4, beta_dot_1..4]
    h_dot_B: np.ndarray  # (3,) [Nm] delivered body-frame rate of the array momentum, A delta_dot
    singularity_measure: float  # m = sqrt(det(A_n A_n^T)) [-]
    sr_weight: float  # lambda [-]
    gimbal_rate_active: bool  # delta_dot scaled to the gimbal-rate limit


class DGCMGOutput(NamedTuple):
    """What the array delivers for a commanded torque (body frame)."""

    delta_dot: np.ndarray  # (8,) [rad/s]
    u_B: np.ndarray  # (3,) [Nm] delivered torque h_dot + omega x h
    h_dot_B: np.ndarray  # (3,) [Nm] delivered body-frame rate of h
    h_dot_cmd_B: np.ndarray  # (3,) [Nm] rate asked of the steering law (after Eq. 5-6)
    torque_error_B: np.ndarray  # (3,) [Nm] u_B - u_cmd_B
    singularity_measure: float
    sr_weight: float
    envelope_active: bool  # Eq. 5 removed an outward component of the command
    rate_active: bool  # Eq. 6 scaled the command
    gimbal_rate_active: bool  # the gimbal-rate limit scaled the gimbal rates


@dataclass(frozen=True)
class DGCMGArray:
    """Four double-gimbal CMGs with a singularity-robust inverse steering law.

    Parameters
    ----------
    h_wheel : float
        Wheel momentum of each CMG [Nms].
    gimbal_rate_max : float
        Bound on every gimbal rate [rad/s].
    sr_lambda0, sr_mu : float
        Singularity-robust weight ``lambda = sr_lambda0 exp(-sr_mu m)`` [-].
    h_max, hdot_max : float
        Limits of Eq. 5-6 applied to the command before steering [Nms], [Nm].
    outer_axes_B : ndarray, shape (4, 3)
        Outer gimbal axes, body frame (normalised here).
    """

    h_wheel: float = CMGLimits.h_max / 4  # the mission's limits (Eq. 5-6), one source
    gimbal_rate_max: float = 0.1
    sr_lambda0: float = 0.01
    sr_mu: float = 10.0
    h_max: float = CMGLimits.h_max
    hdot_max: float = CMGLimits.hdot_max
    outer_axes_B: np.ndarray = field(default_factory=tetrahedron_axes)
    _a: np.ndarray = field(init=False, repr=False)
    _b: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        for name in DGCMG_RANGES:  # the ZpmDgcmg FMU declares the same ranges
            object.__setattr__(self, name, check_scalar(name, getattr(self, name),
                                                        DGCMG_RANGES))
        o = np.array(self.outer_axes_B, dtype=float)
        if o.shape != (N_CMG, 3) or not np.all(np.isfinite(o)) or np.any(
                np.linalg.norm(o, axis=1) == 0.0):
            raise ValueError(f"outer_axes_B: expected 4 finite non-zero 3-vectors, got {o!r}")
        o = o / np.linalg.norm(o, axis=1)[:, None]
        a, b = _triads(o)
        for name, arr in (("outer_axes_B", o), ("_a", a), ("_b", b)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    # ------------------------------------------------------------------ kinematics
    def spin_axes_B(self, delta: np.ndarray) -> np.ndarray:
        """Unit spin axes ``s_i`` (4, 3), body frame, for gimbal angles ``delta`` (8,)."""
        al, be = delta[:N_CMG], delta[N_CMG:]
        c = np.cos(al)[:, None] * self._a + np.sin(al)[:, None] * self._b
        return np.cos(be)[:, None] * c + np.sin(be)[:, None] * self.outer_axes_B

    def momentum_B(self, delta: np.ndarray) -> np.ndarray:
        """Array momentum ``h = h_w sum s_i`` [Nms], body frame."""
        return self.h_wheel * self.spin_axes_B(delta).sum(axis=0)

    def jacobian_B(self, delta: np.ndarray, normalised: bool = False) -> np.ndarray:
        """``A = dh/d delta`` (3, 8) [Nms/rad]; ``normalised`` divides by ``h_w``."""
        al, be = delta[:N_CMG], delta[N_CMG:]
        ca, sa, cb, sb = np.cos(al), np.sin(al), np.cos(be), np.sin(be)
        c = ca[:, None] * self._a + sa[:, None] * self._b
        g = -sa[:, None] * self._a + ca[:, None] * self._b
        cols = np.concatenate((cb[:, None] * g,
                               -sb[:, None] * c + cb[:, None] * self.outer_axes_B)).T
        return cols if normalised else self.h_wheel * cols

    def singularity_measure(self, delta: np.ndarray) -> float:
        """``m = sqrt(det(A_n A_n^T))`` [-]: 0 at a singular configuration."""
        A = self.jacobian_B(delta, normalised=True)
        return math.sqrt(max(float(np.linalg.det(A @ A.T)), 0.0))

    def sr_weight(self, m: float) -> float:
        """``lambda = lambda0 exp(-mu m)``."""
        return self.sr_lambda0 * math.exp(-self.sr_mu * m)

    # ------------------------------------------------------------------ steering
    def steer(self, delta: np.ndarray, h_dot_cmd_B: np.ndarray) -> SteeringOutput:
        """Gimbal rates for a body-frame momentum-rate command (singularity-robust inverse,
        then the gimbal-rate limit)."""
        A = self.jacobian_B(delta, normalised=True)
        M = A @ A.T
        m = math.sqrt(max(float(np.linalg.det(M)), 0.0))
        lam = self.sr_weight(m)
        y = np.linalg.solve(M + lam * np.eye(3), np.asarray(h_dot_cmd_B, float) / self.h_wheel)
        dd = A.T @ y
        peak = float(np.abs(dd).max())
        limited = peak > self.gimbal_rate_max
        if limited:
            dd = dd * (self.gimbal_rate_max / peak)
        return SteeringOutput(dd, self.h_wheel * (A @ dd), m, lam, limited)

    def command(self, delta: np.ndarray, u_cmd_B: np.ndarray, omega_BI_B: np.ndarray,
                on_envelope: bool | None = None) -> DGCMGOutput:
        """Delivered torque and gimbal rates for a commanded torque ``u_cmd_B`` [Nm].

        Parameters
        ----------
        delta : ndarray, shape (8,)
            Gimbal angles ``[alpha_1..4, beta_1..4]`` [rad].
        u_cmd_B, omega_BI_B : ndarray, shape (3,)
            Commanded torque [Nm] and station body rate [rad/s], body frame.
        on_envelope : bool, optional
            Force the envelope test of Eq. 5 (see :func:`zpm_models.cmg.limit_cmg_torque`).
        """
        u_cmd_B = np.asarray(u_cmd_B, float)
        h = self.momentum_B(delta)
        lim = limit_cmg_torque(u_cmd_B, h, np.asarray(omega_BI_B, float), self.h_max,
                               self.hdot_max, on_envelope)
        st = self.steer(delta, lim.h_dot_B)
        u = st.h_dot_B + cross(np.asarray(omega_BI_B, float), h)
        return DGCMGOutput(st.delta_dot, u, st.h_dot_B, lim.h_dot_B, u - u_cmd_B,
                           st.singularity_measure, st.sr_weight, lim.envelope_active,
                           lim.rate_active, st.gimbal_rate_active)

    # ------------------------------------------------------------------ scalar kernel
    def axis_params(self) -> tuple[float, ...]:
        """The 36 geometric constants ``a_i, b_i, o_i`` that open :meth:`kernel_params` (the
        C FMU follows them with its parameters as symbols)."""
        axes = np.concatenate((self._a.ravel(), self._b.ravel(), self.outer_axes_B.ravel()))
        return tuple(float(x) for x in axes)

    def kernel_params(self) -> tuple[float, ...]:
        """The constants of :meth:`command_scalar`, flattened (for the FMU's hot loop)."""
        return self.axis_params() + tuple(  # Python floats: fast, JSON-able
            float(x) for x in (self.h_wheel, self.gimbal_rate_max, self.sr_lambda0,
                               self.sr_mu, self.h_max, self.hdot_max))

    def command_scalar(self, delta: list[float], u: tuple[float, float, float],
                       w: tuple[float, float, float], on_envelope: bool | None = None
                       ) -> tuple[list[float], tuple[float, ...]]:
        """:meth:`command` in scalar Python (no numpy), for the FMU: about 10 times faster.

        Returns
        -------
        delta_dot : list of 8 floats
        rest : tuple
            ``(h1, h2, h3, hd1, hd2, hd3, u1, u2, u3, m, lambda, envelope_active,
            rate_active, gimbal_rate_active)``: momentum, delivered rate, delivered torque.
        """
        return command_kernel(self.kernel_params(), delta, u, w, on_envelope)

    # ------------------------------------------------------------------ configurations
    def gimbal_angles_for(self, h_B: np.ndarray, delta_guess: np.ndarray | None = None,
                          tol: float = 1e-12, max_iter: int = 100) -> np.ndarray:
        """Gimbal angles that realise the array momentum ``h_B`` [Nms].

        Minimum-norm Newton iterations ``delta += A^+ (h_B - h(delta))`` from
        ``delta_guess`` (default :meth:`default_angles`): each step is the smallest gimbal
        motion that removes the residual to first order, so the result stays near the guess
        (:func:`gimbal_angles_kernel`, also traced into the C FMU).

        Raises
        ------
        ValueError
            ``|h_B| > 4 h_w``, or no convergence to ``tol * h_w``.
        """
        h_B = np.asarray(h_B, float)
        if float(np.linalg.norm(h_B)) > N_CMG * self.h_wheel * (1.0 + 1e-12):
            raise ValueError(f"h_B = {h_B.tolist()}: |h_B| = {np.linalg.norm(h_B):.6g} Nms "
                             f"exceeds the array capacity 4 h_w = {N_CMG * self.h_wheel:.6g}")
        d0 = self.default_angles() if delta_guess is None else np.array(delta_guess, float)
        d, ok, r = gimbal_angles_kernel(self.kernel_params(), tuple(float(x) for x in h_B),
                                        d0.tolist(), tol, max_iter)
        if not ok:
            raise ValueError(f"no gimbal angles found for h_B = {h_B.tolist()} "
                             f"(residual {r * self.h_wheel:.3g} Nms)")
        return np.array(d)

    def default_angles(self) -> np.ndarray:
        """The start of :meth:`gimbal_angles_for`: inner gimbals at 0 (spins normal to the
        outer axes), spin ``i`` along ``o_i x o_(i-1)`` (minus their mean, projected); for
        the tetrahedron ``m = 4.26``, far from any singularity."""
        target = np.cross(self.outer_axes_B, np.roll(self.outer_axes_B, 1, axis=0))
        target -= target.mean(axis=0)
        d = np.zeros(2 * N_CMG)
        for i in range(N_CMG):
            t = target[i] - (target[i] @ self.outer_axes_B[i]) * self.outer_axes_B[i]
            d[i] = math.atan2(float(t @ self._b[i]), float(t @ self._a[i]))
        return d

    def angles_with_spins(self, spins_B: np.ndarray) -> np.ndarray:
        """Gimbal angles whose spin axes point along ``spins_B`` (4, 3) (normalised)."""
        s = np.asarray(spins_B, float)
        s = s / np.linalg.norm(s, axis=1)[:, None]
        al = np.arctan2(np.einsum("ij,ij->i", s, self._b), np.einsum("ij,ij->i", s, self._a))
        be = np.arcsin(np.clip(np.einsum("ij,ij->i", s, self.outer_axes_B), -1.0, 1.0))
        return np.concatenate((al, be))

    def saturation_angles(self, e_B: np.ndarray) -> np.ndarray:
        """The saturation singularity: every spin axis along ``e_B``, ``h = 4 h_w e``."""
        return self.angles_with_spins(np.tile(np.asarray(e_B, float), (N_CMG, 1)))

    def internal_singular_angles(self, e_B: np.ndarray) -> np.ndarray:
        """An internal singularity: spins 1, 2 along ``e_B``, 3, 4 along ``-e_B``; ``h = 0``
        and every Jacobian column is normal to ``e``."""
        e = np.asarray(e_B, float)
        return self.angles_with_spins(np.array([e, e, -e, -e]))


def _geometry(p: tuple[float, ...], delta: list[Any]
              ) -> tuple[tuple[Any, Any, Any], list[tuple[Any, Any, Any]]]:
    """``sum_i s_i`` (the momentum over ``h_w``) and the columns of ``A_n`` for ``delta``."""
    cols: list[tuple[Any, Any, Any]] = [(0.0, 0.0, 0.0)] * 8
    h1 = h2 = h3 = 0.0
    for i in range(4):
        a1, a2, a3 = p[3 * i:3 * i + 3]
        b1, b2, b3 = p[12 + 3 * i:15 + 3 * i]
        o1, o2, o3 = p[24 + 3 * i:27 + 3 * i]
        al, be = delta[i], delta[4 + i]
        ca, sa, cb, sb = cos(al), sin(al), cos(be), sin(be)
        c1, c2, c3 = ca * a1 + sa * b1, ca * a2 + sa * b2, ca * a3 + sa * b3
        h1 += cb * c1 + sb * o1
        h2 += cb * c2 + sb * o2
        h3 += cb * c3 + sb * o3
        cols[i] = (cb * (ca * b1 - sa * a1), cb * (ca * b2 - sa * a2), cb * (ca * b3 - sa * a3))
        cols[4 + i] = (cb * o1 - sb * c1, cb * o2 - sb * c2, cb * o3 - sb * c3)
    return (h1, h2, h3), cols


def _gram(cols: list[tuple[Any, Any, Any]]) -> tuple[Any, ...]:
    """Upper triangle ``(m11, m12, m13, m22, m23, m33)`` of ``A_n A_n^T``."""
    m11 = m12 = m13 = m22 = m23 = m33 = 0.0
    for x1, x2, x3 in cols:
        m11 += x1 * x1
        m12 += x1 * x2
        m13 += x1 * x3
        m22 += x2 * x2
        m23 += x2 * x3
        m33 += x3 * x3
    return m11, m12, m13, m22, m23, m33


def _sr_step(cols: list[tuple[Any, Any, Any]], n: tuple[Any, ...], r: tuple[Any, Any, Any]
             ) -> tuple[list[Any], Any]:
    """``A_n^T N^-1 r`` for the symmetric ``N`` of upper triangle ``n`` (by cofactors) and
    its largest ``|component|``."""
    n11, m12, m13, n22, m23, n33 = n
    r1, r2, r3 = r
    i11 = n22 * n33 - m23 * m23
    i12 = m13 * m23 - m12 * n33
    i13 = m12 * m23 - n22 * m13
    i22 = n11 * n33 - m13 * m13
    i23 = m12 * m13 - n11 * m23
    i33 = n11 * n22 - m12 * m12
    dn = n11 * i11 + m12 * i12 + m13 * i13
    y1 = (i11 * r1 + i12 * r2 + i13 * r3) / dn
    y2 = (i12 * r1 + i22 * r2 + i23 * r3) / dn
    y3 = (i13 * r1 + i23 * r2 + i33 * r3) / dn
    dd = [x1 * y1 + x2 * y2 + x3 * y3 for x1, x2, x3 in cols]
    peak = fabs(dd[0])
    for x in dd[1:]:
        peak = fmax(peak, fabs(x))
    return dd, peak


def command_kernel(p: tuple[float, ...], delta: list[float], u: tuple[float, float, float],
                   w: tuple[float, float, float], on_envelope: bool | None = None
                   ) -> tuple[list[float], tuple[float, ...]]:
    """Scalar implementation of :meth:`DGCMGArray.command` (see :meth:`command_scalar`);
    ``p`` is :meth:`DGCMGArray.kernel_params`.

    A kernel (:mod:`zpm_models.elementary`): ``delta``, ``u``, ``w`` and ``p`` may be floats,
    complex numbers or CasADi symbols; the branches (``m = 0`` at a singularity, the
    gimbal-rate limit, Eq. 5-6 in :func:`~zpm_models.cmg.limit_h_dot`) are ``if_else``, so
    a symbolic trace follows them. On floats the result is bit for bit the branching code's.
    """
    hw, gmax, l0, mu, hmax, hdmax = p[36:42]
    (h1, h2, h3), cols = _geometry(p, delta)
    h1, h2, h3 = hw * h1, hw * h2, hw * h3
    g1, g2, g3 = cross3(w, (h1, h2, h3))
    (e1, e2, e3), env, rate_active = limit_h_dot(
        (u[0] - g1, u[1] - g2, u[2] - g3), (h1, h2, h3), hmax, hdmax, on_envelope)
    m11, m12, m13, m22, m23, m33 = _gram(cols)
    det = (m11 * (m22 * m33 - m23 * m23) - m12 * (m12 * m33 - m23 * m13)
           + m13 * (m12 * m23 - m22 * m13))
    m = sqrt(fmax(det, 0.0))  # det < 0 only by round-off at a singularity
    lam = l0 * exp(-mu * m)
    dd, peak = _sr_step(cols, (m11 + lam, m12, m13, m22 + lam, m23, m33 + lam),
                        (e1 / hw, e2 / hw, e3 / hw))
    grate = gt(peak, gmax)
    k = gmax / if_else(grate, peak, gmax)  # 1 when not limited; no division by a zero peak
    dd = list(if_else(grate, tuple(x * k for x in dd), tuple(dd)))
    hd1 = hd2 = hd3 = 0.0
    for (x1, x2, x3), r in zip(cols, dd, strict=True):
        hd1 += x1 * r
        hd2 += x2 * r
        hd3 += x3 * r
    hd1, hd2, hd3 = hw * hd1, hw * hd2, hw * hd3
    return dd, (h1, h2, h3, hd1, hd2, hd3, hd1 + g1, hd2 + g2, hd3 + g3, m, lam, env,
                rate_active, grate)


def momentum_kernel(p: tuple[float, ...], delta: list[float]) -> tuple[float, float, float]:
    """Scalar :meth:`DGCMGArray.momentum_B`; ``p`` is :meth:`DGCMGArray.kernel_params`."""
    hw = p[36]
    h1 = h2 = h3 = 0.0
    for i in range(4):
        al, be = delta[i], delta[4 + i]
        ca, sa, cb, sb = cos(al), sin(al), cos(be), sin(be)
        h1 += cb * (ca * p[3 * i] + sa * p[12 + 3 * i]) + sb * p[24 + 3 * i]
        h2 += cb * (ca * p[3 * i + 1] + sa * p[13 + 3 * i]) + sb * p[25 + 3 * i]
        h3 += cb * (ca * p[3 * i + 2] + sa * p[14 + 3 * i]) + sb * p[26 + 3 * i]
    return hw * h1, hw * h2, hw * h3


def gimbal_angles_kernel(p: tuple[Any, ...], h_B: tuple[Any, Any, Any], delta0: list[Any],
                         tol: float = 1e-12, max_iter: int = 100
                         ) -> tuple[list[Any], Any, Any]:
    """Minimum-norm Newton iterations of :meth:`DGCMGArray.gimbal_angles_for` from
    ``delta0``: ``delta += s A_n^T (A_n A_n^T)^-1 r``, ``r = (h_B - h(delta)) / h_w``, the step
    scaled by ``s`` to at most 0.5 rad per gimbal, until ``max |r| <= tol``.

    Returns ``(delta, converged, max |r|)``. A kernel: on floats it stops at convergence;
    on CasADi symbols (the C FMU's initialization) the ``max_iter`` iterations are unrolled,
    each kept only while not yet converged.
    """
    hw = p[36]
    d = list(delta0)
    done: Any = False
    res: Any = 0.0
    for _ in range(max_iter):
        (s1, s2, s3), cols = _geometry(p, d)
        r1, r2, r3 = (h_B[0] - hw * s1) / hw, (h_B[1] - hw * s2) / hw, (h_B[2] - hw * s3) / hw
        res = fmax(fabs(r1), fmax(fabs(r2), fabs(r3)))
        done = logic_or(done, res <= tol)
        if done is True:
            return d, True, res
        step, peak = _sr_step(cols, _gram(cols), (r1, r2, r3))
        big = gt(peak, 0.5)  # at most 0.5 rad per gimbal and iteration
        k = if_else(big, 0.5 / if_else(big, peak, 1.0), 1.0)
        d = list(if_else(done, tuple(d), tuple(x + k * sx for x, sx in zip(d, step, strict=True))))
    return d, done, res


def wrap_angle(x: Any) -> Any:
    """``x`` reduced to ``[-pi, pi]``: ``math.remainder(x, 2 pi)`` on floats; on CasADi
    symbols ``fmod`` and one shift by ``2 pi``, exact (Sterbenz), so the same double."""
    if not is_symbolic(x):
        return math.remainder(x, _TWO_PI)
    import casadi

    r = casadi.fmod(x, _TWO_PI)
    r = if_else(gt(r, math.pi), r - _TWO_PI, r)
    return if_else(gt(-math.pi, r), r + _TWO_PI, r)


_TWO_PI = 2.0 * math.pi
