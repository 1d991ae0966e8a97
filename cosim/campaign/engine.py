"""The distributed campaign engine: samples as dask tasks, results into the store as they come.

* By default a :class:`distributed.LocalCluster` with one single-threaded worker process per
  core is started inside the command and stopped at the end (nothing to start by hand);
  with ``scheduler="tcp://host:port"`` the campaign runs on an existing dask cluster, whose
  workers must be able to import ``cosim`` and ``zpm_models``.
* Each task is one ``(strategy, sample index)``: the worker draws the case from the
  scenario text (so remote workers need no scenario file), runs it with its cached runner
  (:mod:`cosim.campaign.runner`) and returns the metrics. The main process commits every
  result to the :class:`~cosim.campaign.store.ResultStore` as it arrives.
* A sample whose run raises, or whose worker dies (``KilledWorker``, a lost connection or a
  cancelled future), is recorded as failed with the error and submitted once more; the
  campaign completes either way. On the local cluster the scheduler's
  ``allowed-failures`` is 0, so the death of a worker reaches the store instead of being
  retried silently by dask.
* An interrupted campaign loses only the samples that were running; ``resume=True``
  continues with the samples that are not ``ok`` and have not failed twice.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import dataclasses
import functools
import os
import subprocess
import time
import uuid
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.campaign.runner import (
    DEFAULT_ENGINE,
    _scenario,
    prepare_runner,
    resolve_runner,
    run_sample,
)
from cosim.campaign.store import MAX_ATTEMPTS, CampaignInfo, ResultStore

__all__ = ["CampaignError", "CampaignSpec", "CampaignSummary", "code_version", "run_campaign"]


class CampaignError(ValueError):
    """Bad campaign input (the message names the option) or an unusable cluster."""


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """``zpm-cosim <version>`` plus ``git describe --always --dirty`` when in a checkout."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        v = f"zpm-cosim {version('zpm-cosim')}"
    except PackageNotFoundError:
        v = "zpm-cosim (not installed)"
    root = Path(__file__).resolve().parents[2]
    with contextlib.suppress(OSError, subprocess.SubprocessError):
        out = subprocess.run(["git", "-C", str(root), "describe", "--always", "--dirty"],
                             capture_output=True, text=True, timeout=10, check=False)
        if out.returncode == 0 and out.stdout.strip():
            v += f" git {out.stdout.strip()}"
    return v


