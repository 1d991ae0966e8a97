"""Shared base class of the zpm FMUs: typed variables with units, validation, state, XML.

``zpm build`` bundles this file into every FMU under a per-FMU module name
(``<script>_common.py``, e.g. ``zpm_plant_common``) and rewrites the slave script's
``import fmu_common`` accordingly: PythonFMU imports modules by name once per process, so two
FMUs sharing a helper module name would silently share its code.

What it adds to ``pythonfmu.Fmi2Slave``
--------------------------------------
* Variables are declared with unit, description, min/max and (for outputs) the inputs they
  depend on, from the FMU's table in ``zpm_models.interfaces`` (:meth:`ZpmSlave.declare`);
  3-vectors are ``name[1]``..``name[3]``. Values live in one flat list indexed by
  value reference, so getters/setters are list look-ups.
* The generated ``modelDescription.xml`` passes ``fmpy validate``: parameters get
  ``variability="fixed"``, every unit is declared in ``UnitDefinitions`` (with SI base-unit
  exponents), ``ModelStructure`` lists outputs with their dependencies and the
  ``InitialUnknowns``, start values are written with full (round-trip) precision.
* Bad values never crash the instance and never propagate NaN. PythonFMU 0.7.0 turns any
  Python exception into ``fmi2Fatal`` and then tears the instance down, so nothing here may
  raise. A rejected value (non-finite, out of range, a parameter after initialization, an
  unknown value reference) is not stored; an error naming the variable and the value is
  logged (status ``fmi2Error``, category ``logStatusError``) and every following ``doStep``
  returns ``fmi2Discard`` -- the only non-OK, non-fatal status PythonFMU can return -- and
  logs the errors again, leaving state and outputs untouched, until a valid value is set
  (inputs) or the instance is reset (parameters). A non-positive or non-finite step size is
  refused the same way.
* Value references are checked in every get and set, for every type: an unknown one
  (PythonFMU passes ``2**32-1`` on as ``-1``, which would index the last variable) or one of
  another type reads a neutral value / is not stored, is logged as an error naming it, and
  the following doStep returns ``fmi2Discard`` until the instance is reset. (Through the
  linux64 binary such a call already returns ``fmi2Error`` from ``pythonfmu_shim.c``, which
  checks the references against the modelDescription before PythonFMU; this is the check
  for hosts without it.)
* ``fmi2GetFMUstate``/``fmi2SetFMUstate`` save and restore every value plus the internal
  integrator state named in ``STATE_ATTRS``, bit for bit (also through serialization: JSON
  writes floats with round-trip precision). A state is checked before anything is restored:
  exactly the keys written, a value of the declared type per variable, finite numbers, and
  exactly the ``STATE_ATTRS`` with the types they have; anything else (or bytes that are not
  a state) is refused with an error, the instance unchanged. ``fmi2Reset`` re-creates the
  Python object, so an instance can be reused without re-instantiation.

Messages are only delivered when the instance was created with ``loggingOn = fmi2True``
(PythonFMU filters all messages by that flag).
"""

from __future__ import annotations

import json
import math
import sys
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, ClassVar, NamedTuple
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Initial, Fmi2Status
from pythonfmu.variables import Boolean, Integer, Real, String

__all__ = ["MAX_SUBSTEPS", "UNITS", "StepRefusedError", "Var", "ZpmSlave", "rk4_program"]

INF = math.inf
# Internal steps one doStep may take: bounds the time of one call (doStep(0, 1e12) with 1 s
# internal steps is refused, not run for days). 1e5 RK4 steps take seconds in Python.
MAX_SUBSTEPS = 100_000
# Rewritten by the build to this FMU's private package name (e.g. "zpm_plant_models").
MODELS_PACKAGE = "zpm_models"

# Unit name -> SI base-unit exponents (FMI 2.0 BaseUnit attributes).
UNITS: dict[str, dict[str, int]] = {
    "1": {},
    "s": {"s": 1},
    "m": {"m": 1},
    "m2": {"m": 2},
    "m/s": {"m": 1, "s": -1},
    "kg/m3": {"kg": 1, "m": -3},
    "m3/s2": {"m": 3, "s": -2},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "1/s": {"s": -1},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N.m/s": {"kg": 1, "m": 2, "s": -3},
    "N.m.s": {"kg": 1, "m": 2, "s": -1},
    "kg.m2": {"kg": 1, "m": 2},
}


