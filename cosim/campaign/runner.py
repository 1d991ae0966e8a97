"""Per-worker runners: what turns one Monte-Carlo case into its terminal metrics.

A campaign worker (a dask worker process, or the main process) keeps one runner per engine
and reuses it for every sample it is given: ``setup()`` once (build and instantiate FMUs,
load the nominal trajectory ...), then ``run(case)`` per sample (the runner resets its FMU
instances itself), and ``close()`` when the worker shuts down or the campaign ends.

Engines are looked up in :data:`RUNNERS` by name (``"truth"``, and ``"cosim"``, registered
here by its import path :class:`cosim.campaign.cosim_engine.CosimCampaignRunner`), or given as
an import path ``"package.module:ClassName"`` (used by the tests and handy while a runner is
being written).

Only the runner knows how a case is simulated; the engine, the store and the report never
look inside it.
"""

from __future__ import annotations

import contextlib
import importlib
import json
import os
import socket
import threading
import time
import traceback
from collections.abc import Mapping
from typing import Any, ClassVar, Protocol, runtime_checkable

from zpm_models.case import Case
from zpm_models.metrics import TERMINAL_METRIC_NAMES, TerminalMetrics

__all__ = [
    "CPU_TIMES",
    "DEFAULT_ENGINE",
    "RUNNERS",
    "Runner",
    "RunnerError",
    "TruthRunner",
    "close_runners",
    "discard_runner",
    "get_runner",
    "prepare_runner",
    "resolve_runner",
    "run_sample",
]


class RunnerError(ValueError):
    """Unknown engine, or a runner class that does not implement :class:`Runner`."""


@runtime_checkable
class Runner(Protocol):
    """What a campaign engine needs from a simulation back end.

    A runner class is constructed with keyword options only (``Runner(**options)``, the
    JSON-able ``engine_options`` of the campaign, ``{}`` by default), and then:

    * ``setup()`` is called once per worker process, before the first sample;
    * ``run(case)`` is called for each sample, in any order, one at a time per instance;
      it returns the terminal metrics of Tables 2-5 and raises on failure. The runner
      must start every run from a clean state (reset its FMU instances);
    * ``close()`` is called once when the worker shuts down or the runner is discarded
      (after a failed run the engine discards the instance and makes a fresh one).

    Optionally the class has ``prepare(**options)`` (a classmethod or staticmethod), called
    once in the campaign's main process before any worker starts: the place for work that
    workers must not race for, such as building the FMUs into a shared folder. And
    optionally ``check_scenario(scenario, **options)``, called by
    :meth:`~cosim.campaign.engine.CampaignSpec.from_scenario`: raise ``ValueError`` if the
    options do not suit the scenario (the cosim engine's step against its gains).

    Attributes
    ----------
    engine:
        Short name stored with every result (``"truth"``, ``"cosim"``).
    nominal_version:
        Identifies the nominal trajectory (and anything else the results depend on) that
        the runner uses; known after ``setup()``. Stored with every result.
    """

    engine: ClassVar[str]
    nominal_version: str

    def setup(self) -> None: ...

    def run(self, case: Case) -> TerminalMetrics: ...

    def close(self) -> None: ...


class TruthRunner:
    """The monolithic reference runner: :func:`zpm_models.truth.simulate_truth`, one ODE.

    Not a co-simulation: it integrates plant, CMG limits, environment and guidance as one
    system. It is the reference the co-simulation runner is compared with, and the engine
    behind ``zpm mc --engine truth``.

    Parameters
    ----------
    rtol:
        Relative tolerance of the integrator (default: that of :class:`SolverSettings`).
    method:
        ``solve_ivp`` method (default ``DOP853``).
    nominal_file:
        The nominal to fly (default: the shipped one; a path or the content reference of a
        file shipped to the workers, :mod:`cosim.campaign.shipping`); see docs/missions.md.
    """

    engine: ClassVar[str] = "truth"

    def __init__(self, rtol: float | None = None, method: str | None = None,
                 nominal_file: str | None = None) -> None:
        from zpm_models.truth import SolverSettings

        kw: dict[str, Any] = {}
        if rtol is not None:
            if not isinstance(rtol, int | float) or not 0 < rtol < 1:
                raise RunnerError(f"rtol: must be in (0, 1), got {rtol!r}")
            kw["rtol"] = float(rtol)
        if method is not None:
            from scipy.integrate._ivp.ivp import METHODS  # solve_ivp's own table

            if method not in METHODS:
                raise RunnerError(f"method: must be one of {sorted(METHODS)}, "
                                  f"got {method!r}")
            kw["method"] = method
        self.settings = SolverSettings(**kw)
        self.nominal_version = ""
        self._nominal: Any = None
        self.nominal_file = nominal_file

    def setup(self) -> None:
        from cosim.campaign.shipping import local_path
        from zpm_models.nominal import NominalTrajectory, load_default_nominal, nominal_version

        self._nominal = (NominalTrajectory.load(local_path(self.nominal_file))
                         if self.nominal_file else load_default_nominal())
        self.nominal_version = nominal_version(self._nominal)

    def run(self, case: Case) -> TerminalMetrics:
        from zpm_models.truth import simulate_truth

        if self._nominal is None:
            raise RuntimeError("TruthRunner.run before setup()")
        # A coarse output grid: only the final state matters for the metrics.
        return simulate_truth(case, self._nominal, self.settings,
                              t_out=[case.mission.t0, case.mission.tf]).metrics

    def close(self) -> None:
        self._nominal = None


