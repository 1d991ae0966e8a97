"""Mission data of Section 4: the -90 deg ZPM of Bhatt (2007) as flown in the paper.

One immutable, validated object, :class:`MissionData`, carries everything the physics and
the guidance need: orbit rate, inertia (Eq. 31), CMG limits, aerodynamic parameters,
Table 1 boundary conditions, the time span and the controller gains (Eq. 32 and Section 4).

All quantities are SI. Vectors are in the body frame b unless their name says otherwise.
Arrays are stored read-only so that a ``MissionData`` can be shared safely.
"""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

__all__ = [
    "DGCMG_RANGES",
    "RANGES",
    "AeroParams",
    "BoundaryConditions",
    "CMGLimits",
    "GuidanceGains",
    "MissionData",
    "MissionDataError",
    "Range",
    "check_scalar",
    "paper_mission",
]

EARTH_MU = 3.986004418e14  # [m^3/s^2] gravitational parameter
EARTH_RATE = 7.2921159e-5  # [rad/s] sidereal rotation rate


class MissionDataError(ValueError):
    """Invalid mission data; the message names the field and the allowed range.

    ``field`` is the dotted path of the field (``"gains.k_a"``), the message's first word.
    """

    @property
    def field(self) -> str:
        return str(self).split(":", 1)[0]


class Range(NamedTuple):
    """Allowed interval of a scalar field (or of each component of a vector field)."""

    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    hi_open: bool = False


# The one table of the scalar ranges, by dotted field path: the validators below and every
# FMU parameter mapped to a field (zpm_models.interfaces) read it.
RANGES: dict[str, Range] = {
    "orbit_rate": Range(0.0, 0.1, lo_open=True),
    # per diagonal entry: necessary for positive definiteness, checkable entry by entry
    "inertia_B": Range(0.0, lo_open=True),
    "cmg.h_max": Range(0.0, lo_open=True),
    "cmg.hdot_max": Range(0.0, lo_open=True),
    "aero.area": Range(0.0),
    "aero.drag_coefficient": Range(0.0),
    "aero.density": Range(0.0),
    "aero.earth_rate": Range(0.0, 1e-3),
    "aero.inclination": Range(0.0, math.pi),
    "aero.arg_latitude0": Range(-2 * math.pi, 2 * math.pi),
    "aero.earth_mu": Range(0.0, lo_open=True),
    # per component: a station turning at 1 rad/s is far outside the ZPM regime (1e-3)
    "boundary.omega0_BI_B": Range(-1.0, 1.0),
    # k_a C^T R dH with |dH| ~ 1e4 Nms: above 1e-3 delta_sigma leaves the MRP range
    "gains.k_a": Range(0.0, 1e-3),
    "gains.k_r1": Range(-100.0, 100.0),
    "gains.k_r2": Range(-100.0, 100.0),
    "gains.omega_n": Range(0.0, 10.0, lo_open=True),
    "gains.zeta": Range(0.0, 10.0, lo_open=True),
    "plan_rate_factor": Range(0.0, 1.0, lo_open=True),
}

# The double-gimbal array's own parameters (zpm_models.dgcmg.DGCMGArray and the ZpmDgcmg
# FMU, which both read this table): no MissionData field, so not in RANGES.
DGCMG_RANGES: dict[str, Range] = {
    "h_wheel": Range(0.0, lo_open=True),  # [Nms] each of the four wheels
    # [rad/s]; 10 rad/s is far beyond any CMG gimbal (ISS: 0.1 rad/s)
    "gimbal_rate_max": Range(0.0, 10.0, lo_open=True),
    # [-] lambda = lambda0 exp(-mu m): a weight above 1 would swamp A A^T (entries ~1)
    "sr_lambda0": Range(0.0, 1.0),
    "sr_mu": Range(0.0, 1e3),
    "h_max": RANGES["cmg.h_max"],  # Eq. 5-6 as in the mission
    "hdot_max": RANGES["cmg.hdot_max"],
}