class Var(NamedTuple):
    """Metadata of one scalar variable (index in the list = value reference)."""

    name: str
    kind: str  # "Real" | "Integer" | "Boolean"
    causality: str  # "parameter" | "input" | "output"
    unit: str | None
    description: str
    lo: float
    hi: float
    lo_open: bool
    depends: tuple[str, ...] | None  # outputs: names of the inputs they depend on directly


class StepRefusedError(Exception):
    """A doStep that is refused for a reason the message states (no traceback is logged)."""


def _rk4_substep(f: Callable[..., Sequence[Any]], y: Sequence[Any], tc: Any, half: Any,
                 dt: Any, w: Any, m: Any) -> tuple[Any, ...]:
    """One classical RK4 sub-step of ``y' = f(y, c, m)`` from ``c = tc`` (``half = dt / 2``,
    ``w = dt / 6``): the one RK4 of the FMUs, run on floats (:meth:`ZpmSlave.rk4`) or traced
    into straight-line code (:func:`rk4_program`)."""
    a = f(tuple(y), tc, m)
    b = f(tuple(yj + half * aj for yj, aj in zip(y, a, strict=True)), tc + half, m)
    c = f(tuple(yj + half * bj for yj, bj in zip(y, b, strict=True)), tc + half, m)
    d = f(tuple(yj + dt * cj for yj, cj in zip(y, c, strict=True)), tc + dt, m)
    return tuple(yj + w * (aj + 2.0 * (bj + cj) + dj)
                 for yj, aj, bj, cj, dj in zip(y, a, b, c, d, strict=True))


def _substeps(h: float, dt_max: float) -> tuple[int, float, float, float]:
    """``(nsub, dt, dt / 2, dt / 6)`` of ``ceil(h / dt_max)`` equal sub-steps; refuses more
    than :data:`MAX_SUBSTEPS` before any work."""
    ratio = h / dt_max
    if not ratio <= MAX_SUBSTEPS:
        raise StepRefusedError(f"step_size = {h!r} s would need {ratio:.3g} internal steps "
                               f"of at most max_internal_step = {dt_max!r} s; at most "
                               f"{MAX_SUBSTEPS} are allowed per doStep: take smaller "
                               "communication steps or a larger max_internal_step")
    nsub = max(1, math.ceil(ratio - 1e-9))
    dt = h / nsub
    return nsub, dt, 0.5 * dt, dt / 6.0


def rk4_program(stage: Callable[..., Sequence[Any]], n: int, n_par: int,
                mode: Callable[..., Any] | None = None,
                after: Callable[..., tuple[Sequence[Any], Any]] | None = None,
                outputs: Callable[..., Sequence[Any]] | None = None
                ) -> Callable[..., tuple[Any, ...]]:
    """The sub-step loop of :meth:`ZpmSlave.rk4_traced` for ``y' = stage(y, c, P, m)``,
    generated once by tracing the kernels (``zpm_models.pytrace``): straight-line Python,
    bit for bit the float evaluation of :func:`_rk4_substep` on the same kernels, without
    their calls, tuples and type dispatch.

    ``y`` has ``n`` floats, ``P`` (the constants of one doStep) ``n_par``. ``m = mode(y, P)``
    (a condition) is decided at the start of each sub-step and the stages are traced with
    ``m`` a Python ``True`` or ``False``, so a kernel may take its fast path; ``after(y, P)
    -> (y, flag)`` maps the state after each sub-step (shadow set, envelope projection); the
    loop returns the new ``y`` and the number of sub-steps whose flag was true, and with
    ``outputs(y, P) -> values`` the traced values of the new ``y`` as a third item (the
    FMU's outputs at the step end, in the same function call).
    """
    from zpm_models.pytrace import Recorder

    scope: dict[str, Any] = {}
    ys = [f"y{j}" for j in range(n)]
    ps = [f"p{j}" for j in range(n_par)]

    def traced(prefix: str, fn: Callable[..., Any]) -> tuple[Any, Any]:
        rec = Recorder(prefix, scope)
        out = fn(tuple(rec.var(x) for x in ys), tuple(rec.var(x) for x in ps), rec)
        return rec, out

    def substep(m: bool | None, indent: str) -> list[str]:
        def body(y: Any, P: Any, rec: Any) -> Any:
            y = _rk4_substep(lambda yy, c, mm: stage(yy, c, P, mm), y, rec.var("tc"),
                             rec.var("half"), rec.var("dt"), rec.var("w"), m)
            return after(y, P) if after is not None else (y, False)

        rec, (y, flag) = traced(f"s{int(bool(m))}_" if m is not None else "s_", body)
        lines = rec.body([*y, flag])
        lines += [f"{ys[j]} = {rec.src(v)}" for j, v in enumerate(y)]
        lines.append(f"count = count + {rec.src(flag)}")
        return [indent + x for x in lines]

    src = ["def loop(y, P, nsub, dt, half, w):", f"    {', '.join(ys)}, = y",
           f"    {', '.join(ps)}, = P" if ps else "    pass", "    count = 0",
           "    for j in range(nsub):", "        tc = j * dt"]
    if mode is None:
        src += substep(None, "        ")
    else:
        rec, m = traced("m_", lambda y, P, rec: mode(y, P))
        src += ["        " + x for x in rec.body([m])]
        src += [f"        if {rec.src(m)}:", *substep(True, "            "), "        else:",
                *substep(False, "            ")]
    if outputs is None:
        src.append(f"    return ({', '.join(ys)},), count")
    else:
        rec, out = traced("o_", lambda y, P, rec: tuple(outputs(y, P)))
        src += ["    " + x for x in rec.body(out)]
        src.append(f"    return ({', '.join(ys)},), count, ("
                   + "".join(rec.src(o) + ", " for o in out) + ")")
    text = "\n".join(src)
    exec(compile(text, "<rk4 program>", "exec"), scope)
    loop = scope["loop"]
    loop.source = text
    return loop