#: Engines by name: a runner class, or its import path ``"module:Class"`` (imported on first
#: use, so that registering costs no import). ``cosim`` is the co-simulation of the four
#: FMUs (:class:`cosim.run.CampaignRunner` plus the ``prepare`` hook, in
#: :mod:`cosim.campaign.cosim_engine`); ``truth`` the monolithic reference.
RUNNERS: dict[str, type | str] = {
    "cosim": "cosim.campaign.cosim_engine:CosimCampaignRunner",
    "truth": TruthRunner,
}

#: The engine of ``zpm mc`` when none is given: the co-simulation of the FMUs.
DEFAULT_ENGINE = "cosim"


def resolve_runner(engine: str) -> type:
    """The runner class of an engine name or of an import path ``"module:Class"``.

    Raises
    ------
    RunnerError
        Unknown name, import failure, or a class without ``setup``/``run``/``close``.
    """
    target: type | str = RUNNERS.get(engine, engine)
    if isinstance(target, type):
        cls = target
    elif ":" in target:
        mod_name, _, cls_name = target.partition(":")
        try:
            cls = getattr(importlib.import_module(mod_name), cls_name)
        except (ImportError, AttributeError) as exc:
            raise RunnerError(f"engine {engine!r}: cannot import {target!r}: {exc}") from None
    else:
        raise RunnerError(f"engine: unknown runner {engine!r}; registered: {sorted(RUNNERS)} "
                          f"(or give 'package.module:ClassName')")
    missing = [m for m in ("setup", "run", "close") if not callable(getattr(cls, m, None))]
    if missing:
        raise RunnerError(f"engine {engine!r}: {cls!r} lacks {missing} (see Runner)")
    return cls


def prepare_runner(engine: str, options: Mapping[str, Any] | None = None) -> None:
    """Call the runner class's optional ``prepare(**options)`` (main process, once)."""
    prepare = getattr(resolve_runner(engine), "prepare", None)
    if callable(prepare):
        prepare(**dict(options or {}))


# ---------------------------------------------------------------------- per-process cache
_CACHE: dict[tuple[str, str], Runner] = {}
_LOCK = threading.Lock()


def _options_key(options: Mapping[str, Any]) -> str:
    return json.dumps(dict(options), sort_keys=True)


def get_runner(engine: str, options: Mapping[str, Any] | None = None) -> Runner:
    """The runner of this process for ``(engine, options)``, set up on first use."""
    return _get_runner(engine, options)[0]


def _get_runner(engine: str, options: Mapping[str, Any] | None) -> tuple[Runner, float]:
    """:func:`get_runner` and the process CPU [s] its construction and setup took (0.0 for
    the cached one)."""
    key = (engine, _options_key(options or {}))
    with _LOCK:
        runner = _CACHE.get(key)
        if runner is not None:
            return runner, 0.0
        c = time.process_time()
        runner = resolve_runner(engine)(**dict(options or {}))
        runner.setup()
        _CACHE[key] = runner
        return runner, time.process_time() - c


def discard_runner(engine: str, options: Mapping[str, Any] | None = None) -> None:
    """Close and forget this process's runner for ``(engine, options)`` (after a failure)."""
    key = (engine, _options_key(options or {}))
    with _LOCK:
        runner = _CACHE.pop(key, None)
    if runner is not None:
        with contextlib.suppress(Exception):  # a broken runner must not hide the error
            runner.close()


