"""Run Section 4 scenarios through the co-simulation of the four FMUs.

:func:`ensure_fmus` builds the FMUs when they are missing or older than their sources;
:class:`CosimRunner` keeps one :class:`~cosim.master.Master` (four FMU instances) and reuses
it, reset, for every case it runs — the per-worker object of a Monte-Carlo campaign.
"""

from __future__ import annotations

import fnmatch
import functools
import tempfile
import zipfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from zpm_models.case import Case
from zpm_models.guidance import NominalLike, Strategy
from zpm_models.metrics import TerminalMetrics, terminal_metrics
from zpm_models.nominal import NominalTrajectory, nominal_version

from .components import ComponentSwap, file_sha256, swaps_from_options
from .fmu_build import DEFAULT_DEST, FMUS_DIR, MODELS_DIR, build_all
from .master import Master, MasterResult
from .step_check import DEFAULT_STEP
from .zpm_system import BUNDLED_NOMINAL as _BUNDLED_NOMINAL
from .zpm_system import COMPONENT_FMUS, RECORD, case_parameters, zpm_system

__all__ = ["DEFAULT_STEP", "CampaignRunner", "CosimRun", "CosimRunner", "ensure_fmus",
           "fmu_nominal", "run_case"]



def _newest_source() -> float:
    files = [*FMUS_DIR.rglob("*.py"), *FMUS_DIR.rglob("*.toml"), *MODELS_DIR.glob("*.py"),
             *MODELS_DIR.glob("data/*")]
    return max(f.stat().st_mtime for f in files)


def ensure_fmus(dest: Path = DEFAULT_DEST, rebuild: bool = False) -> Path:
    """The folder with the four built FMUs; builds them if missing, stale or ``rebuild``."""
    dest = Path(dest)
    wanted = [dest / f"{ident}.fmu" for ident in COMPONENT_FMUS.values()]
    if rebuild or not all(p.is_file() for p in wanted) or \
            min(p.stat().st_mtime for p in wanted) < _newest_source():
        names = [f"zpm_{c}" for c in COMPONENT_FMUS]
        build_all(dest=dest, names=names)
    return dest



def fmu_nominal(fmu: str | Path) -> NominalTrajectory:
    """The nominal trajectory bundled in a guidance FMU: the one its command tracks.

    Read from the ``.fmu`` itself (and checked against its content hash), so the initial
    states, the metrics and the recorded ``nominal_version`` are those of the FMU that
    runs, not of the source tree's copy.
    """
    fmu = Path(fmu)
    st = fmu.stat()
    return _fmu_nominal(str(fmu.resolve()), st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=4)
def _fmu_nominal(fmu: str, mtime_ns: int, size: int) -> NominalTrajectory:
    with zipfile.ZipFile(fmu) as z:
        members = [n for n in z.namelist() if fnmatch.fnmatch(n, _BUNDLED_NOMINAL)]
        if len(members) != 1:
            raise ValueError(f"{fmu}: expected one bundled nominal data file "
                             f"({_BUNDLED_NOMINAL}), found {members}")
        data = z.read(members[0])
    with tempfile.TemporaryDirectory(prefix="zpm-nominal-") as d:
        path = Path(d) / Path(members[0]).name
        path.write_bytes(data)
        nominal = NominalTrajectory.load(path)
    nominal.path = None  # it lives inside the FMU
    return nominal


@dataclass
class CosimRun:
    """One co-simulated maneuver: its recording and terminal errors."""

    case: Case
    result: MasterResult
    metrics: TerminalMetrics

    def series(self) -> dict[str, np.ndarray]:
        """Time series by column name (``plant.sigma_BO[1]`` ...), plus ``time``."""
        return {"time": self.result.time, **self.result.data}


