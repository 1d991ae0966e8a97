"""The co-simulation master: steps the FMUs of a system description together.

Built on fmpy's ``FMU2Slave``; it knows the FMUs only through the
:class:`~cosim.ssp.SystemDescription` and their model descriptions. One module per concern,
as in libcosim:

* :mod:`cosim.wiring`: system loading and wiring checks (before any instance exists);
* :mod:`cosim.slaves`: the FMI calls, and failures detected from FMI status codes;
* :mod:`cosim.stepping`: the fixed-step algorithm (resolve, record, step);
* :mod:`cosim.recording`: the recorded series (:class:`MasterResult`);

and here the life cycle: instantiate once, initialize (or reset) with parameter values, run,
close. Errors carry the component, the variable or FMI function, and the time.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from . import signals, slaves
from .recording import MasterResult, Recorder
from .slaves import CosimError
from .ssp import SSPError, SystemDescription
from .stepping import grid_steps, run_steps
from .wiring import check_value, wire

__all__ = ["CosimError", "Master", "MasterResult"]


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
        self.wiring = wire(system, base_dir, fmu_files)
        self.comps = self.wiring.comps
        self._tmp: Path | None = None  # FMU extraction folder, made at instantiation
        self._cleanup: list[Path] = []
        self._initialized = False
        self.time = system.start_time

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

    # ------------------------------------------------------------------ life cycle
    def _instantiate(self) -> None:
        if self._tmp is None:
            self._tmp = Path(tempfile.mkdtemp(prefix="zpm-master-"))
        for comp in self.comps.values():
            if comp.slave is None:
                slaves.instantiate(comp, self._tmp / comp.name, self.backend)

    def initialize(self, start_time: float | None = None,
                   parameters: dict[str, dict[str, Any]] | None = None) -> None:
        """Instantiate (first time) or reset the FMUs, then apply parameter values.

        ``parameters`` overrides the system's values: ``{"plant": {"J_B[1,1]": ...}}``.
        """
        t0 = self.system.start_time if start_time is None else float(start_time)
        overrides = parameters or {}
        for name in overrides:
            if name not in self.comps:
                raise SSPError(f"parameters: unknown component {name!r}")
        with signals.deferred():  # a signal inside an FMU's code waits for the next check
            self._initialize(t0, overrides)
        self.time = t0

    def _initialize(self, t0: float, overrides: dict[str, dict[str, Any]]) -> None:
        self._instantiate()
        for c in self.system.components:
            signals.check()
            comp = self.comps[c.name]
            comp.log.clear()  # errors of the previous run are not this one's
            if self._initialized:
                slaves.call(comp, t0, "reset", lambda s: s.reset())
            values = {**c.parameters, **overrides.get(c.name, {})}
            slaves.call(comp, t0, "setupExperiment", lambda s: s.setupExperiment(startTime=t0))
            slaves.call(comp, t0, "enterInitializationMode",
                        lambda s: s.enterInitializationMode())
            for pname, value in values.items():
                v = check_value(comp, pname, value)
                slaves.set_values(comp, [v.valueReference], [value], v.type, t0, pname)
        self._settle_initial_inputs(t0)
        w = self.wiring
        for name in w.resolve_order:  # an FMU that fixes its outputs only at exit (the C
            # environment) has done so before the components that read them exit
            self._transfer_initial([tr for tr in w.point if tr.target == name], t0)
            slaves.call(self.comps[name], t0, "exitInitializationMode",
                        lambda s: s.exitInitializationMode())
        self._initialized = True

    def _settle_initial_inputs(self, t0: float) -> None:
        """Transfer the ``point`` connections in Initialization Mode until they settle.

        Outputs without direct feedthrough (the plant's ``H_I``, the CMG's ``h_cmg_dot_B``)
        are fixed at ``exitInitializationMode`` from the inputs the FMU has then: the values
        at ``t0`` must be in place before it, not only at the first communication point.
        The InitialUnknowns may depend on every input, so the transfers are repeated in
        resolve order (Gauss-Seidel) until no value changes: an acyclic initialisation
        settles in at most one pass per component, plus one that confirms it.
        """
        w = self.wiring
        transfers = [tr for n in w.resolve_order for tr in w.point if tr.target == n]
        last: list[list[Any]] | None = None
        for _ in range(len(self.comps) + 1):
            moved = self._transfer_initial(transfers, t0)
            if moved == last:
                return
            last = moved
        raise CosimError(f"at t = {t0:g} s: the initial values of the point connections did "
                         f"not settle in {len(self.comps) + 1} passes (a loop through "
                         "outputs that depend on inputs at initialisation)")

    def _transfer_initial(self, transfers: list[Any], t0: float) -> list[list[Any]]:
        """Move ``transfers`` once (typed FMI calls); returns the values moved."""
        moved = []
        for tr in transfers:
            src, dst = self.comps[tr.source], self.comps[tr.target]
            x = slaves.get_values(src, tr.src_vrs, tr.type, t0, "reading initial outputs")
            slaves.set_values(dst, tr.dst_vrs, x, tr.type, t0, f"initial inputs from {src.name}")
            moved.append(x)
        return moved

    def close(self) -> None:
        """Terminate and free the FMUs, remove the extraction folders."""
        with signals.deferred():  # a signal now is raised once all is cleaned up
            for comp in self.comps.values():
                slaves.release(comp)
            for d in [self._tmp, *self._cleanup]:
                if d is not None:
                    shutil.rmtree(d, ignore_errors=True)
            self._tmp, self._cleanup, self._initialized = None, [], False

    def __enter__(self) -> Master:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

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
        n_steps = grid_steps(self.time, tf, h)
        assert h is not None
        recorder = Recorder(self.comps, record or [], record_every)
        with signals.deferred():
            run_steps(self.wiring, self.time, h, n_steps, recorder, progress)
        self.time = self.time + n_steps * h
        return recorder.result(h)

    def get(self, comp: str, name: str) -> np.ndarray | float:
        """Current value of ``comp.name`` (a vector for ``name[1..3]``)."""
        c = self.comps[comp]
        with signals.deferred():
            if name in c.variables:
                v = c.variables[name]
                return float(slaves.get_values(c, [v.valueReference], v.type, self.time)[0])
            vrs = [c.variables[f"{name}[{i}]"].valueReference for i in (1, 2, 3)]
            return np.array(slaves.get_values(c, vrs, "Real", self.time))