def close_runners() -> int:
    """Close every cached runner of this process; returns how many were closed."""
    with _LOCK:
        runners = list(_CACHE.values())
        _CACHE.clear()
    for r in runners:
        with contextlib.suppress(Exception):  # closing is best effort at shutdown
            r.close()
    return len(runners)


# ---------------------------------------------------------------------- the task
_SCENARIOS: dict[tuple[str, int, int], Any] = {}


def _scenario(text: str, source: str, samples: int, seed: int) -> Any:
    """Parse a scenario's TOML text once per process and apply the campaign's overrides."""
    import dataclasses
    import hashlib
    import tomllib

    from cosim.scenario import Scenario

    digest = hashlib.sha256(text.encode()).hexdigest()
    key = (digest, samples, seed)
    sc = _SCENARIOS.get(key)
    if sc is None:
        sc = Scenario.from_dict(tomllib.loads(text), source=source)
        if sc.dispersion is None:
            raise RunnerError(f"{source}: no [dispersion] table, not a Monte-Carlo scenario")
        sc = dataclasses.replace(sc, dispersion=dataclasses.replace(
            sc.dispersion, samples=samples, seed=seed))
        _SCENARIOS[key] = sc
    return sc


def _worker_name() -> str:
    try:
        from distributed import get_worker

        w = get_worker()
        return f"{w.address} pid {os.getpid()}"
    except (ImportError, ValueError):
        return f"{socket.gethostname()} pid {os.getpid()}"


#: The CPU times [s] a result carries. ``cpu_time``: the worker process's CPU while it ran
#: the sample (the draw, the runner's reset and run, the metrics, and what the worker's own
#: threads did meanwhile: in a one-thread worker, what the maneuver cost it), without
#: ``setup_cpu_time``: the runner's construction and ``setup()`` when this sample made the
#: worker's runner (its first, or the first after a failure). ``thread_cpu_time``: the
#: running thread's alone, setup included.
CPU_TIMES = ("cpu_time", "setup_cpu_time", "thread_cpu_time")


def run_sample(task: Mapping[str, Any]) -> dict[str, Any]:
    """Run one sample in this process; the function every worker executes.

    Parameters
    ----------
    task:
        ``scenario_text`` (TOML), ``scenario_source``, ``samples``, ``seed``, ``strategy``,
        ``index``, ``engine``, ``engine_options``.

    Returns
    -------
    dict
        ``strategy``, ``index``, ``params`` (the draw), ``metrics`` (dict of the four floats,
        or ``None``), ``status`` (``ok``/``failed``), ``error`` (traceback text or ``None``),
        ``wall_time`` [s], ``cpu_time`` [s], ``thread_cpu_time`` [s], ``setup_cpu_time``
        [s] (see :data:`CPU_TIMES`), ``worker``, ``engine``, ``nominal_version``. A runner
        exception is returned as a failed result, not raised: only the death of the worker
        itself reaches the engine as an exception.
    """
    t0, c0, p0 = time.perf_counter(), time.thread_time(), time.process_time()
    setup = 0.0
    out: dict[str, Any] = {"strategy": task["strategy"], "index": int(task["index"]),
                           "params": None, "metrics": None, "status": "failed", "error": None,
                           "worker": _worker_name(), "engine": task["engine"],
                           "nominal_version": ""}
    options = task.get("engine_options") or {}
    try:
        sc = _scenario(task["scenario_text"], task["scenario_source"], int(task["samples"]),
                       int(task["seed"]))
        case, params = sc.sample_case(task["strategy"], int(task["index"]))
        out["params"] = params
        runner, setup = _get_runner(task["engine"], options)  # a worker's first sample's
        out["nominal_version"] = str(getattr(runner, "nominal_version", ""))
        metrics = runner.run(case)
        values = {m: float(getattr(metrics, m)) for m in TERMINAL_METRIC_NAMES}
        if not metrics.is_finite():
            raise FloatingPointError(f"non-finite terminal metrics {values}")
        out["metrics"] = values
        out["status"] = "ok"
    except Exception:  # every failure is recorded with its traceback
        out["error"] = traceback.format_exc(limit=8)
        discard_runner(task["engine"], options)  # the next sample gets a fresh instance
    out["wall_time"] = time.perf_counter() - t0
    out["setup_cpu_time"] = setup
    out["cpu_time"] = max(0.0, time.process_time() - p0 - setup)
    out["thread_cpu_time"] = time.thread_time() - c0
    return out