def _fmt(x: float) -> str:
    return repr(float(x))


_STATE_KEYS = frozenset({"v", "errors", "time", "initialized", "extra"})


def _state_value(name: str, kind: str, x: Any) -> Any:
    """``x`` as a value of type ``kind`` for the FMU state; JSON gives back ints for whole
    floats. Raises ValueError naming ``name`` unless it is one (finite for numbers)."""
    if kind == "Boolean":
        if isinstance(x, bool):
            return x
    elif kind == "String":
        if isinstance(x, str):
            return x
    elif isinstance(x, int | float) and not isinstance(x, bool):
        if kind == "Integer" and isinstance(x, int):
            return x
        if kind == "Real" and math.isfinite(x):
            return float(x)
    raise ValueError(f"{name}: expected a {'finite ' if kind == 'Real' else ''}{kind}, "
                     f"got {x!r}")


def _forget_own_modules(stem: str) -> None:
    """Drop this FMU's modules (``stem``, ``stem_*``, ``stem_models.*``) from ``sys.modules``.

    PythonFMU's loader imports the slave module by name and then re-executes the script's
    source at every instantiation. Python would keep serving the modules of the first copy
    of this FMU loaded in the process, from a folder the importer may have deleted since
    (``fmpy.simulate_fmu`` extracts to a temporary folder and removes it): module-level code
    reading files next to those modules then raises inside PythonFMU's loader, which does not
    check for it, and the process crashes at the next instantiation. Once the class is
    instantiated its module is no longer needed by name, so forgetting it makes the next
    instantiation import afresh from its own resources folder (first on ``sys.path``). The
    build refuses FMUs whose module names start with another FMU's ``stem_``.
    """
    if not stem or stem == "__main__":
        return
    prefix = stem + "_"
    for name in [m for m in sys.modules if m == stem or m.startswith(prefix)]:
        del sys.modules[name]


