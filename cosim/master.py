"""The co-simulation master: steps the FMUs of a system description together.

Built on fmpy's ``FMU2Slave``; it knows the FMUs only through the
:class:`~cosim.ssp.SystemDescription` and their model descriptions.

Each macro step ``[t_k, t_k + h]``, ``t_k = t0 + k h`` (an integer grid, never ``t += h``):

1. *Resolve* the communication point ``t_k``: components are visited in dependency order
   (a component whose outputs depend directly on its inputs, per its ``ModelStructure``,
   comes after the components feeding it; a cycle of such dependencies is an algebraic loop
   and an error). Each gets its ``point`` inputs from its sources' outputs at ``t_k``.
2. *Record* the chosen variables at ``t_k``.
3. *Step* the components in an order where the source of every ``after-step`` connection
   steps before its target; just before a component steps it gets its ``after-step``
   inputs (values its sources produced over this step, e.g. a mean rate).

Errors carry the component, the variable or FMI function, and the time. The FMUs' log
messages are kept per component and added to the error.
"""

from __future__ import annotations

import contextlib
import math
import shutil
import tempfile
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

from .ssp import SSPError, SystemDescription

__all__ = ["CosimError", "Master", "MasterResult"]


class CosimError(RuntimeError):
    """A failure during co-simulation; names the component, what failed and the time."""


@dataclass
class _Comp:
    name: str
    fmu_path: Path
    md: Any
    variables: dict[str, Any]
    slave: FMU2Slave | None = None
    messages: list[str] = field(default_factory=list)
    feedthrough: bool = False
    callbacks: Any = None
    n_seen: int = 0


@dataclass
class _Transfer:
    """Values moved from one source component to one target component."""

    source: str
    target: str
    src_vrs: list[int]
    dst_vrs: list[int]
    type: str


@dataclass
class MasterResult:
    """Recorded variables: ``data['comp.var']`` arrays over ``time``."""

    time: np.ndarray
    data: dict[str, np.ndarray]
    step_size: float

    def vector(self, comp: str, name: str) -> np.ndarray:
        """``(N, 3)`` array of ``comp.name[1..3]``."""
        return np.stack([self.data[f"{comp}.{name}[{i}]"] for i in (1, 2, 3)], axis=1)

    def write_csv(self, path: str | Path) -> Path:
        """CSV with a ``time`` column (as fmpy writes results), written atomically."""
        path = Path(path)
        names = list(self.data)
        table = np.column_stack([self.time, *[self.data[n] for n in names]])
        tmp = path.with_name(path.name + ".tmp")
        header = ",".join(["time", *[f'"{n}"' for n in names]])
        np.savetxt(tmp, table, delimiter=",", header=header, comments="", fmt="%.17g")
        tmp.replace(path)
        return path


def _log_callback(comp: _Comp) -> Any:
    def log(env: Any, inst: Any, status: int, category: Any, message: Any) -> None:
        text = (message or b"").decode(errors="replace")
        comp.messages.append(text)
        if len(comp.messages) > 400:  # keep the recent ones
            del comp.messages[:200]
            comp.n_seen = max(0, comp.n_seen - 200)
    return log