class CosimRunner:
    """Runs cases through one reusable set of FMU instances.

    Parameters
    ----------
    fmu_dir:
        Folder with ZpmPlant.fmu, ZpmEnvironment.fmu, ZpmCmg.fmu, ZpmGuidance.fmu.
    step_size:
        Communication step [s].
    nominal:
        The nominal to fly (initial states, metrics and the guidance's ``nominal_file``);
        default: the one bundled in the guidance FMU (:func:`fmu_nominal`). A nominal
        loaded from a file is passed to the guidance FMU by its path, no rebuild; one
        without a path must be the FMU's own (same content hash).
    components:
        Replaced components (:class:`cosim.components.ComponentSwap`, checked before with
        :func:`cosim.components.check_swaps`).
    backend:
        ``"python"`` (the PythonFMU FMUs of ``fmu_dir``) or ``"c"``: every component not in
        ``components`` is its C FMU, built into ``fmu_dir`` if missing or stale, the guidance
        for ``nominal`` (default: the shipped one); :func:`cosim.c_fmu.with_backend`.

    A guidance FMU that carries its nominals (the C one) is given the one of ``nominal``'s
    file by its carried name, and refused if it carries no table of that file.
    """

    def __init__(self, fmu_dir: str | Path | None = None, step_size: float = DEFAULT_STEP,
                 nominal: NominalLike | None = None,
                 components: Mapping[str, ComponentSwap] | None = None,
                 backend: str = "python") -> None:
        from .c_fmu import carried_nominal_file, with_backend

        self.fmu_dir = Path(fmu_dir) if fmu_dir is not None else ensure_fmus()
        self.step_size = float(step_size)
        nominal, components = with_backend(backend, nominal, components, self.fmu_dir)
        carried = fmu_nominal(self.fmu_dir / f"{COMPONENT_FMUS['guidance']}.fmu")
        given = getattr(nominal, "metadata", {}).get("content_hash")
        if nominal is not None and getattr(nominal, "path", None) is None and \
                given != carried.metadata["content_hash"]:
            raise ValueError(
                f"nominal: content hash {str(given)[:12]}... "
                f"is not that of the nominal the guidance FMU in {self.fmu_dir} carries "
                f"({carried.metadata['content_hash'][:12]}...); load it from its file")
        self.nominal: NominalLike = nominal or carried
        self.components = dict(components or {})
        guidance = self.components.get("guidance")
        path = getattr(self.nominal, "path", None)
        self._nominal_file = carried_nominal_file(guidance.fmu, path) \
            if guidance is not None and path is not None else None
        self._master: Master | None = None

    def setup(self) -> None:
        """Instantiate the FMUs (once per worker)."""
        if self._master is None:
            from cosim.scenario import load_scenario

            template = load_scenario("4.1").case(Strategy.RTAC)
            system = zpm_system(template, self.nominal, fmu_dir=self.fmu_dir.resolve(),
                                step_size=self.step_size, components=self.components)
            self._master = Master(system)
            # instantiate: the setup loads the FMUs, not case 1 (a C guidance by the name
            # of the table it carries, as in run)
            self._master.initialize(parameters=None if self._nominal_file is None else
                                    {"guidance": {"nominal_file": self._nominal_file}})

    def run(self, case: Case, record: list[str] | None = None, record_every_s: float = 10.0,
            progress: Callable[[float], None] | None = None) -> CosimRun:
        """Co-simulate ``case`` from t0 to tf; instances are reset, not re-created."""
        self.setup()
        assert self._master is not None
        params = case_parameters(case, self.nominal, max_internal_step=self.step_size)
        if self._nominal_file is not None:  # the table the guidance carries, by its name
            params["guidance"]["nominal_file"] = self._nominal_file
        m = self._master
        m.initialize(start_time=case.mission.t0, parameters=params)
        every = max(1, round(record_every_s / self.step_size))
        res = m.run(stop_time=case.mission.tf, step_size=self.step_size,
                    record=RECORD if record is None else record, record_every=every,
                    progress=progress)
        s = m.get("plant", "sigma_BO")
        w = m.get("plant", "omega_BI_B")
        h = m.get("cmg", "h_cmg_B")
        metrics = terminal_metrics(np.asarray(s), np.asarray(w), np.asarray(h), case.J_true,
                                   self.nominal.sample(case.mission.tf),
                                   case.mission.inertia_B)
        return CosimRun(case, res, metrics)

    def close(self) -> None:
        if self._master is not None:
            self._master.close()
            self._master = None

    def __enter__(self) -> CosimRunner:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def run_case(case: Case, fmu_dir: str | Path | None = None, step_size: float = DEFAULT_STEP,
             **kwargs: object) -> CosimRun:
    """One case, with a runner of its own."""
    with CosimRunner(fmu_dir, step_size) as r:
        return r.run(case, **kwargs)  # type: ignore[arg-type]


class CampaignRunner:
    """The co-simulation engine of ``zpm mc`` (the :class:`cosim.campaign.runner.Runner`
    protocol): four FMU instances per worker, reset for every sample.

    Parameters
    ----------
    step_size:
        Communication step [s].
    fmu_dir:
        Folder of the built FMUs; default ``build/fmus`` (built if missing or stale; the
        campaign's main process builds them before the workers start).
    nominal_file:
        The nominal to fly, passed to the guidance FMU (default: the FMU's own): a path or
        the content reference of a shipped file (:mod:`cosim.campaign.shipping`).
    components:
        Replaced components, ``{"cmg": {"fmu": <content reference>, "renames": {...},
        "parameters": {...}}}`` (:func:`cosim.components.swaps_to_options`); their content
        hashes are part of ``nominal_version``, so one campaign never mixes two FMUs.
    """

    engine = "cosim"

    def __init__(self, step_size: float = DEFAULT_STEP, fmu_dir: str | None = None,
                 nominal_file: str | None = None,
                 components: Mapping[str, Mapping[str, Any]] | None = None) -> None:
        if not (isinstance(step_size, int | float) and 0 < step_size <= 100):
            raise ValueError(f"engine option step_size: must be in (0, 100] s, "
                             f"got {step_size!r}")
        self.step_size = float(step_size)
        self.fmu_dir = fmu_dir
        self.nominal_file = nominal_file
        self.components = dict(components or {})
        swaps_from_options(self.components, Path)  # checks the option's shape, here
        self.nominal_version = ""
        self._runner: CosimRunner | None = None

    def setup(self) -> None:
        from .campaign.shipping import local_path

        nominal = NominalTrajectory.load(local_path(self.nominal_file)) \
            if self.nominal_file else None
        swaps = swaps_from_options(self.components, local_path)
        self._runner = CosimRunner(self.fmu_dir or ensure_fmus(), self.step_size, nominal,
                                   components=swaps)
        self._runner.setup()
        # the nominal flown (by default the guidance FMU's own) and its mission, and the
        # content of every replacement FMU
        self.nominal_version = f"{nominal_version(self._runner.nominal)}/h={self.step_size:g}" \
            + "".join(f"/{c}=sha256:{file_sha256(s.fmu)}" for c, s in sorted(swaps.items()))

    def run(self, case: Case) -> TerminalMetrics:
        if self._runner is None:
            raise RuntimeError("CampaignRunner.run before setup()")
        return self._runner.run(case, record=[], record_every_s=1e9).metrics

    def close(self) -> None:
        if self._runner is not None:
            self._runner.close()
            self._runner = None
