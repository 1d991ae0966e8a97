"""The FMUs' Python slave classes driven directly, without FMI (for the benchmark).

:class:`PythonSlave` loads the slave class from an extracted FMU's ``resources`` and offers
the small part of fmpy's ``FMU2Slave`` interface the master uses, including a ``dll`` whose
``fmi2Get*``/``fmi2Set*`` (Real, Integer, Boolean) and ``fmi2DoStep`` take the master's
preallocated ctypes buffers.
So the master loop is identical with either backend, and the ratio of their run times is the
cost of FMI itself (ctypes, PythonFMU's C++ layer, the Python/C transitions).
"""

from __future__ import annotations

import importlib
import inspect
import sys
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace
from typing import Any

# FMI type -> the conversion of a C buffer's values for the slave's setter (a c_int
# buffer holds fmi2Boolean as 0/1; the other types arrive as the Python type they are)
_FROM_C: dict[str, Callable[[Any], Any] | None] = {"Real": None, "Integer": None,
                                                  "Boolean": bool}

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
        raw: dict[str, Any] = {"fmi2DoStep": self._do_step_raw}
        for typ, from_c in _FROM_C.items():
            raw[f"fmi2Get{typ}"] = self._raw_getter(typ.lower())
            raw[f"fmi2Set{typ}"] = self._raw_setter(typ.lower(), from_c)
        self.dll = SimpleNamespace(**raw)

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

    def getString(self, vrs: list[int]) -> list[str]:
        return list(self.obj.get_string(list(vrs)))

    def setString(self, vrs: list[int], values: list[str]) -> None:
        self.obj.set_string(list(vrs), [str(x) for x in values])

    # the raw calls of the master's fast path (buffers are ctypes arrays; FMI passes
    # Booleans as fmi2Boolean = int): each type goes to its own slave method, as in FMI
    def _raw_getter(self, kind: str) -> Callable[..., int]:
        def get(_c: Any, vrs: Any, n: int, buf: Any) -> int:
            buf[:n] = getattr(self.obj, f"get_{kind}")(vrs[:n])
            return 0
        return get

    def _raw_setter(self, kind: str, from_c: Callable[[Any], Any] | None
                    ) -> Callable[..., int]:
        def set_(_c: Any, vrs: Any, n: int, buf: Any) -> int:
            values = buf[:n] if from_c is None else [from_c(x) for x in buf[:n]]
            getattr(self.obj, f"set_{kind}")(vrs[:n], values)
            return 0
        return set_

    def _do_step_raw(self, _c: Any, t: float, h: float, _flag: int) -> int:
        return 0 if self.obj.do_step(t, h) else 2  # fmi2Discard, as PythonFMU returns
