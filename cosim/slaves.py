"""The master's FMI calls: instantiation, typed get/set, and failure detection.

An FMU call failed when its FMI status is above ``fmi2Warning``, or when the FMU logged a
message with status ``fmi2Error`` or ``fmi2Fatal`` during it: PythonFMU's setters cannot
return an error status, so a rejected value shows only in the status of the log message
(``fmus/_common/fmu_common.py``). Errors carry the component, the FMI function or variable,
the time, and the FMU's last messages.
"""

from __future__ import annotations

import collections
import contextlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from fmpy import calloc, extract, free
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Error,
)

from . import signals
from .wiring import Comp

__all__ = ["CosimError", "FmuLog", "call", "check_log", "fail", "get_values", "instantiate",
           "release", "set_values"]


class CosimError(RuntimeError):
    """A failure during co-simulation; names the component, what failed and the time."""


class FmuLog:
    """The messages of one instance (the recent ones) and those logged with an error status
    since the last :meth:`clear`."""

    def __init__(self) -> None:
        self.messages: collections.deque[str] = collections.deque(maxlen=200)
        self.errors: list[str] = []

    def __call__(self, env: Any, inst: Any, status: int, category: Any, message: Any) -> None:
        text = (message or b"").decode(errors="replace")
        self.messages.append(text)
        if status >= fmi2Error:
            self.errors.append(text)

    def clear(self) -> None:
        self.messages.clear()
        self.errors.clear()


def instantiate(comp: Comp, unzip_dir: Path, backend: str) -> None:
    """Extract ``comp``'s FMU into ``unzip_dir`` and create its instance (logging on)."""
    unzip = extract(str(comp.fmu_path), unzipdir=str(unzip_dir))
    comp.log = FmuLog()
    if backend == "python":  # the slave classes without FMI (benchmark)
        from .python_backend import PythonSlave

        comp.slave = PythonSlave(unzip, comp.md.coSimulation.modelIdentifier, comp.name,
                                 comp.log)
        return
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(comp.log)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    comp.callbacks = cb
    comp.slave = FMU2Slave(guid=comp.md.guid, unzipDirectory=unzip,
                           modelIdentifier=comp.md.coSimulation.modelIdentifier,
                           instanceName=comp.name)
    call(comp, 0.0, "instantiate", lambda s: s.instantiate(callbacks=cb, loggingOn=True))


def release(comp: Comp) -> None:
    """Terminate and free the instance, ignoring failures (it may be broken)."""
    if comp.slave is None:
        return
    with contextlib.suppress(Exception):
        comp.slave.terminate()
    with contextlib.suppress(Exception):
        comp.slave.freeInstance()
    comp.slave = None


def fail(comp: Comp, t: float, what: str, detail: object) -> BaseException:
    """The exception for a failed call: :class:`CosimError`, or
    :class:`~cosim.signals.Interrupted` when a termination signal made the FMU fail."""
    signum = signals.pending()
    if signum is not None:
        return signals.Interrupted(signum)
    msgs = list(comp.log.messages)[-5:] if comp.log is not None else []
    log = "; ".join(m for m in msgs if m)
    return CosimError(f"{comp.name} ({comp.fmu_path.name}) at t = {t:.6g} s: {what} "
                      f"failed ({detail})" + (f"; FMU log: {log}" if log else ""))


def check_log(comp: Comp, t: float) -> None:
    """Raise if ``comp`` logged an error status (a rejected value) since the last check."""
    errors = comp.log.errors
    if errors:
        last = errors[-1]
        errors.clear()
        signum = signals.pending()
        if signum is not None:
            raise signals.Interrupted(signum)
        raise CosimError(f"{comp.name} at t = {t:.6g} s: {last}")


def call(comp: Comp, t: float, what: str, f: Callable[[Any], Any]) -> Any:
    """``f(slave)``; a failed FMI call becomes a :class:`CosimError` naming ``what``."""
    try:
        out = f(comp.slave)
    except FMICallException as exc:
        raise fail(comp, t, what, exc) from None
    check_log(comp, t)
    return out


def set_values(comp: Comp, vrs: list[int], values: list[Any], typ: str, t: float,
               what: str) -> None:
    """Set variables of type ``typ`` (``Real``/``Integer``/``Boolean``/``String``) by value
    reference."""
    if typ == "Real":
        call(comp, t, f"setting {what}", lambda s: s.setReal(vrs, values))
    elif typ == "Boolean":
        call(comp, t, f"setting {what}", lambda s: s.setBoolean(vrs, [bool(x) for x in values]))
    elif typ == "String":
        call(comp, t, f"setting {what}", lambda s: s.setString(vrs, [str(x) for x in values]))
    else:
        call(comp, t, f"setting {what}", lambda s: s.setInteger(vrs, [int(x) for x in values]))


_GETTERS = {"Real": "getReal", "Boolean": "getBoolean", "Integer": "getInteger"}


def get_values(comp: Comp, vrs: list[int], typ: str, t: float = float("nan"),
               what: str = "reading variables") -> list[Any]:
    """Get variables of type ``typ`` by value reference (a getter rejects nothing: no log
    check)."""
    try:
        return getattr(comp.slave, _GETTERS[typ])(vrs)
    except FMICallException as exc:
        raise fail(comp, t, what, exc) from None
