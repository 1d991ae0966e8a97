"""The FMUs' Python slave classes driven directly, without FMI (for the benchmark).

:class:`PythonSlave` loads the slave class from an extracted FMU's ``resources`` and offers
the small part of fmpy's ``FMU2Slave`` interface the master uses, including a ``dll`` whose
``fmi2GetReal``/``fmi2SetReal``/``fmi2DoStep`` take the master's preallocated ctypes buffers.
So the master loop is identical with either backend, and the ratio of their run times is the
cost of FMI itself (ctypes, PythonFMU's C++ layer, the Python/C transitions).
"""

from __future__ import annotations

import importlib
import inspect
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Any

__all__ = ["PythonSlave"]


class PythonSlave:
    """One instance of a PythonFMU slave class, addressed like ``fmpy.fmi2.FMU2Slave``."""

    def __init__(self, unzip_dir: str | Path, model_identifier: str, instance_name: str,
                 logger: Any = None) -> None:
        resources = Path(unzip_dir) / "resources"
        script = (resources / "slavemodule.txt").read_text().strip()  # PythonFMU's record
        if str(resources) not in sys.path:
            sys.path.insert(0, str(resources))
        module = importlib.import_module(script)
        cls = next(c for _, c in inspect.getmembers(module, inspect.isclass)
                   if c.__name__ == model_identifier)
        self._cls, self._name, self._res = cls, instance_name, str(resources)
        self._logger = logger
        self.component = None
        self._new()
        self.dll = SimpleNamespace(fmi2GetReal=self._get_raw, fmi2SetReal=self._set_raw,
                                   fmi2GetBoolean=self._get_raw, fmi2SetBoolean=self._set_raw,
                                   fmi2GetInteger=self._get_raw, fmi2SetInteger=self._set_raw,
                                   fmi2DoStep=self._do_step_raw)

    def _new(self) -> None:
        self.obj = self._cls(instance_name=self._name, resources=self._res, visible=False)
        self.obj.log = self._log  # PythonFMU's log queue has no reader here

    def _log(self, msg: str, status: Any = None, category: str | None = None,
             debug: bool = False) -> None:
        if self._logger is not None:
            self._logger(None, None, int(getattr(status, "value", 0) or 0),
                         (category or "").encode(), str(msg).encode())

    # fmpy-like API used by the master during initialization
    def instantiate(self, **_: Any) -> None:
        pass

    def setupExperiment(self, startTime: float = 0.0, **_: Any) -> None:
        self.obj.setup_experiment(startTime, None, None)

    def enterInitializationMode(self) -> None:
        self.obj.enter_initialization_mode()

    def exitInitializationMode(self) -> None:
        self.obj.exit_initialization_mode()

    def reset(self) -> None:
        self._new()

    def terminate(self) -> None:
        self.obj.terminate()

    def freeInstance(self) -> None:
        self.obj = None

    def getReal(self, vrs: list[int]) -> list[float]:
        return self.obj.get_real(list(vrs))

    def setReal(self, vrs: list[int], values: list[float]) -> None:
        self.obj.set_real(list(vrs), list(values))

    def getBoolean(self, vrs: list[int]) -> list[bool]:
        return self.obj.get_boolean(list(vrs))

    def setBoolean(self, vrs: list[int], values: list[bool]) -> None:
        self.obj.set_boolean(list(vrs), list(values))

    def getInteger(self, vrs: list[int]) -> list[int]:
        return self.obj.get_integer(list(vrs))

    def setInteger(self, vrs: list[int], values: list[int]) -> None:
        self.obj.set_integer(list(vrs), list(values))

    # the raw calls of the master's fast path (buffers are ctypes arrays)
    def _get_raw(self, _c: Any, vrs: Any, n: int, buf: Any) -> int:
        buf[:] = self.obj.get_real(list(vrs)) if isinstance(buf[0], float) else \
            [int(x) for x in self.obj.get_boolean(list(vrs))]
        return 0

    def _set_raw(self, _c: Any, vrs: Any, n: int, buf: Any) -> int:
        self.obj.set_real(list(vrs), list(buf))
        return 0

    def _do_step_raw(self, _c: Any, t: float, h: float, _flag: int) -> int:
        return 0 if self.obj.do_step(t, h) else 2
