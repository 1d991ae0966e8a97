"""Shared base class of the zpm FMUs: typed variables with units, validation, state, XML.

``zpm build`` bundles this file into every FMU under a per-FMU module name
(``<script>_common.py``, e.g. ``zpm_plant_common``) and rewrites the slave script's
``import fmu_common`` accordingly: PythonFMU imports modules by name once per process, so two
FMUs sharing a helper module name would silently share its code.

What it adds to ``pythonfmu.Fmi2Slave``
--------------------------------------
* Variables are declared with unit, description, min/max and (for outputs) the inputs they
  depend on; 3-vectors are ``name[1]``..``name[3]``. Values live in one flat list indexed by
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
* ``fmi2GetFMUstate``/``fmi2SetFMUstate`` save and restore every value plus the internal
  integrator state named in ``STATE_ATTRS``, bit for bit (also through serialization: JSON
  writes floats with round-trip precision). ``fmi2Reset`` re-creates the Python object, so
  an instance can be reused without re-instantiation.

Messages are only delivered when the instance was created with ``loggingOn = fmi2True``
(PythonFMU filters all messages by that flag).
"""

from __future__ import annotations

import functools
import math
import sys
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, ClassVar, NamedTuple
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability
from pythonfmu.enums import Fmi2Initial, Fmi2Status
from pythonfmu.variables import Boolean, Integer, Real

__all__ = ["MAX_SUBSTEPS", "UNITS", "StepRefusedError", "Var", "ZpmSlave"]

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


@functools.cache
def _rk4_loop(n: int) -> Callable[..., tuple[float, ...]]:
    """The sub-step loop of :meth:`ZpmSlave.rk4` for states of ``n`` floats, unrolled into
    local variables: on a few floats, indexing and comprehensions cost more than the RK4
    arithmetic itself in CPython 3.11. The arithmetic is that of the textbook loop."""
    i = range(n)
    y = ", ".join(f"y{j}" for j in i)

    def stage(a: str, k: str) -> str:
        return "(" + ", ".join(f"y{j} + {a} * {k}{j}" for j in i) + ",)"

    src = "\n".join([
        "def loop(f, y, nsub, dt, half, w, mode, after):",
        f"    {y}, = y",
        "    m = None",
        "    for j in range(nsub):",
        "        tc = j * dt",
        "        if mode is not None:",
        f"            m = mode(({y},))",
        f"        {', '.join(f'a{j}' for j in i)}, = f(({y},), tc, m)",
        f"        {', '.join(f'b{j}' for j in i)}, = f({stage('half', 'a')}, tc + half, m)",
        f"        {', '.join(f'c{j}' for j in i)}, = f({stage('half', 'b')}, tc + half, m)",
        f"        {', '.join(f'd{j}' for j in i)}, = f({stage('dt', 'c')}, tc + dt, m)",
        *(f"        y{j} = y{j} + w * (a{j} + 2.0 * (b{j} + c{j}) + d{j})" for j in i),
        "        if after is not None:",
        f"            {y}, = after(({y},))",
        f"    return ({y},)",
    ])
    scope: dict[str, Any] = {}
    exec(compile(src, f"<rk4 loop, n = {n}>", "exec"), scope)
    return scope["loop"]


