"""Fixtures of the FMU tests: the FMUs are built once per session into a temporary folder and
driven through fmpy's FMU2Slave (the FMI C API), never through the Python classes."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)


@pytest.fixture(scope="session")
def extracted(built_fmus: dict[str, Path], tmp_path_factory: pytest.TempPathFactory
              ) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("unzipped")
    return {name: Path(extract(str(p), unzipdir=str(base / name)))
            for name, p in built_fmus.items()}


class Slave:
    """One FMU instance with name-based access; ``vec`` names address ``name[1..3]``."""

    def __init__(self, fmu: Path, unzipdir: Path, instance_name: str = "inst") -> None:
        self.md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.types = {v.name: v.type for v in self.md.modelVariables}
        self.messages: list[tuple[int, str, str]] = []

        def log(env: Any, inst: Any, status: int, category: Any, message: Any) -> None:
            self.messages.append((status, (category or b"").decode(),
                                  (message or b"").decode()))

        from fmpy import calloc, free

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(log)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._cb = cb
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=str(unzipdir),
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=instance_name)
        self.fmu.instantiate(callbacks=cb, loggingOn=True)
        self.t = 0.0

    def _vrs(self, name: str) -> list[int]:
        if name in self.vr:
            return [self.vr[name]]
        return [self.vr[f"{name}[{i}]"] for i in (1, 2, 3)]

    def init(self, start: float = 0.0, **values: Any) -> Slave:
        self.fmu.setupExperiment(startTime=start)
        self.fmu.enterInitializationMode()
        for k, x in values.items():
            self.set(k, x)
        self.fmu.exitInitializationMode()
        self.t = start
        return self

    def set(self, name: str, value: Any) -> None:
        vrs = self._vrs(name)
        first = name if name in self.vr else f"{name}[1]"
        typ = self.types[first]
        vals = list(np.atleast_1d(value))
        if typ == "Real":
            self.fmu.setReal(vrs, [float(x) for x in vals])
        elif typ == "Boolean":
            self.fmu.setBoolean(vrs, [bool(x) for x in vals])
        else:
            self.fmu.setInteger(vrs, [int(x) for x in vals])

    def get(self, name: str) -> Any:
        vrs = self._vrs(name)
        first = name if name in self.vr else f"{name}[1]"
        typ = self.types[first]
        if typ == "Real":
            vals = self.fmu.getReal(vrs)
        elif typ == "Boolean":
            vals = self.fmu.getBoolean(vrs)
        else:
            vals = self.fmu.getInteger(vrs)
        return vals[0] if len(vrs) == 1 else np.array(vals)

    def outputs(self) -> dict[str, Any]:
        return {v.name: self.get(v.name) for v in self.md.modelVariables
                if v.causality == "output"}

    def step(self, h: float) -> None:
        self.fmu.doStep(self.t, h)
        self.t += h

    def errors(self) -> list[str]:
        return [m for s, _, m in self.messages if s >= 3]

    def free(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


@pytest.fixture
def make_slave(built_fmus: dict[str, Path], extracted: dict[str, Path]
               ) -> Iterator[Callable[..., Slave]]:
    """``make_slave("zpm_plant")`` -> an instantiated Slave (freed after the test)."""
    made: list[Slave] = []

    def make(name: str, instance_name: str = "inst") -> Slave:
        s = Slave(built_fmus[name], extracted[name], instance_name)
        made.append(s)
        return s

    yield make
    for s in made:
        with contextlib.suppress(Exception):  # the test may have freed it already
            s.free()

