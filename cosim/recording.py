"""The master's recording: chosen variables sampled at communication points.

:class:`Recorder` resolves ``"component.variable"`` names once (a vector ``"comp.name"``
stands for ``name[1..3]``) and samples them when the stepping asks; :class:`MasterResult`
holds the series and writes them as CSV.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from zpm_models.atomic import atomic_path

from .slaves import get_values
from .ssp import SSPError
from .wiring import Comp

__all__ = ["MasterResult", "Recorder"]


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
        header = ",".join(["time", *[f'"{n}"' for n in names]])
        with atomic_path(path) as tmp:
            np.savetxt(tmp, table, delimiter=",", header=header, comments="", fmt="%.17g")
        return path


class Recorder:
    """Samples ``names`` of ``comps`` every ``every`` steps (and at the stop time)."""

    def __init__(self, comps: dict[str, Comp], names: list[str], every: int = 1) -> None:
        if every < 1:
            raise SSPError(f"record_every: must be >= 1, got {every!r}")
        self.every = every
        self.columns: list[tuple[str, Comp, int, str]] = []
        for full in names:
            comp_name, _, var = full.partition(".")
            comp = comps.get(comp_name)
            if comp is None:
                raise SSPError(f"record: unknown component in {full!r}")
            if var in comp.variables:
                v = comp.variables[var]
                self.columns.append((full, comp, v.valueReference, v.type))
            elif f"{var}[1]" in comp.variables:
                for i in (1, 2, 3):
                    v = comp.variables[f"{var}[{i}]"]
                    self.columns.append((f"{full}[{i}]", comp, v.valueReference, v.type))
            else:
                raise SSPError(f"record: {comp_name!r} has no variable {var!r}")
        self.times: list[float] = []
        self.rows: list[list[float]] = []

    def sample(self, t: float) -> None:
        """Read every column at communication point ``t``."""
        self.times.append(t)
        self.rows.append([float(get_values(comp, [vr], typ, t, "reading recorded variables")[0])
                          for _, comp, vr, typ in self.columns])

    def result(self, step_size: float) -> MasterResult:
        data = {key: np.array([r[i] for r in self.rows])
                for i, (key, *_) in enumerate(self.columns)}
        return MasterResult(np.array(self.times), data, step_size)