class Master:
    """Instantiate the components of ``system`` and run them together.

    Parameters
    ----------
    system:
        Components, parameter values and connections.
    base_dir:
        Folder that component ``source`` paths are relative to.
    fmu_files:
        Optional component name -> .fmu overriding ``source`` (e.g. freshly built files).
    backend:
        ``"fmi"`` (default): through the FMI C API with fmpy. ``"python"``: PythonFMU slave
        classes called directly, for measuring the cost of FMI (``benchmarks/``).
    """

    def __init__(self, system: SystemDescription, base_dir: str | Path = ".",
                 fmu_files: dict[str, Path] | None = None, backend: str = "fmi") -> None:
        if backend not in ("fmi", "python"):
            raise SSPError(f"backend: must be 'fmi' or 'python', got {backend!r}")
        self.backend = backend
        self.system = system
        self._tmp = Path(tempfile.mkdtemp(prefix="zpm-master-"))
        self._cleanup: list[Path] = []
        self.comps: dict[str, _Comp] = {}
        fmu_files = fmu_files or {}
        for c in system.components:
            if c.name in self.comps:
                raise SSPError(f"component name {c.name!r} used twice")
            path = Path(fmu_files.get(c.name) or (Path(base_dir) / c.source))
            if not path.is_file():
                raise SSPError(f"component {c.name!r}: FMU {path} not found")
            md = read_model_description(str(path))
            if md.coSimulation is None:
                raise SSPError(f"component {c.name!r}: {path.name} has no co-simulation "
                               "interface")
            variables = {v.name: v for v in md.modelVariables}
            self.comps[c.name] = _Comp(c.name, path, md, variables)
        self._check_parameters()
        self._point, self._after = self._build_transfers()
        self._resolve_order = self._order_resolution()
        self._step_order = self._order_steps()
        self._initialized = False

    @classmethod
    def load(cls, path: str | Path) -> Master:
        """A master for an ``.ssd`` file (FMU paths relative to it) or an ``.ssp`` archive."""
        import zipfile

        from .ssp import read_ssd

        path = Path(path)
        system = read_ssd(path)
        if path.suffix != ".ssp":
            return cls(system, base_dir=path.parent)
        unpacked = Path(tempfile.mkdtemp(prefix="zpm-ssp-"))
        try:
            with zipfile.ZipFile(path) as z:
                z.extractall(unpacked)
            master = cls(system, base_dir=unpacked)
        except BaseException:
            shutil.rmtree(unpacked, ignore_errors=True)
            raise
        master._cleanup.append(unpacked)
        return master

    # ------------------------------------------------------------------ checks
    def _check_parameters(self) -> None:
        for c in self.system.components:
            comp = self.comps[c.name]
            for pname, value in c.parameters.items():
                v = comp.variables.get(pname)
                if v is None:
                    raise SSPError(f"component {c.name!r}: unknown parameter {pname!r}")
                if v.causality not in ("parameter", "input"):
                    raise SSPError(f"component {c.name!r}: {pname!r} is an {v.causality}, "
                                   "not a parameter")
                ok = {"Real": (float, int), "Integer": (int,), "Boolean": (bool,)}[v.type]
                if (isinstance(value, bool) and v.type != "Boolean") or \
                        not isinstance(value, ok):
                    raise SSPError(f"component {c.name!r}: parameter {pname!r} is "
                                   f"{v.type}, got {value!r}")

    def _build_transfers(self) -> tuple[list[_Transfer], list[_Transfer]]:
        fed: dict[tuple[str, str], Any] = {}
        groups: dict[tuple[str, str, str], _Transfer] = {}
        for cn in self.system.connections:
            for el, var, role in ((cn.start_element, cn.start_connector, "output"),
                                  (cn.end_element, cn.end_connector, "input")):
                if el not in self.comps:
                    raise SSPError(f"connection {cn}: unknown component {el!r}")
                v = self.comps[el].variables.get(var)
                if v is None:
                    raise SSPError(f"connection {cn}: {el!r} has no variable {var!r}")
                if v.causality != role:
                    raise SSPError(f"connection {cn}: {el}.{var} is an {v.causality}, "
                                   f"expected an {role}")
            src = self.comps[cn.start_element].variables[cn.start_connector]
            dst = self.comps[cn.end_element].variables[cn.end_connector]
            if src.type != dst.type:
                raise SSPError(f"connection {cn}: type mismatch {src.type} -> {dst.type}")
            key_in = (cn.end_element, cn.end_connector)
            if key_in in fed:
                raise SSPError(f"connection {cn}: input {cn.end_element}.{cn.end_connector} "
                               f"is already fed by {fed[key_in]}")
            fed[key_in] = cn
            gk = (cn.start_element, cn.end_element, f"{cn.timing}:{src.type}")
            t = groups.setdefault(gk, _Transfer(cn.start_element, cn.end_element, [], [],
                                                src.type))
            t.src_vrs.append(src.valueReference)
            t.dst_vrs.append(dst.valueReference)
        for comp in self.comps.values():
            for v in comp.md.modelVariables:
                if v.causality == "input" and (comp.name, v.name) not in fed:
                    raise SSPError(f"component {comp.name!r}: input {v.name!r} is not "
                                   "connected")
        point = [t for (_, _, k), t in groups.items() if k.startswith("point:")]
        after = [t for (_, _, k), t in groups.items() if k.startswith("after-step:")]
        return point, after

    def _order_resolution(self) -> list[str]:
        """Components in an order where feedthrough sources are resolved before use."""
        for comp in self.comps.values():
            deps = [u.dependencies for u in comp.md.outputs]
            comp.feedthrough = any(d is None or len(d) > 0 for d in deps)
        names = [c.name for c in self.system.components]
        preds = {n: {t.source for t in self._point if t.target == n
                     and self.comps[t.source].feedthrough} for n in names}
        return _toposort(names, preds, "algebraic loop between direct-feedthrough "
                                       "components")

    def _order_steps(self) -> list[str]:
        names = [c.name for c in self.system.components]
        preds = {n: {t.source for t in self._after if t.target == n} for n in names}
        return _toposort(names, preds, "cycle of after-step connections")

    # ------------------------------------------------------------------ life cycle
    def _instantiate(self) -> None:
        for comp in self.comps.values():
            if comp.slave is not None:
                continue
            unzip = extract(str(comp.fmu_path), unzipdir=str(self._tmp / comp.name))
            cb = fmi2CallbackFunctions()
            cb.logger = fmi2CallbackLoggerTYPE(_log_callback(comp))
            from fmpy import calloc, free

            cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            comp.callbacks = cb
            if self.backend == "python":  # the slave classes without FMI (benchmark)
                from .python_backend import PythonSlave

                comp.slave = PythonSlave(unzip, comp.md.coSimulation.modelIdentifier,
                                         comp.name, _log_callback(comp))
                continue
            comp.slave = FMU2Slave(guid=comp.md.guid, unzipDirectory=unzip,
                                   modelIdentifier=comp.md.coSimulation.modelIdentifier,
                                   instanceName=comp.name)
            self._call(comp, 0.0, "instantiate", lambda s, cb=cb: s.instantiate(
                callbacks=cb, loggingOn=True))

    def initialize(self, start_time: float | None = None,
                   parameters: dict[str, dict[str, Any]] | None = None) -> None:
        """Instantiate (first time) or reset the FMUs, then apply parameter values.

        ``parameters`` overrides the system's values: ``{"plant": {"J_B[1,1]": ...}}``.
        """
        t0 = self.system.start_time if start_time is None else float(start_time)
        self._instantiate()
        overrides = parameters or {}
        for name in overrides:
            if name not in self.comps:
                raise SSPError(f"parameters: unknown component {name!r}")
        for c in self.system.components:
            comp = self.comps[c.name]
            if self._initialized:
                self._call(comp, t0, "reset", lambda s: s.reset())
            comp.messages.clear()
            comp.n_seen = 0
            values = {**c.parameters, **overrides.get(c.name, {})}
            self._call(comp, t0, "setupExperiment", lambda s: s.setupExperiment(startTime=t0))
            self._call(comp, t0, "enterInitializationMode",
                       lambda s: s.enterInitializationMode())
            for pname, value in values.items():
                v = comp.variables.get(pname)
                if v is None:
                    raise SSPError(f"component {c.name!r}: unknown parameter {pname!r}")
                self._set(comp, [v.valueReference], [value], v.type, t0, pname)
            self._call(comp, t0, "exitInitializationMode",
                       lambda s: s.exitInitializationMode())
        self._initialized = True
        self.time = t0

    def close(self) -> None:
        """Terminate and free the FMUs, remove the extraction folder."""
        for comp in self.comps.values():
            if comp.slave is not None:
                with contextlib.suppress(Exception):
                    comp.slave.terminate()
                with contextlib.suppress(Exception):
                    comp.slave.freeInstance()
                comp.slave = None
        for d in [self._tmp, *self._cleanup]:
            shutil.rmtree(d, ignore_errors=True)

    def __enter__(self) -> Master:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ FMI calls
    def _fail(self, comp: _Comp, t: float, what: str, exc: Exception) -> CosimError:
        log = "; ".join(m for m in comp.messages[-5:] if m)
        return CosimError(f"{comp.name} ({comp.fmu_path.name}) at t = {t:.6g} s: {what} "
                          f"failed ({exc})" + (f"; FMU log: {log}" if log else ""))

    def _call(self, comp: _Comp, t: float, what: str, f: Callable[[FMU2Slave], Any]) -> Any:
        try:
            return f(comp.slave)
        except FMICallException as exc:
            raise self._fail(comp, t, what, exc) from None

    def _set(self, comp: _Comp, vrs: list[int], values: list[Any], typ: str, t: float,
             what: str) -> None:
        s = comp.slave
        try:
            if typ == "Real":
                s.setReal(vrs, values)
            elif typ == "Boolean":
                s.setBoolean(vrs, [bool(x) for x in values])
            else:
                s.setInteger(vrs, [int(x) for x in values])
        except FMICallException as exc:
            raise self._fail(comp, t, f"setting {what}", exc) from None
        if len(comp.messages) != comp.n_seen:  # the FMU logged something: an error?
            new = comp.messages[comp.n_seen:]
            comp.n_seen = len(comp.messages)
            errors = [m for m in new if "rejected" in m]
            if errors:
                raise CosimError(f"{comp.name} at t = {t:.6g} s: {errors[-1]}")

    def _get(self, comp: _Comp, vrs: list[int], typ: str) -> list[Any]:
        s = comp.slave
        if typ == "Real":
            return s.getReal(vrs)
        if typ == "Boolean":
            return s.getBoolean(vrs)
        return s.getInteger(vrs)

    def _transfer(self, transfers: Iterable[_Transfer], t: float) -> None:
        for tr in transfers:
            src, dst = self.comps[tr.source], self.comps[tr.target]
            try:
                values = self._get(src, tr.src_vrs, tr.type)
            except FMICallException as exc:
                raise self._fail(src, t, "reading outputs", exc) from None
            self._set(dst, tr.dst_vrs, values, tr.type, t, f"inputs from {tr.source}")

    # ------------------------------------------------------------------ running
    def run(self, stop_time: float | None = None, step_size: float | None = None,
            record: list[str] | None = None, record_every: int = 1,
            progress: Callable[[float], None] | None = None) -> MasterResult:
        """Co-simulate from the current time to ``stop_time`` with a fixed step.

        ``record`` lists ``"component.variable"`` names (vectors may be given as
        ``"component.name"`` for ``name[1..3]``); values are recorded every
        ``record_every`` steps and at the stop time.
        """
        if not self._initialized:
            self.initialize()
        tf = self.system.stop_time if stop_time is None else float(stop_time)
        h = step_size or self.system.step_size
        if h is None or not (h > 0.0 and math.isfinite(h)):
            raise SSPError(f"step_size: must be a positive number of seconds, got {h!r}")
        if record_every < 1:
            raise SSPError(f"record_every: must be >= 1, got {record_every!r}")
        t0 = self.time
        n_steps = round((tf - t0) / h)
        if n_steps < 1 or abs(t0 + n_steps * h - tf) > 1e-9 * max(1.0, abs(tf)):
            raise SSPError(f"step_size: {h!r} s does not divide the interval "
                           f"[{t0:g}, {tf:g}] s into whole steps")
        rec = self._recorders(record or [])
        rows: list[list[float]] = []
        times: list[float] = []
        resolve = [self._raw(tr) for n in self._resolve_order
                   for tr in self._point if tr.target == n]
        stepping = [(self.comps[n], [self._raw(tr) for tr in self._after if tr.target == n])
                    for n in self._step_order]
        do_steps = [(comp, comp.slave.dll.fmi2DoStep, comp.slave.component,
                     f"doStep(h = {h:g} s)") for comp, _ in stepping]
        for k in range(n_steps + 1):
            t = t0 + k * h
            self._move(resolve, t)
            if k % record_every == 0 or k == n_steps:
                times.append(t)
                rows.append(self._read(rec, t))
            if k == n_steps:
                break
            for (comp, after), (_, do_step, c, what) in zip(stepping, do_steps, strict=True):
                if after:
                    self._move(after, t)
                if do_step(c, t, h, 1) > 1:  # fmi2Warning = 1
                    raise self._fail(comp, t, what, RuntimeError("status > fmi2Warning"))
            if progress is not None:
                progress(t + h)
        self.time = t0 + n_steps * h
        data = {key: np.array([r[i] for r in rows]) for i, (key, *_) in enumerate(rec)}
        return MasterResult(np.array(times), data, h)

    def _raw(self, tr: _Transfer) -> tuple[Any, ...]:
        """A transfer as raw FMI calls on preallocated buffers (no per-step conversions)."""
        import ctypes

        src, dst = self.comps[tr.source], self.comps[tr.target]
        n = len(tr.src_vrs)
        ctype, fn = {"Real": (ctypes.c_double, "Real"), "Integer": (ctypes.c_int, "Integer"),
                     "Boolean": (ctypes.c_int, "Boolean")}[tr.type]
        return (src, dst, getattr(src.slave.dll, f"fmi2Get{fn}"), src.slave.component,
                (ctypes.c_uint * n)(*tr.src_vrs), getattr(dst.slave.dll, f"fmi2Set{fn}"),
                dst.slave.component, (ctypes.c_uint * n)(*tr.dst_vrs), n, (ctype * n)())

    def _move(self, transfers: list[tuple[Any, ...]], t: float) -> None:
        for src, dst, get, sc, svr, set_, dc, dvr, n, buf in transfers:
            if get(sc, svr, n, buf) > 1:
                raise self._fail(src, t, "reading outputs", RuntimeError("status > warning"))
            if set_(dc, dvr, n, buf) > 1:
                raise self._fail(dst, t, f"setting inputs from {src.name}",
                                 RuntimeError("status > warning"))
            if len(dst.messages) != dst.n_seen:  # the FMU logged: a rejected value?
                new = dst.messages[dst.n_seen:]
                dst.n_seen = len(dst.messages)
                errors = [m for m in new if "rejected" in m]
                if errors:
                    raise CosimError(f"{dst.name} at t = {t:.6g} s: {errors[-1]}")

    def _recorders(self, names: list[str]) -> list[tuple[str, _Comp, int, str]]:
        out = []
        for full in names:
            comp_name, _, var = full.partition(".")
            comp = self.comps.get(comp_name)
            if comp is None:
                raise SSPError(f"record: unknown component in {full!r}")
            if var in comp.variables:
                v = comp.variables[var]
                out.append((full, comp, v.valueReference, v.type))
            elif f"{var}[1]" in comp.variables:
                for i in (1, 2, 3):
                    v = comp.variables[f"{var}[{i}]"]
                    out.append((f"{full}[{i}]", comp, v.valueReference, v.type))
            else:
                raise SSPError(f"record: {comp_name!r} has no variable {var!r}")
        return out

    def _read(self, rec: list[tuple[str, _Comp, int, str]], t: float) -> list[float]:
        vals = []
        for _, comp, vr, typ in rec:
            try:
                vals.append(float(self._get(comp, [vr], typ)[0]))
            except FMICallException as exc:
                raise self._fail(comp, t, "reading recorded variables", exc) from None
        return vals

    def get(self, comp: str, name: str) -> np.ndarray | float:
        """Current value of ``comp.name`` (a vector for ``name[1..3]``)."""
        c = self.comps[comp]
        if name in c.variables:
            v = c.variables[name]
            return float(self._get(c, [v.valueReference], v.type)[0])
        vrs = [c.variables[f"{name}[{i}]"].valueReference for i in (1, 2, 3)]
        return np.array(self._get(c, vrs, "Real"))


def _toposort(names: list[str], preds: dict[str, set[str]], what: str) -> list[str]:
    order: list[str] = []
    done: set[str] = set()
    active: list[str] = []

    def visit(n: str) -> None:
        if n in done:
            return
        if n in active:
            cycle = [*active[active.index(n):], n]
            raise SSPError(f"{what}: {' -> '.join(cycle)}")
        active.append(n)
        for p in sorted(preds[n], key=names.index):
            visit(p)
        active.pop()
        done.add(n)
        order.append(n)

    for n in names:
        visit(n)
    return order