class ZpmSlave(Fmi2Slave):
    """Base class of the zpm slaves. Subclasses declare variables in ``__init__`` and implement
    :meth:`validate_parameters`, :meth:`initialize`, :meth:`step`.

    ``STATE_ATTRS`` names the instance attributes (floats, bools, or lists/tuples of floats)
    that belong to the FMU state besides the variable values.
    """

    STATE_ATTRS: ClassVar[tuple[str, ...]] = ()
    # model metadata every zpm FMU shares (PythonFMU reads them from the class)
    author = "zpm-cosim"
    version = "0.1.0"
    license = "MIT"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=6000.0, step_size=0.25)

    def __init__(self, **kwargs: Any) -> None:
        _forget_own_modules(type(self).__module__)
        super().__init__(**kwargs)
        self._v: list[Any] = []  # values by value reference
        self._meta: list[Var] = []
        self._vr: dict[str, int] = {}
        self._real_set: dict[int, tuple[float, float]] = {}  # settable Reals -> [lo, hi]
        self._int_set: dict[int, tuple[float, float]] = {}
        self._bool_set: dict[int, tuple[bool, bool]] = {}
        self._str_set: set[int] = set()  # settable Strings (parameters before initialization)
        self._of_kind: dict[str, set[int]] = {"Real": set(), "Integer": set(), "Boolean": set(),
                                              "String": set()}  # vrs by type, for get
        self._reals = self._of_kind["Real"]
        self._free_real: set[int] = set()  # settable Reals with the range (-inf, inf)
        self._params: set[int] = set()
        self._errors: dict[str, str] = {}  # variable (or "step_size", ...) -> message
        self._initialized = False
        self._in_init = False
        self._dirty = True  # inputs changed since the outputs were computed
        self._time = 0.0
        self._iface: Any = None  # the zpm_models.interfaces.Interface declared, if any
        self._base: Any = None  # the MissionData its mapped parameters are checked against

    # ------------------------------------------------------------------ resources
    def data_path(self, name: str) -> Path:
        """Path of a bundled data file (``data = [...]`` in fmu.toml) in *this* instance's
        resources folder.

        Use it (in ``__init__`` or ``initialize``) instead of ``Path(module.__file__)``:
        PythonFMU re-executes the slave script at every instantiation but Python keeps the
        modules it imports from the first FMU copy loaded in the process, whose folder the
        importer may have deleted since (``fmpy.simulate_fmu`` does); module-level file I/O
        would then fail inside PythonFMU's loader and crash the process.
        """
        return Path(self.resources or ".") / MODELS_PACKAGE / "data" / name

    # ------------------------------------------------------------------ declaration
    def _add(self, name: str, kind: str, causality: str, start: Any, unit: str | None,
             description: str, lo: float = -INF, hi: float = INF, lo_open: bool = False,
             depends: tuple[str, ...] | None = None, variability: str | None = None) -> int:
        if name in self._vr:
            raise ValueError(f"duplicate variable name {name!r}")
        if unit is not None and unit not in UNITS:
            raise ValueError(f"{name}: unit {unit!r} is not in UNITS")
        vr = len(self._v)
        self._v.append(start)
        self._meta.append(Var(name, kind, causality, unit, description, lo, hi, lo_open,
                              depends))
        self._vr[name] = vr
        self._of_kind[kind].add(vr)
        caus = Fmi2Causality[causality]
        if causality == "parameter":
            var, ini = Fmi2Variability.fixed, Fmi2Initial.exact
            self._params.add(vr)
        elif causality == "input":
            var = Fmi2Variability.continuous if kind == "Real" else Fmi2Variability.discrete
            ini = None
        else:
            var = Fmi2Variability.continuous if kind == "Real" else Fmi2Variability.discrete
            ini = Fmi2Initial.calculated
        if variability is not None:  # declared (zpm_models.interfaces)
            var = Fmi2Variability[variability]
        desc = f"{description} [{unit}]" if unit else description
        cls = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}[kind]
        self.register_variable(cls(name, causality=caus, variability=var, initial=ini,
                                   description=desc, getter=lambda i=vr: self._v[i],
                                   setter=lambda x, i=vr: None))
        if causality in ("parameter", "input"):
            if kind == "Real":  # an open lower bound is the next double up, inclusive
                self._real_set[vr] = (math.nextafter(lo, INF) if lo_open else lo, hi)
                if lo == -INF and hi == INF:
                    self._free_real.add(vr)
            elif kind == "Integer":
                self._int_set[vr] = (lo, hi)
            elif kind == "String":
                self._str_set.add(vr)
            else:
                self._bool_set[vr] = (False, True)
        return vr

    def real(self, name: str, causality: str, start: float, unit: str | None,
             description: str, lo: float = -INF, hi: float = INF, lo_open: bool = False,
             depends: tuple[str, ...] | None = None) -> int:
        """Declare a Real; returns its value reference."""
        return self._add(name, "Real", causality, float(start), unit, description, lo, hi,
                         lo_open, depends)

    def vec3(self, name: str, causality: str, start: Any, unit: str | None,
             description: str, lo: float = -INF, hi: float = INF,
             depends: tuple[str, ...] | None = None) -> int:
        """Declare ``name[1]``..``name[3]``; returns the value reference of ``name[1]``."""
        vals = [float(x) for x in start]
        vr0 = len(self._v)
        for k in range(3):
            self._add(f"{name}[{k + 1}]", "Real", causality, vals[k], unit,
                      f"{description}, component {k + 1}", lo, hi, False, depends)
        return vr0

    def boolean(self, name: str, causality: str, start: bool, description: str,
                depends: tuple[str, ...] | None = None) -> int:
        return self._add(name, "Boolean", causality, bool(start), None, description,
                         depends=depends)

    def integer(self, name: str, causality: str, start: int, description: str,
                lo: float = -INF, hi: float = INF,
                depends: tuple[str, ...] | None = None) -> int:
        return self._add(name, "Integer", causality, int(start), None, description, lo, hi,
                         depends=depends)

    def vec3_names(self, name: str) -> tuple[str, str, str]:
        return (f"{name}[1]", f"{name}[2]", f"{name}[3]")

    def declare(self, interface: Any, mission: Any, **sources: Any) -> None:
        """Register every variable of ``interface`` (a ``zpm_models.interfaces.Interface``),
        start values from ``mission`` and ``sources``, and set each variable's ``attr`` to
        its value reference (a list of them for matrices and 4-vectors). The mapped
        parameters are then validated against ``mission`` by :meth:`validate_parameters`."""
        self._iface, self._base = interface, mission
        vrs = [self._add(s.name, s.kind, s.causality, s.start, s.unit, s.description, s.lo,
                         s.hi, s.lo_open, s.depends, s.variability)
               for s in interface.scalars({"mission": mission, **sources})]
        k = 0
        for var in interface:
            n = len(var.names())
            setattr(self, var.attr, vrs[k:k + n] if var.shape in ("sym3", "x4") else vrs[k])
            k += n

    # ------------------------------------------------------------------ hooks for subclasses
    def validate_parameters(self) -> list[str]:
        """Cross-parameter checks at exitInitializationMode; return error messages. Here:
        the declared interface's mapped parameters, by the mission's own validators."""
        if self._iface is None:
            return []
        values = {v.name: [self._v[self._vr[n]] for n in v.names()]
                  for v in self._iface if v.causality == "parameter"}
        return self._iface.check(self._base, values)

    def initialize(self) -> None:
        """Derive internal quantities and compute the outputs at the start time."""

    def step(self, t: float, h: float) -> None:
        """Advance from ``t`` to ``t + h``; inputs are valid and finite."""
        raise NotImplementedError

    def evaluate(self) -> None:
        """Recompute direct-feedthrough outputs from the current inputs (lazy, on get)."""

    # ------------------------------------------------------------------ integration
    @staticmethod
    def rk4(f: Callable[[tuple[float, ...], float, Any], Sequence[float]], y: Sequence[float],
            h: float, dt_max: float, mode: Callable[[tuple[float, ...]], Any] | None = None
            ) -> list[float]:
        """``y`` after one communication step ``h`` of ``y' = f(y, c, m)``: classical RK4 in
        ``ceil(h / dt_max)`` equal sub-steps, ``f`` called on floats (the DGCMG FMU).

        ``c`` is the time since the step start. ``m = mode(y)`` is decided at the start of
        each sub-step and kept for its four stages (e.g. on the momentum envelope or not, as
        an event-driven integrator would). Raises :class:`StepRefusedError`, before any work,
        if more than :data:`MAX_SUBSTEPS` sub-steps would be needed.
        """
        nsub, dt, half, w = _substeps(h, dt_max)
        y = tuple(y)
        for j in range(nsub):
            y = _rk4_substep(f, y, j * dt, half, dt, w, None if mode is None else mode(y))
        return list(y)

    @staticmethod
    def rk4_traced(loop: Callable[..., tuple[Any, ...]], y: Sequence[float],
                   P: Sequence[float], h: float, dt_max: float) -> tuple[Any, ...]:
        """:meth:`rk4` with a :func:`rk4_program` ``loop`` (the plant and CMG FMUs): the new
        ``y``, the number of sub-steps whose ``after`` flag was set (and the ``outputs``)."""
        out = loop(y, P, *_substeps(h, dt_max))
        return (list(out[0]), *out[1:])

    def output_slice(self, names: Sequence[str]) -> slice:
        """The scalars of the declared variables ``names`` (of the interface, found through
        their ``attr``: a subclass may register them under other names) as one slice of the
        values, for a traced function's outputs stored in one assignment; they must be
        declared consecutively."""
        by_name = self._iface.by_name()
        vrs: list[int] = []
        for name in names:
            first = getattr(self, by_name[name].attr)
            vrs += range(first, first + len(by_name[name].names()))
        if vrs != list(range(vrs[0], vrs[0] + len(vrs))):
            raise ValueError(f"{type(self).__name__}: {list(names)} are not declared "
                             "consecutively (zpm_models.interfaces)")
        return slice(vrs[0], vrs[0] + len(vrs))

    # ------------------------------------------------------------------ logging
    def error(self, key: str, msg: str) -> None:
        """Record and log an error; the next doStep returns fmi2Discard."""
        self._errors[key] = msg
        self.log(msg.replace("%", " percent"), Fmi2Status.error)

    def _describe_range(self, vr: int) -> str:
        m = self._meta[vr]
        if m.kind in ("Boolean", "String"):
            return f"a {m.kind}"
        if m.lo == -INF and m.hi == INF:
            return "finite"
        left = "(" if m.lo_open else "["
        unit = f" {m.unit}" if m.unit and m.unit != "1" else ""
        return f"finite and in {left}{m.lo:g}, {m.hi:g}]{unit}"

    def _reject(self, vr: int, x: Any, kind: str) -> None:
        known = isinstance(vr, int) and 0 <= vr < len(self._meta)
        if not known or self._meta[vr].kind != kind:
            key = self._meta[vr].name if known else f"vr{vr}"
            self.error(key, f"{self._unknown(f'set{kind}', vr, kind)} (value {x!r})")
            return
        m = self._meta[vr]
        if m.causality == "output":
            self.error(m.name, f"{m.name} is an output and cannot be set (got {x!r})")
        elif vr in self._params and self._initialized:
            self.error(m.name, f"{m.name} is a fixed parameter and cannot be changed after "
                               f"initialization (got {x!r}); reset the instance")
        else:
            self.error(m.name, f"{m.name} = {x!r} rejected: must be {self._describe_range(vr)}")

    # ------------------------------------------------------------------ FMI get/set
    def _refresh(self) -> None:
        """Bring the outputs up to date before a get: after initialization the feedthrough
        outputs (``evaluate``); in initialization mode all outputs, from the current
        parameters and inputs (the InitialUnknowns), if the parameters are valid."""
        self._dirty = False
        if self._initialized:
            self._safe(self.evaluate)
        elif self._in_init:
            try:  # a preview: errors are reported by exitInitializationMode
                if not self.validate_parameters():
                    self.initialize()
                    self.evaluate()
            except Exception:
                pass
            self._dirty = False

    def _unknown(self, op: str, vr: int, kind: str) -> str:
        """Why ``vr`` is not a ``kind`` variable (the message names the reference as the
        importer passed it: PythonFMU hands 2**32-1 over as -1)."""
        if isinstance(vr, int) and 0 <= vr < len(self._meta):
            m = self._meta[vr]
            return f"{op}: value reference {vr} is {m.name}, a {m.kind} variable, not {kind}"
        shown = vr & 0xFFFFFFFF if isinstance(vr, int) else vr
        return f"{op}: unknown value reference {shown!r} (this FMU has {len(self._meta)})"

    def _get(self, vrs: list[int], kind: str, default: Any) -> list[Any]:
        """Values of ``vrs``, all of type ``kind``; an unknown or mistyped reference is
        logged as an error, reads ``default`` and makes the next doStep refuse."""
        if self._dirty:
            self._refresh()
        v = self._v
        ok = self._of_kind[kind]
        if ok.issuperset(vrs):
            return [v[i] for i in vrs]
        for vr in vrs:
            if vr not in ok:
                self.error(f"get{kind}:vr{vr}", self._unknown(f"get{kind}", vr, kind))
        return [v[i] if i in ok else default for i in vrs]

    def get_real(self, vrs: list[int]) -> list[float]:
        if self._dirty:
            self._refresh()
        if self._reals.issuperset(vrs):  # the hot path of _get, without its call
            v = self._v
            return [v[i] for i in vrs]
        return self._get(vrs, "Real", 0.0)

    def get_integer(self, vrs: list[int]) -> list[int]:
        return [int(x) for x in self._get(vrs, "Integer", 0)]

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        return [bool(x) for x in self._get(vrs, "Boolean", False)]

    def get_string(self, vrs: list[int]) -> list[str]:
        return self._get(vrs, "String", "")

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        # Hot path: unbounded settable Reals (every input of the zpm FMUs) and finite values
        # (a finite sum; an overflowing one takes the checks below), no error to clear.
        total = sum(values)
        if total - total == 0.0 and not self._errors and self._free_real.issuperset(vrs):
            v = self._v
            for vr, x in zip(vrs, values, strict=False):
                v[vr] = x
            self._dirty = True
            return
        chk = self._real_set
        v = self._v
        errors = self._errors
        meta = self._meta
        for vr, x in zip(vrs, values, strict=False):
            b = chk.get(vr)
            # x - x == 0 rejects NaN and +-inf; the bounds are inclusive
            if b is not None and x - x == 0.0 and b[0] <= x <= b[1]:
                v[vr] = x
                if errors:
                    errors.pop(meta[vr].name, None)
            else:
                self._reject(vr, x, "Real")
        self._dirty = True

    def _set_discrete(self, vrs: list[int], values: list[Any], kind: str) -> None:
        settable = self._int_set if kind == "Integer" else self._bool_set
        conv = int if kind == "Integer" else bool
        for vr, x in zip(vrs, values, strict=False):
            b = settable.get(vr)
            if b is not None and b[0] <= x <= b[1]:
                self._v[vr] = conv(x)
                self._errors.pop(self._meta[vr].name, None)
            else:
                self._reject(vr, x, kind)
        self._dirty = True

    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        self._set_discrete(vrs, values, "Integer")

    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        self._set_discrete(vrs, values, "Boolean")

    def set_string(self, vrs: list[int], values: list[str]) -> None:
        for vr, x in zip(vrs, values, strict=False):
            if vr in self._str_set and isinstance(x, str):
                self._v[vr] = x
                self._errors.pop(self._meta[vr].name, None)
            else:
                self._reject(vr, x, "String")
        self._dirty = True

    def _lock_parameters(self) -> None:
        for vr in self._params:
            self._real_set.pop(vr, None)
            self._free_real.discard(vr)
            self._int_set.pop(vr, None)
            self._bool_set.pop(vr, None)
            self._str_set.discard(vr)

    # ------------------------------------------------------------------ FMI life cycle
    def _safe(self, f: Any, *args: Any) -> bool:
        """Run ``f``; log an unexpected exception as an error instead of raising."""
        try:
            f(*args)
            return True
        except Exception as exc:  # never let an exception reach PythonFMU (fmi2Fatal)
            tb = traceback.format_exc(limit=4)
            self.error("internal", f"{type(self).__name__}: internal error {exc!r}\n{tb}")
            return False

    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        if start_time - start_time == 0.0:
            self._time = float(start_time)
        else:
            self.error("startTime", f"setupExperiment: startTime = {start_time!r} must be "
                                    "finite")

    def enter_initialization_mode(self) -> None:
        self._in_init = True
        self._dirty = True

    def exit_initialization_mode(self) -> None:
        msgs = []
        try:
            msgs = self.validate_parameters()
        except Exception as exc:
            msgs = [f"parameter validation failed: {exc!r}"]
        for i, msg in enumerate(msgs):
            self.error(f"parameters{i}", msg)
        if not msgs:
            self._safe(self.initialize)
        self._lock_parameters()
        self._initialized = True
        self._in_init = False
        self._dirty = True

    def do_step(self, current_time: float, step_size: float) -> bool:
        if not (step_size - step_size == 0.0 and step_size > 0.0):
            self.log(f"doStep: step_size = {step_size!r} rejected: must be finite and > 0 s",
                     Fmi2Status.error)
            return False
        if not self._initialized:
            self.log("doStep called before exitInitializationMode", Fmi2Status.error)
            return False
        if abs(current_time - self._time) > 1e-9 * max(1.0, abs(self._time)):
            self.log(f"doStep: currentCommunicationPoint = {current_time!r} does not match the "
                     f"FMU time {self._time!r} s (roll back with fmi2SetFMUstate first)",
                     Fmi2Status.error)
            return False
        if self._errors and self._dirty:  # new inputs may clear an output error
            self._safe(self.evaluate)
            self._dirty = False
        if self._errors:
            for msg in self._errors.values():
                self.log(f"doStep at t = {current_time!r} s refused: {msg}".replace("%", " "),
                         Fmi2Status.error)
            return False
        try:
            self.step(current_time, step_size)
        except StepRefusedError as exc:
            self.log(f"doStep at t = {current_time!r} s refused: {exc}", Fmi2Status.error)
            return False
        except Exception as exc:
            tb = traceback.format_exc(limit=4)
            self.log(f"doStep at t = {current_time!r} s failed: {exc!r}\n{tb}",
                     Fmi2Status.error)
            return False
        self._time = current_time + step_size
        self._dirty = True
        return True

    # ------------------------------------------------------------------ FMU state
    def _get_fmu_state(self) -> dict[str, Any]:
        extra = {}
        for a in self.STATE_ATTRS:
            x = getattr(self, a)
            extra[a] = list(x) if isinstance(x, list | tuple) else x
        return {"v": list(self._v), "errors": dict(self._errors), "time": self._time,
                "initialized": self._initialized, "extra": extra}

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> Any:
        """Deserialize; bytes that are not a state give a marker ``_set_fmu_state`` refuses
        (raising here would be fatal)."""
        try:
            return json.loads(bytes(state).decode("utf-8"))
        except Exception as exc:
            return {"not a serialized state": repr(exc)}

    def _check_fmu_state(self, state: Any) -> tuple[list[Any], dict[str, Any]]:
        """The values and extra attributes of ``state``, checked: exactly the keys
        :meth:`_get_fmu_state` writes, one value of the declared type per variable, finite
        numbers, and exactly the ``STATE_ATTRS``, each of the type it has now."""
        if not isinstance(state, dict) or set(state) != _STATE_KEYS:
            keys = sorted(state) if isinstance(state, dict) else type(state).__name__
            raise ValueError(f"expected the keys {sorted(_STATE_KEYS)}, got {keys}")
        v, extra = state["v"], state["extra"]
        if not isinstance(v, list) or len(v) != len(self._v):
            raise ValueError(f"v: expected a list of {len(self._v)} values")
        vals = [_state_value(m.name, m.kind, x) for m, x in zip(self._meta, v, strict=True)]
        errors = state["errors"]
        if not (isinstance(errors, dict) and all(
                isinstance(k, str) and isinstance(x, str) for k, x in errors.items())):
            raise ValueError("errors: expected a table of messages")
        _state_value("time", "Real", state["time"])
        _state_value("initialized", "Boolean", state["initialized"])
        if not isinstance(extra, dict) or set(extra) != set(self.STATE_ATTRS):
            raise ValueError(f"extra: expected the keys {sorted(self.STATE_ATTRS)}, got "
                             f"{sorted(extra) if isinstance(extra, dict) else extra!r}")
        attrs = {}
        for a, x in extra.items():
            now = getattr(self, a)
            if isinstance(now, list | tuple):
                if not isinstance(x, list):
                    raise ValueError(f"{a}: expected a list of numbers, got {x!r}")
                attrs[a] = [_state_value(a, "Real", y) for y in x]
            else:
                kind = "Boolean" if isinstance(now, bool) else (
                    "Integer" if isinstance(now, int) else "Real")
                attrs[a] = _state_value(a, kind, x)
        return vals, attrs

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        """Restore a state of :meth:`_get_fmu_state`; anything else is refused with an error
        (the instance keeps its state, the next doStep is refused)."""
        try:
            vals, attrs = self._check_fmu_state(state)
        except Exception as exc:
            self.error("fmu_state", f"setFMUstate: invalid state refused: {exc}")
            return
        self._v = vals
        self._errors = dict(state["errors"])
        self._time = float(state["time"])
        if state["initialized"] and not self._initialized:
            self._lock_parameters()
        self._initialized = state["initialized"]
        if self._initialized:
            self._in_init = False
        for a, x in attrs.items():
            setattr(self, a, x)
        self._dirty = True

    # ------------------------------------------------------------------ model description
    def to_xml(self, model_options: dict[str, str] | None = None) -> Element:
        """PythonFMU's XML, completed so that ``fmpy validate`` finds no problems."""
        root = super().to_xml(model_options or {})
        used = sorted({m.unit for m in self._meta if m.unit})
        ud = Element("UnitDefinitions")
        for u in used:
            unit = SubElement(ud, "Unit", name=u)
            SubElement(unit, "BaseUnit", {k: str(e) for k, e in UNITS[u].items()})
        children = list(root)
        idx = [c.tag for c in children].index("CoSimulation") + 1
        root.insert(idx, ud)

        mv = root.find("ModelVariables")
        for sv, m, start in zip(list(mv), self._meta, self._v, strict=True):
            typ = sv[0]
            if m.kind == "Real":
                if m.unit:
                    typ.set("unit", m.unit)
                if m.causality != "output":
                    typ.set("start", _fmt(start))
            if m.kind in ("Real", "Integer"):
                if m.lo != -INF:
                    typ.set("min", _fmt(m.lo) if m.kind == "Real" else str(int(m.lo)))
                if m.hi != INF:
                    typ.set("max", _fmt(m.hi) if m.kind == "Real" else str(int(m.hi)))

        old = root.find("ModelStructure")
        root.remove(old)
        ms = SubElement(root, "ModelStructure")
        outs = [i for i, m in enumerate(self._meta) if m.causality == "output"]
        if outs:
            o = SubElement(ms, "Outputs")
            for i in outs:
                attrib = {"index": str(i + 1)}
                deps = self._meta[i].depends
                if deps is not None:
                    attrib["dependencies"] = " ".join(str(self._vr[d] + 1) for d in deps)
                    attrib["dependenciesKind"] = " ".join("dependent" for _ in deps)
                SubElement(o, "Unknown", attrib)
            iu = SubElement(ms, "InitialUnknowns")
            for i in outs:
                SubElement(iu, "Unknown", {"index": str(i + 1)})
        return root