def _fmt(x: float) -> str:
    return repr(float(x))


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

    def __init__(self, **kwargs: Any) -> None:
        _forget_own_modules(type(self).__module__)
        super().__init__(**kwargs)
        self._v: list[Any] = []  # values by value reference
        self._meta: list[Var] = []
        self._vr: dict[str, int] = {}
        self._real_set: dict[int, tuple[float, float]] = {}  # settable Reals -> [lo, hi]
        self._int_set: dict[int, tuple[float, float]] = {}
        self._bool_set: set[int] = set()
        self._params: set[int] = set()
        self._errors: dict[str, str] = {}  # variable (or "step_size", ...) -> message
        self._initialized = False
        self._in_init = False
        self._dirty = True  # inputs changed since the outputs were computed
        self._time = 0.0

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
             depends: tuple[str, ...] | None = None) -> int:
        if name in self._vr:
            raise ValueError(f"duplicate variable name {name!r}")
        if unit is not None and unit not in UNITS:
            raise ValueError(f"{name}: unit {unit!r} is not in UNITS")
        vr = len(self._v)
        self._v.append(start)
        self._meta.append(Var(name, kind, causality, unit, description, lo, hi, lo_open,
                              depends))
        self._vr[name] = vr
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
        desc = f"{description} [{unit}]" if unit else description
        cls = {"Real": Real, "Integer": Integer, "Boolean": Boolean}[kind]
        self.register_variable(cls(name, causality=caus, variability=var, initial=ini,
                                   description=desc, getter=lambda i=vr: self._v[i],
                                   setter=lambda x, i=vr: None))
        if causality in ("parameter", "input"):
            if kind == "Real":  # an open lower bound is the next double up, inclusive
                self._real_set[vr] = (math.nextafter(lo, INF) if lo_open else lo, hi)
            elif kind == "Integer":
                self._int_set[vr] = (lo, hi)
            else:
                self._bool_set.add(vr)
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

    # ------------------------------------------------------------------ hooks for subclasses
    def validate_parameters(self) -> list[str]:
        """Cross-parameter checks at exitInitializationMode; return error messages."""
        return []

    def initialize(self) -> None:
        """Derive internal quantities and compute the outputs at the start time."""

    def step(self, t: float, h: float) -> None:
        """Advance from ``t`` to ``t + h``; inputs are valid and finite."""
        raise NotImplementedError

    def evaluate(self) -> None:
        """Recompute direct-feedthrough outputs from the current inputs (lazy, on get)."""

    # ------------------------------------------------------------------ integration
    @staticmethod
    def rk4(f: Callable[[list[float], float, Any], Sequence[float]], y: Sequence[float],
            h: float, dt_max: float, mode: Callable[[list[float]], Any] | None = None,
            after: Callable[[list[float]], list[float]] | None = None) -> list[float]:
        """``y`` after one communication step ``h`` of ``y' = f(y, c, m)``: classical RK4 in
        ``ceil(h / dt_max)`` equal sub-steps (the common integrator of plant and CMG FMUs).

        ``c`` is the time since the step start. ``m = mode(y)`` is decided at the start of
        each sub-step and kept for its four stages (e.g. on the momentum envelope or not, as
        an event-driven integrator would); ``after(y)`` maps the state after each sub-step
        (shadow MRP set, projection onto the envelope). Raises :class:`StepRefusedError`, before
        any work, if more than :data:`MAX_SUBSTEPS` sub-steps would be needed.
        """
        ratio = h / dt_max
        if not ratio <= MAX_SUBSTEPS:
            raise StepRefusedError(f"step_size = {h!r} s would need {ratio:.3g} internal steps "
                                   f"of at most max_internal_step = {dt_max!r} s; at most "
                                   f"{MAX_SUBSTEPS} are allowed per doStep: take smaller "
                                   "communication steps or a larger max_internal_step")
        nsub = max(1, math.ceil(ratio - 1e-9))
        dt = h / nsub
        half = 0.5 * dt
        w = dt / 6.0
        return list(_rk4_loop(len(y))(f, y, nsub, dt, half, w, mode, after))

    # ------------------------------------------------------------------ logging
    def error(self, key: str, msg: str) -> None:
        """Record and log an error; the next doStep returns fmi2Discard."""
        self._errors[key] = msg
        self.log(msg.replace("%", " percent"), Fmi2Status.error)

    def _describe_range(self, vr: int) -> str:
        m = self._meta[vr]
        if m.kind == "Boolean":
            return "a Boolean"
        if m.lo == -INF and m.hi == INF:
            return "finite"
        left = "(" if m.lo_open else "["
        unit = f" {m.unit}" if m.unit and m.unit != "1" else ""
        return f"finite and in {left}{m.lo:g}, {m.hi:g}]{unit}"

    def _reject(self, vr: int, x: Any, kind: str) -> None:
        if not (isinstance(vr, int) and 0 <= vr < len(self._meta)):
            self.error(f"vr{vr}", f"set{kind}: unknown value reference {vr} (value {x!r})")
            return
        m = self._meta[vr]
        if m.kind != kind:
            self.error(m.name, f"set{kind}: {m.name} is a {m.kind} variable, got {x!r}")
        elif m.causality == "output":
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

    def get_real(self, vrs: list[int]) -> list[float]:
        if self._dirty:
            self._refresh()
        v = self._v
        try:
            return [v[i] for i in vrs]
        except Exception:  # unknown value reference: log, never raise (would be fatal)
            self.log(f"getReal: unknown value reference in {list(vrs)}", Fmi2Status.error)
            return [v[i] if 0 <= i < len(v) else 0.0 for i in vrs]

    def get_integer(self, vrs: list[int]) -> list[int]:
        if self._dirty:
            self._refresh()
        v = self._v
        if not all(0 <= i < len(v) for i in vrs):
            self.log(f"getInteger: unknown value reference in {list(vrs)}", Fmi2Status.error)
        return [int(v[i]) if 0 <= i < len(v) else 0 for i in vrs]

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        if self._dirty:
            self._refresh()
        v = self._v
        if not all(0 <= i < len(v) for i in vrs):
            self.log(f"getBoolean: unknown value reference in {list(vrs)}", Fmi2Status.error)
        return [bool(v[i]) if 0 <= i < len(v) else False for i in vrs]

    def set_real(self, vrs: list[int], values: list[float]) -> None:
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

    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        for vr, x in zip(vrs, values, strict=False):
            b = self._int_set.get(vr)
            if b is not None and b[0] <= x <= b[1]:
                self._v[vr] = int(x)
                self._errors.pop(self._meta[vr].name, None)
            else:
                self._reject(vr, x, "Integer")
        self._dirty = True

    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        for vr, x in zip(vrs, values, strict=False):
            if vr in self._bool_set:
                self._v[vr] = bool(x)
                self._errors.pop(self._meta[vr].name, None)
            else:
                self._reject(vr, x, "Boolean")
        self._dirty = True

    def set_string(self, vrs: list[int], values: list[str]) -> None:
        for vr, x in zip(vrs, values, strict=False):
            self._reject(vr, x, "String")

    def get_string(self, vrs: list[int]) -> list[str]:
        self.log(f"getString: this FMU has no String variables (vr {list(vrs)})",
                 Fmi2Status.error)
        return ["" for _ in vrs]

    def _lock_parameters(self) -> None:
        for vr in self._params:
            self._real_set.pop(vr, None)
            self._int_set.pop(vr, None)
            self._bool_set.discard(vr)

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

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        try:
            v = list(state["v"])
            if len(v) != len(self._v):
                raise ValueError(f"state has {len(v)} values, expected {len(self._v)}")
            for i, m in enumerate(self._meta):  # JSON gives back ints for whole floats
                v[i] = float(v[i]) if m.kind == "Real" else (
                    bool(v[i]) if m.kind == "Boolean" else int(v[i]))
            self._v = v
            self._errors = dict(state["errors"])
            self._time = float(state["time"])
            if state["initialized"] and not self._initialized:
                self._lock_parameters()
            self._initialized = bool(state["initialized"])
            if self._initialized:
                self._in_init = False
            for a, x in state["extra"].items():
                setattr(self, a, list(x) if isinstance(x, list | tuple) else x)
            self._dirty = True
        except Exception as exc:
            self.error("fmu_state", f"setFMUstate: invalid state ({exc!r})")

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