@dataclass(frozen=True)
class CampaignSpec:
    """What to run: a Monte-Carlo scenario, how many samples, which strategies, which engine.

    Build it with :meth:`from_scenario`, which validates every field.
    """

    scenario: str
    scenario_source: str
    scenario_text: str
    title: str
    samples: int
    seed: int
    strategies: tuple[str, ...]
    engine: str = DEFAULT_ENGINE
    engine_options: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def from_scenario(cls, scenario: str | Path, *, samples: int | None = None,
                      seed: int | None = None, strategies: Sequence[str] | None = None,
                      engine: str = DEFAULT_ENGINE,
                      engine_options: Mapping[str, Any] | None = None
                      ) -> CampaignSpec:
        """A campaign of a shipped scenario (``table3``) or a scenario file.

        Parameters
        ----------
        scenario:
            Name or path; it must have a ``[dispersion]`` table.
        samples, seed:
            Override the scenario's ``dispersion.samples`` and ``dispersion.seed``.
        strategies:
            A subset of the scenario's strategies (default: all of them).
        engine, engine_options:
            The runner (:data:`cosim.campaign.runner.RUNNERS` name or ``module:Class``) and
            the keyword options it is constructed with.

        Raises
        ------
        CampaignError, ScenarioError, RunnerError
            The message names the bad field.
        """
        from cosim.scenario import load_scenario
        from zpm_models.guidance import Strategy

        sc = load_scenario(scenario)
        if sc.dispersion is None:
            raise CampaignError(f"scenario: {sc.name!r} ({sc.source}) has no [dispersion] "
                                f"table; Monte-Carlo scenarios are table3, table4, table5")
        n = sc.dispersion.samples if samples is None else samples
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise CampaignError(f"samples: must be an integer >= 1, got {samples!r}")
        s = sc.dispersion.seed if seed is None else seed
        if isinstance(s, bool) or not isinstance(s, int) or s < 0:
            raise CampaignError(f"seed: must be an integer >= 0, got {seed!r}")
        allowed = [x.value for x in sc.strategies]
        chosen = allowed if not strategies else [Strategy.parse(x).value for x in strategies]
        bad = [x for x in chosen if x not in allowed]
        if bad:
            raise CampaignError(f"strategy: {bad} not in the scenario's strategies {allowed}")
        chosen = list(dict.fromkeys(chosen))
        resolve_runner(engine)
        opts = dict(engine_options or {})
        return cls(scenario=sc.name, scenario_source=sc.source,
                   scenario_text=Path(sc.source).read_text(), title=sc.title, samples=n,
                   seed=s, strategies=tuple(chosen), engine=engine, engine_options=opts)

    def task(self, strategy: str, index: int) -> dict[str, Any]:
        """The payload of one sample's task (see :func:`cosim.campaign.runner.run_sample`)."""
        return {"scenario_text": self.scenario_text, "scenario_source": self.scenario_source,
                "samples": self.samples, "seed": self.seed, "strategy": strategy,
                "index": index, "engine": self.engine,
                "engine_options": dict(self.engine_options)}

    def params(self, strategy: str, index: int) -> dict[str, Any]:
        """The drawn parameters of a sample, computed here (for results lost with a worker)."""
        sc = _scenario(self.scenario_text, self.scenario_source, self.samples, self.seed)
        return sc.sample_case(strategy, index)[1]


@dataclass
class CampaignSummary:
    """What one call of :func:`run_campaign` did."""

    campaign: CampaignInfo
    submitted: int = 0  # samples to run at the start of this call
    ok: int = 0  # finished ok in this call
    failed: int = 0  # failed twice in this call (given up)
    retried: int = 0  # failures that were submitted again
    wall_time: float = 0.0  # [s] from the cluster's start to the last result
    startup_time: float = 0.0  # [s] of wall_time until the cluster was ready
    n_workers: int = 0
    sample_time: float = 0.0  # [s] sum of the runners' wall times of ok samples


def _default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _worker_plugin() -> Any:
    from distributed import WorkerPlugin

    class RunnerCachePlugin(WorkerPlugin):
        """Closes the worker's cached runners (FMU instances) when the plugin or worker ends."""

        name = "zpm-campaign-runners"

        def teardown(self, worker: Any) -> None:
            from cosim.campaign.runner import close_runners

            close_runners()

    return RunnerCachePlugin()


@contextlib.contextmanager
def _client(workers: int | None, scheduler: str | None, connect_timeout: float,
            prepare: Callable[[], None] = lambda: None) -> Iterator[Any]:
    """A dask client on a fresh local cluster, or on the cluster at ``scheduler``.

    ``prepare`` runs once: before the local cluster starts, or once ``scheduler`` answers.
    """
    import dask
    from distributed import Client, LocalCluster

    if scheduler is not None:
        if workers is not None:
            raise CampaignError("workers: --workers sizes the local cluster; it cannot be "
                                "used with --scheduler (the cluster has its own workers)")
        if not isinstance(scheduler, str) or not scheduler.strip():
            raise CampaignError(f"scheduler: expected an address like tcp://host:8786, got "
                                f"{scheduler!r}")
        try:
            client = Client(scheduler, timeout=connect_timeout)
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            raise CampaignError(f"scheduler: cannot connect to {scheduler!r} within "
                                f"{connect_timeout:g} s: {exc}") from None
        try:
            try:
                client.wait_for_workers(1, timeout=connect_timeout)
            except TimeoutError:
                raise CampaignError(f"scheduler: no worker joined {scheduler!r} within "
                                    f"{connect_timeout:g} s") from None
            prepare()
            yield client
        finally:
            client.close()
        return
    n = _default_workers() if workers is None else workers
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise CampaignError(f"workers: must be an integer >= 1, got {workers!r}")
    prepare()
    with dask.config.set({"distributed.scheduler.allowed-failures": 0,
                          "distributed.worker.daemon": True}):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address="127.0.0.1:0", host="127.0.0.1",
                               silence_logs=40)  # logging.ERROR: a killed worker is expected
        try:
            client = Client(cluster)
            try:
                yield client
            finally:
                client.close()
        finally:
            cluster.close()