def _vector(name: str, value: Any, length: int = 3) -> np.ndarray:
    """A read-only finite vector; its components in ``RANGES[name]`` if listed."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise MissionDataError(f"{name}: expected {length} real numbers, got {value!r}") from exc
    if arr.shape != (length,):
        raise MissionDataError(f"{name}: expected shape ({length},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise MissionDataError(f"{name}: every component must be finite, got {arr.tolist()}")
    if name in RANGES:
        for x in arr:
            _scalar(name, x)
    arr.setflags(write=False)
    return arr


def _scalar(name: str, value: Any, ranges: dict[str, Range] = RANGES) -> float:
    """``value`` as a float in ``ranges[name]`` (default: any finite number)."""
    lo, hi, lo_open, hi_open = ranges.get(name, Range())
    if isinstance(value, bool | str):  # float("1e-3") and float(True) would pass
        raise MissionDataError(f"{name}: expected a real number (SI units, no unit text), "
                               f"got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise MissionDataError(f"{name}: expected a real number, got {value!r}") from exc
    below = x <= lo if lo_open else x < lo
    above = x >= hi if hi_open else x > hi
    if not math.isfinite(x) or below or above:
        left = "(" if lo_open else "["
        right = ")" if hi_open else "]"
        raise MissionDataError(f"{name}: must be in {left}{lo:g}, {hi:g}{right}, got {x!r}")
    return x


def check_scalar(name: str, value: Any, ranges: dict[str, Range]) -> float:
    """``value`` as a float in ``ranges[name]``, else :class:`MissionDataError` naming
    ``name`` and the range (for parameters outside ``MissionData``, e.g. DGCMG_RANGES)."""
    return _scalar(name, value, ranges)


def _set(obj: object, name: str, value: Any) -> None:
    object.__setattr__(obj, name, value)


def _inertia(name: str, value: Any) -> np.ndarray:
    try:
        J = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise MissionDataError(f"{name}: expected a 3x3 real matrix, got {value!r}") from exc
    if J.shape != (3, 3):
        raise MissionDataError(f"{name}: expected shape (3, 3), got shape {J.shape}")
    if not np.all(np.isfinite(J)):
        raise MissionDataError(f"{name}: every entry must be finite")
    if not np.allclose(J, J.T, rtol=1e-12, atol=0.0):
        raise MissionDataError(f"{name}: must be symmetric (J == J^T), got {J.tolist()}")
    eig = np.linalg.eigvalsh(J)
    if eig[0] <= 0.0:
        raise MissionDataError(
            f"{name}: must be positive definite (eigenvalues in (0, inf)), got {eig.tolist()}")
    # Triangle inequality of principal moments: a physical rigid body.
    if eig[0] + eig[1] < eig[2] * (1 - 1e-12):
        raise MissionDataError(
            f"{name}: principal moments must satisfy J1 + J2 >= J3, got {eig.tolist()}")
    J.setflags(write=False)
    return J


def _from_mapping(cls: type, data: Mapping[str, Any], where: str) -> Any:
    if not isinstance(data, Mapping):
        raise MissionDataError(f"{where}: expected a table of fields, got {type(data).__name__}")
    names = {f.name for f in fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise MissionDataError(f"{where}: unknown key(s) {unknown}; allowed: {sorted(names)}")
    return cls(**data)


def _require_all(cls: type, data: Any, prefix: str) -> None:
    """A mission file states every field (defaults are the paper's, not this mission's)."""
    if not isinstance(data, Mapping):
        return  # _from_mapping names the type error
    for f in fields(cls):
        name = prefix + f.name
        if f.name not in data:
            raise MissionDataError(f"{name}: missing (a mission file gives every field; "
                                   f"'zpm mission --write M.toml' writes a complete one)")
        if isinstance(f.type, str) and f.type in _NESTED:
            _require_all(_NESTED[f.type], data[f.name], name + ".")


def _to_plain(obj: Any) -> Any:
    if dataclasses.is_dataclass(obj):
        return {f.name: _to_plain(getattr(obj, f.name)) for f in fields(obj)}
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return obj


@dataclass(frozen=True)
class CMGLimits:
    """CMG array limits, Eq. 5-6 [Nms], [Nm]."""

    h_max: float = 19524.0
    hdot_max: float = 271.16

    def __post_init__(self) -> None:
        _set(self, "h_max", _scalar("cmg.h_max", self.h_max))
        _set(self, "hdot_max", _scalar("cmg.hdot_max", self.hdot_max))


@dataclass(frozen=True)
class AeroParams:
    """Simplified aerodynamic model of Section 4 and the rotating atmosphere.

    The orbit is circular with inclination ``inclination`` [rad]; the argument of latitude
    at t0 is ``arg_latitude0`` [rad]. With ``rotating_atmosphere`` false the air is at rest in
    the inertial frame; otherwise it co-rotates with the Earth at ``earth_rate`` [rad/s].
    """

    area: float = 500.0  # [m^2] constant projected area
    drag_coefficient: float = 2.2  # [-]
    density: float = 2e-11  # [kg/m^3]
    r_cp_B: np.ndarray = field(default_factory=lambda: np.array([-9.70, 1.71, 1.74]))  # [m]
    rotating_atmosphere: bool = True
    earth_rate: float = EARTH_RATE  # [rad/s]
    inclination: float = math.radians(51.6)  # [rad]
    arg_latitude0: float = 0.0  # [rad]
    earth_mu: float = EARTH_MU  # [m^3/s^2], gives the orbit radius from n

    def __post_init__(self) -> None:
        _set(self, "area", _scalar("aero.area", self.area))
        _set(self, "drag_coefficient",
             _scalar("aero.drag_coefficient", self.drag_coefficient))
        _set(self, "density", _scalar("aero.density", self.density))
        _set(self, "r_cp_B", _vector("aero.r_cp_B", self.r_cp_B))
        if not isinstance(self.rotating_atmosphere, bool):
            raise MissionDataError(
                "aero.rotating_atmosphere: must be true or false, "
                f"got {self.rotating_atmosphere!r}")
        _set(self, "earth_rate", _scalar("aero.earth_rate", self.earth_rate))
        _set(self, "inclination", _scalar("aero.inclination", self.inclination))
        _set(self, "arg_latitude0",
             _scalar("aero.arg_latitude0", self.arg_latitude0))
        _set(self, "earth_mu", _scalar("aero.earth_mu", self.earth_mu))


@dataclass(frozen=True)
class BoundaryConditions:
    """Nominal initial and terminal states, Table 1.

    ``sigma_BO`` are MRPs of b relative to o, ``omega_BI_B`` the inertial angular velocity of
    the body in body components [rad/s], ``h_cmg_B`` the CMG momentum in body components [Nms].
    """

    sigma0_BO: np.ndarray = field(
        default_factory=lambda: np.array([0.1352, -0.4144, 0.5742]) * 1e-1)
    omega0_BI_B: np.ndarray = field(
        default_factory=lambda: np.array([-0.2541, -1.1145, 0.0826]) * 1e-3)
    h0_cmg_B: np.ndarray = field(
        default_factory=lambda: np.array([-0.6725, -0.2373, -5.2768]) * 1e3)
    sigmaf_BO: np.ndarray = field(
        default_factory=lambda: np.array([-0.3636, -0.2063, -4.1360]) * 1e-1)
    omegaf_BI_B: np.ndarray = field(
        default_factory=lambda: np.array([1.1353, 0.0030, -0.1571]) * 1e-3)
    hf_cmg_B: np.ndarray = field(
        default_factory=lambda: np.array([-0.0122, -4.8226, -0.1830]) * 1e3)

    def __post_init__(self) -> None:
        for f in fields(self):
            _set(self, f.name, _vector(f"boundary.{f.name}", getattr(self, f.name)))
        for name in ("sigma0_BO", "sigmaf_BO"):
            s = float(np.linalg.norm(getattr(self, name)))
            if s > 1.0:
                raise MissionDataError(
                    f"boundary.{name}: MRP norm must be in [0, 1] (short rotation set), got {s:g}")


@dataclass(frozen=True)
class GuidanceGains:
    """Trajectory adjusting (Eq. 17-18) and tracking (Eq. 32) gains of Section 4."""

    k_a: float = 5e-8  # [-] LTAC/RTAC gain, K_a = k_a I
    k_r1: float = 1.6  # [-] RTAC coupling, Eq. 18
    k_r2: float = 1.6  # [-]
    omega_n: float = 0.01  # [rad/s] tracking bandwidth
    zeta: float = 0.707  # [-] tracking damping ratio

    def __post_init__(self) -> None:
        _set(self, "k_a", _scalar("gains.k_a", self.k_a))
        _set(self, "k_r1", _scalar("gains.k_r1", self.k_r1))
        _set(self, "k_r2", _scalar("gains.k_r2", self.k_r2))
        _set(self, "omega_n", _scalar("gains.omega_n", self.omega_n))
        _set(self, "zeta", _scalar("gains.zeta", self.zeta))

    @property
    def k_p(self) -> float:
        """Proportional tracking gain, Eq. 32: k_p = -omega_n^2."""
        return -self.omega_n**2

    @property
    def k_d(self) -> float:
        """Derivative tracking gain, Eq. 32: k_d = -2 omega_n zeta."""
        return -2.0 * self.omega_n * self.zeta


@dataclass(frozen=True)
class MissionData:
    """Everything Section 4 specifies about the ZPM mission.

    Parameters
    ----------
    orbit_rate:
        n [rad/s], circular orbit.
    inertia_B:
        J [kg m^2] in body axes, Eq. 31; symmetric positive definite.
    cmg, aero, boundary, gains:
        See :class:`CMGLimits`, :class:`AeroParams`, :class:`BoundaryConditions`,
        :class:`GuidanceGains`.
    t0, tf:
        Maneuver start and end [s], tf > t0.
    plan_rate_factor:
        The planner tightens Eq. 6 to ``plan_rate_factor * hdot_max`` (0.8 in Section 4).
    """

    orbit_rate: float = 1.1461e-3
    inertia_B: np.ndarray = field(default_factory=lambda: np.array([
        [24180443.0, 3780010.0, 3896127.0],
        [3780010.0, 37607882.0, -1171169.0],
        [3896127.0, -1171169.0, 51562389.0],
    ]))
    cmg: CMGLimits = field(default_factory=CMGLimits)
    aero: AeroParams = field(default_factory=AeroParams)
    boundary: BoundaryConditions = field(default_factory=BoundaryConditions)
    gains: GuidanceGains = field(default_factory=GuidanceGains)
    t0: float = 0.0
    tf: float = 6000.0
    plan_rate_factor: float = 0.8

    def __post_init__(self) -> None:
        _set(self, "orbit_rate", _scalar("orbit_rate", self.orbit_rate))
        _set(self, "inertia_B", _inertia("inertia_B", self.inertia_B))
        for name, cls in (("cmg", CMGLimits), ("aero", AeroParams),
                          ("boundary", BoundaryConditions), ("gains", GuidanceGains)):
            value = getattr(self, name)
            if isinstance(value, Mapping):
                _set(self, name, _from_mapping(cls, value, name))
            elif not isinstance(value, cls):
                raise MissionDataError(
                    f"{name}: expected {cls.__name__}, got {type(value).__name__}")
        _set(self, "t0", _scalar("t0", self.t0))
        _set(self, "tf", _scalar("tf", self.tf))
        if self.tf <= self.t0:
            raise MissionDataError(f"tf: must be in ({self.t0:g}, inf) (after t0), got {self.tf:g}")
        _set(self, "plan_rate_factor",
             _scalar("plan_rate_factor", self.plan_rate_factor))
        for name in ("h0_cmg_B", "hf_cmg_B"):
            h = float(np.linalg.norm(getattr(self.boundary, name)))
            if h > self.cmg.h_max:
                raise MissionDataError(
                    f"boundary.{name}: norm must be in [0, cmg.h_max = {self.cmg.h_max:g}] Nms, "
                    f"got {h:g}")

    # ------------------------------------------------------------------ derived quantities
    @property
    def orbit_radius(self) -> float:
        """Circular orbit radius [m] from n: r = (mu / n^2)^(1/3)."""
        return (self.aero.earth_mu / self.orbit_rate**2) ** (1.0 / 3.0)

    @property
    def duration(self) -> float:
        """tf - t0 [s]."""
        return self.tf - self.t0

    def replace(self, **changes: Any) -> MissionData:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def with_inertia_scale(self, scale: float | np.ndarray) -> MissionData:
        """A copy whose inertia is ``scale * J`` (scalar) or scaled principal moments."""
        if np.ndim(scale) == 0:
            return self.replace(inertia_B=float(scale) * self.inertia_B)
        w, V = np.linalg.eigh(self.inertia_B)
        return self.replace(inertia_B=V @ np.diag(w * np.asarray(scale, float)) @ V.T)

    # ------------------------------------------------------------------ (de)serialisation
    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (lists for arrays), suitable for JSON or TOML."""
        return _to_plain(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> MissionData:
        """Build from a nested mapping; unknown keys are errors, missing keys take defaults."""
        return _from_mapping(cls, data, "mission")

    def save(self, path: str | Path) -> None:
        """Write as JSON or TOML (by suffix), atomically."""
        path = Path(path)
        if path.suffix == ".toml":
            import tomli_w

            text = tomli_w.dumps(self.to_dict())
        else:
            text = json.dumps(self.to_dict(), indent=2)
        from .atomic import atomic_write_text  # not at import time: FMUs bundle this module

        atomic_write_text(path, text)

    @classmethod
    def load(cls, path: str | Path) -> MissionData:
        """Read a JSON or TOML mission file (by suffix); every field must be present.

        Raises
        ------
        MissionDataError
            ``"<file>: <field>: <reason>"``: unreadable file, a missing or unknown field, a
            value of the wrong type or outside its range.
        """
        path = Path(path)
        try:
            text = path.read_text()
            data = tomllib.loads(text) if path.suffix == ".toml" else json.loads(text)
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError, ValueError) as exc:
            raise MissionDataError(f"{path}: cannot read the mission file: {exc}") from None
        try:
            _require_all(cls, data, "")
            return cls.from_dict(data)
        except MissionDataError as exc:
            raise MissionDataError(f"{path}: {exc}") from None

    def fingerprint(self) -> str:
        """SHA-256 of the canonical JSON form: identifies the mission in data files."""
        import hashlib

        return hashlib.sha256(
            json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()


def paper_mission() -> MissionData:
    """The mission exactly as Section 4 states it."""
    return MissionData()


_NESTED = {"CMGLimits": CMGLimits, "AeroParams": AeroParams,
           "BoundaryConditions": BoundaryConditions, "GuidanceGains": GuidanceGains}