def _lost(spec: CampaignSpec, strategy: str, index: int, exc: BaseException) -> dict[str, Any]:
    """A failed result for a task whose worker died or whose future was lost."""
    try:
        params: dict[str, Any] | None = spec.params(strategy, index)
    except Exception:  # the draw itself is recorded by the worker when it can
        params = None
    return {"strategy": strategy, "index": index, "params": params, "metrics": None,
            "status": "failed", "error": f"worker lost: {type(exc).__name__}: {exc}",
            "wall_time": None, "worker": None, "engine": spec.engine, "nominal_version": ""}


_LOST_ERRORS: tuple[type[BaseException], ...] = (
    Exception, asyncio.CancelledError, concurrent.futures.CancelledError)


def _check_nominal(result: dict[str, Any], nominals: set[str], spec: CampaignSpec,
                   store: ResultStore) -> None:
    """Refuse an ``ok`` result of another nominal than the campaign's (and learn the first)."""
    nv = str(result.get("nominal_version") or "")
    if result.get("status") != "ok" or not nv:
        return
    if nominals and nv not in nominals:
        raise CampaignError(
            f"nominal_version: campaign {spec.scenario!r} (seed {spec.seed}, engine "
            f"{spec.engine!r}) in {store.path} holds results of nominal {sorted(nominals)}, "
            f"but this run computes {nv!r} (the nominal trajectory or step changed since); "
            f"use --db another file for a new campaign")
    nominals.add(nv)


def run_campaign(spec: CampaignSpec, store: ResultStore, *, resume: bool = False,
                 workers: int | None = None, scheduler: str | None = None,
                 progress: bool = True, connect_timeout: float = 20.0,
                 on_result: Callable[[dict[str, Any], str], None] | None = None
                 ) -> CampaignSummary:
    """Run (or resume) a campaign and commit every sample to ``store`` as it finishes.

    Parameters
    ----------
    spec:
        The campaign (:meth:`CampaignSpec.from_scenario`).
    store:
        The results file.
    resume:
        Continue an existing campaign of the same scenario, seed and engine; without it an
        existing campaign is an error (nothing is overwritten).
    workers:
        Size of the local cluster (default: one worker per core). Not with ``scheduler``.
    scheduler:
        Address of an existing dask scheduler (``tcp://host:port``).
    progress:
        Show a progress bar (rich) with rate and ETA on stderr.
    connect_timeout:
        [s] to reach the scheduler and see a worker.
    on_result:
        Called in the main process after each commit with the result and its final status.

    Returns
    -------
    CampaignSummary

    Raises
    ------
    CampaignError, StoreError
        Bad input or an unreachable cluster; the message names the field. A result computed
        with another nominal trajectory than the campaign's earlier results (a resume after
        the shipped nominal changed, or workers running other code) stops the campaign
        before it is stored: one campaign never mixes nominals.
    """
    from distributed import as_completed

    info = store.open_campaign(
        scenario=spec.scenario, scenario_source=spec.scenario_source,
        scenario_text=spec.scenario_text, title=spec.title, seed=spec.seed,
        samples=spec.samples, engine=spec.engine, engine_options=spec.engine_options,
        strategies=spec.strategies, code_version=code_version(), resume=resume)
    todo = store.todo(info.id, spec.strategies, spec.samples)
    summary = CampaignSummary(campaign=info, submitted=len(todo))
    if not todo:
        return summary
    version = code_version()
    nominals = store.nominal_versions(info.id)
    t_start = time.perf_counter()
    prepare = functools.partial(prepare_runner, spec.engine, spec.engine_options)
    with _client(workers, scheduler, connect_timeout, prepare) as client, \
            _progress(progress, f"{spec.scenario} [{spec.engine}]", len(todo)) as bar:
        summary.n_workers = len(client.scheduler_info(n_workers=-1)["workers"])
        summary.startup_time = time.perf_counter() - t_start
        plugin = _worker_plugin()
        client.register_plugin(plugin, name=plugin.name)
        meta: dict[Any, tuple[str, int]] = {}

        def submit(strategy: str, index: int, priority: int) -> Any:
            fut = client.submit(run_sample, spec.task(strategy, index), pure=False,
                                priority=priority,
                                key=f"zpm-sample-{strategy}-{index}-{uuid.uuid4().hex[:12]}")
            meta[fut] = (strategy, index)
            return fut

        # In (strategy, index) order, retries first: an interruption leaves few holes.
        futures = [submit(s, i, len(todo) - k) for k, (s, i) in enumerate(todo)]
        ac = as_completed(futures)
        try:
            for fut in ac:
                strategy, index = meta.pop(fut)
                try:
                    result = fut.result()
                except _LOST_ERRORS as exc:
                    result = _lost(spec, strategy, index, exc)
                fut.release()
                _check_nominal(result, nominals, spec, store)
                status, attempts = store.record(info.id, result, version)
                if status == "ok":
                    if result["status"] == "ok":
                        summary.ok += 1
                        summary.sample_time += float(result.get("wall_time") or 0.0)
                    bar.advance(ok=True)
                elif attempts < MAX_ATTEMPTS:
                    summary.retried += 1
                    ac.add(submit(strategy, index, len(todo) + 1))
                    bar.note_retry()
                else:
                    summary.failed += 1
                    bar.advance(ok=False)
                if on_result is not None:
                    on_result(result, status)
        finally:
            pending = list(meta)
            if pending:
                client.cancel(pending)
            with contextlib.suppress(Exception):
                client.unregister_worker_plugin(plugin.name)
            summary.wall_time = time.perf_counter() - t_start
    summary.campaign = store.find_campaign(spec.scenario, spec.seed, spec.engine,
                                           spec.engine_options) or info
    return summary


class _Bar:
    """A rich progress bar (count, rate, elapsed, ETA) or nothing."""

    def __init__(self, progress: Any, task: Any) -> None:
        self._p, self._t = progress, task
        self.failed = 0
        self.retries = 0

    def _describe(self) -> str:
        return f"failed {self.failed}, retries {self.retries}"

    def advance(self, ok: bool) -> None:
        if not ok:
            self.failed += 1
        if self._p is not None:
            self._p.update(self._t, advance=1, status=self._describe())

    def note_retry(self) -> None:
        self.retries += 1
        if self._p is not None:
            self._p.update(self._t, status=self._describe())


@contextlib.contextmanager
def _progress(enabled: bool, label: str, total: int) -> Iterator[_Bar]:
    if not enabled:
        yield _Bar(None, None)
        return
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        ProgressColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )
    from rich.text import Text

    class RateColumn(ProgressColumn):
        """Samples per minute (the speed rich estimates over its recent window)."""

        def render(self, task: Any) -> Text:
            speed = task.finished_speed or task.speed
            return Text("-- /min" if speed is None else f"{60.0 * speed:.1f} /min")

    columns = (TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
               RateColumn(), TextColumn("elapsed"), TimeElapsedColumn(), TextColumn("ETA"),
               TimeRemainingColumn(), TextColumn("{task.fields[status]}"))
    with Progress(*columns, console=Console(stderr=True), speed_estimate_period=600.0) as p:
        task = p.add_task(label, total=total, status="failed 0, retries 0")
        yield _Bar(p, task)


def replace_samples(spec: CampaignSpec, samples: int) -> CampaignSpec:
    """The same campaign with another sample count (validated)."""
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise CampaignError(f"samples: must be an integer >= 1, got {samples!r}")
    return dataclasses.replace(spec, samples=samples)
