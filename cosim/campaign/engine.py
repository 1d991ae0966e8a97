"""The distributed campaign engine: samples as dask tasks, results into the store as they come.

* By default a :class:`distributed.LocalCluster` with one single-threaded worker process per
  core is started inside the command and stopped at the end (nothing to start by hand);
  with ``scheduler="tcp://host:port"`` the campaign runs on an existing dask cluster, whose
  workers must be able to import ``cosim`` and ``zpm_models``.
* Each task is one ``(strategy, sample index)``: the worker draws the case from the
  scenario text (so remote workers need no scenario file), runs it with its cached runner
  (:mod:`cosim.campaign.runner`) and returns the metrics. The main process commits every
  result to the :class:`~cosim.campaign.store.ResultStore` as it arrives.
* A sample whose run raises (its own error) is recorded as ``failed`` and submitted once
  more; after :data:`~cosim.campaign.store.MAX_ATTEMPTS` such runs it stays failed.
* A run lost with its worker (``KilledWorker``, a lost connection, a cancelled future) is
  not the sample's failure: it is recorded as ``lost`` (not charged) and run again, up to
  :data:`MAX_LOST_PER_CALL` times per call; ``resume=True`` reruns whatever is still lost.
  On the local cluster the scheduler's ``allowed-failures`` is 0, so the death of a worker
  reaches the store instead of being retried silently by dask.
* One driver per campaign: the driver holds the campaign's lease in the store
  (:meth:`~cosim.campaign.store.ResultStore.held_lease`) and commits only while it does.
* The to-do list is streamed from the store and at most a few tasks per worker are in
  flight, so the memory does not grow with the number of samples.
* An interrupted campaign loses only the samples that were running; ``resume=True``
  continues with the samples that are not ``ok`` and have not failed twice.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import dataclasses
import functools
import inspect
import json
import math
import os
import subprocess
import time
import uuid
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.campaign import shipping
from cosim.campaign.runner import (
    DEFAULT_ENGINE,
    _scenario,
    prepare_runner,
    resolve_runner,
    run_sample,
)
from cosim.campaign.store import MAX_ATTEMPTS, CampaignInfo, ResultStore
from cosim.scenario import MAX_SAMPLES

#: A sample whose run is lost with its worker this often in one call is left ``lost`` (for
#: ``--resume``) instead of being submitted again: a run that kills every worker it gets
#: must not loop forever.
MAX_LOST_PER_CALL = 3
NO_WORKER_TIMEOUT = 120.0  # [s] without any worker before a waiting campaign stops
_WATCH_PERIOD = 5.0  # [s] between looks for workers while no sample finishes

#: Tasks in flight per worker thread (the rest of the to-do list stays in the store). One:
#: a task queued behind a run that kills its worker would die with it, and a sample must
#: not be left lost for another's crash; the cost is one round trip per sample (ms).
_IN_FLIGHT_PER_THREAD = 1

__all__ = ["LOCAL_CLUSTER", "MAX_LOST_PER_CALL", "CampaignError", "CampaignSpec", "CampaignSummary",
           "check_engine_options", "code_version", "run_campaign", "shared_cluster"]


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
    from cosim.layout import ROOT

    with contextlib.suppress(OSError, subprocess.SubprocessError):
        out = subprocess.run(["git", "-C", str(ROOT), "describe", "--always", "--dirty"],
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
        from cosim.scenario import list_scenarios, load_scenario
        from zpm_models.guidance import Strategy

        sc = load_scenario(scenario)
        if sc.dispersion is None:
            shipped = [n for n in list_scenarios() if load_scenario(n).dispersion is not None]
            raise CampaignError(f"scenario: {sc.name!r} ({sc.source}) has no [dispersion] "
                                f"table; the shipped Monte-Carlo scenarios are "
                                f"{', '.join(shipped)}")
        n = sc.dispersion.samples if samples is None else samples
        _check_samples(n)
        s = sc.dispersion.seed if seed is None else seed
        if isinstance(s, bool) or not isinstance(s, int) or s < 0:
            raise CampaignError(f"seed: must be an integer >= 0, got {seed!r}")
        allowed = [x.value for x in sc.strategies]
        chosen = allowed if not strategies else [Strategy.parse(x).value for x in strategies]
        bad = [x for x in chosen if x not in allowed]
        if bad:
            raise CampaignError(f"strategy: {bad} not in the scenario's strategies {allowed}")
        chosen = list(dict.fromkeys(chosen))
        opts = check_engine_options(engine, engine_options)
        check = getattr(resolve_runner(engine), "check_scenario", None)
        if callable(check):  # e.g. the cosim engine's step against the scenario's gains
            try:
                check(sc, **opts)
            except ValueError as exc:
                raise CampaignError(f"engine_option: {exc} (scenario {sc.source})") from None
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


def _check_samples(n: object) -> None:
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_SAMPLES:
        raise CampaignError(f"samples: must be an integer in [1, {MAX_SAMPLES}], got {n!r}")


def check_engine_options(engine: str, options: Mapping[str, Any] | None) -> dict[str, Any]:
    """Validate ``--engine-option`` keys and values here, before any task is submitted.

    The keys must be keyword parameters of the runner class, the values JSON with finite
    numbers (they are part of the campaign's identity), and the class must accept them: it
    is constructed once, never set up, so that its own checks run in the main process.

    Raises
    ------
    CampaignError, RunnerError
        The message names the option.
    """
    cls = resolve_runner(engine)
    opts = dict(options or {})
    bad = [k for k in opts if not isinstance(k, str) or not k.isidentifier()]
    if bad:
        raise CampaignError(f"engine_option: keys must be identifiers, got {bad}")
    try:
        json.dumps(opts, allow_nan=False, sort_keys=True)
    except (TypeError, ValueError) as exc:
        raise CampaignError(f"engine_option: values must be JSON with finite numbers, got "
                            f"{opts!r} ({exc})") from None
    params = inspect.signature(cls).parameters
    if not any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        unknown = sorted(set(opts) - set(params))
        if unknown:
            raise CampaignError(f"engine_option: {engine!r} takes {sorted(params)}, got "
                                f"unknown {unknown}")
    try:
        cls(**opts)
    except (TypeError, ValueError) as exc:
        raise CampaignError(f"engine_option: {exc}") from None
    return opts


@dataclass
class CampaignSummary:
    """What one call of :func:`run_campaign` did."""

    campaign: CampaignInfo
    submitted: int = 0  # samples to run at the start of this call
    lost_before: int = 0  # of those, lost with their worker in an earlier call
    ok: int = 0  # finished ok in this call
    failed: int = 0  # failed MAX_ATTEMPTS times with their own error in this call (given up)
    retried: int = 0  # own failures that were submitted again
    rerun: int = 0  # runs lost with their worker that were submitted again
    lost: int = 0  # samples left lost at the end of this call (for --resume)
    wall_time: float = 0.0  # [s] from the cluster's start to the last result
    startup_time: float = 0.0  # [s] of wall_time until the cluster was ready
    n_workers: int = 0
    sample_time: float = 0.0  # [s] sum of the runners' wall times of ok samples
    #: [s] sums over the ok samples of their CPU times (runner.CPU_TIMES): ``cpu_time`` is
    #: the worker's CPU for the maneuver, ``setup_cpu_time`` the runners' setups
    sample_cpu_time: float = 0.0
    sample_thread_cpu_time: float = 0.0
    setup_cpu_time: float = 0.0
    driver_cpu_time: float = 0.0  # [s] of this process from the cluster's start to the end

    @property
    def maneuver_cpu(self) -> float | None:
        """[s] CPU one ok maneuver cost its worker (setups apart), ``None`` without one."""
        return self.sample_cpu_time / self.ok if self.ok else None


def _default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


#: A worker's own periodic work that a campaign slows while it runs (period in ms; a
#: profiler period of :data:`PAUSED_MS` pauses it), restored when it ends: dask's
#: statistical profiler samples the stack of the running task every 10 ms (for the
#: dashboard), the tick measures the event loop's latency every 20 ms, the system monitor
#: polls psutil every 500 ms. In a one-thread worker on table4 samples the worker process
#: spent several per cent of a maneuver's CPU beside the task's thread with dask's
#: defaults, about 1-2 % with these (``benchmarks/bench_campaign.py --quiet-ab``, whose
#: figures docs/campaigns.md quotes).
PAUSED_MS = 1e9
QUIET_WORKER = {"profile": PAUSED_MS, "profile-cycle": PAUSED_MS, "tick": 1000.0,
                "monitor": 5000.0}


def _worker_plugin() -> Any:
    from distributed import WorkerPlugin

    class RunnerCachePlugin(WorkerPlugin):
        """Quiets the worker while the campaign runs (:data:`QUIET_WORKER`), and closes its
        cached runners (FMU instances) when the plugin or the worker ends."""

        name = "zpm-campaign-runners"

        def __init__(self) -> None:
            self.saved: dict[str, float] = {}

        @staticmethod
        def _period(pc: Any, ms: float) -> None:
            # A worker that joins later starts its callbacks after this plugin's setup: a
            # period (not stop()) is what start() keeps.
            pc.callback_time = ms
            if pc.is_running():  # reschedule at once, not after the old period
                pc.stop()
                pc.start()

        def setup(self, worker: Any) -> None:
            callbacks = getattr(worker, "periodic_callbacks", {})
            for key, ms in QUIET_WORKER.items():
                pc = callbacks.get(key)
                if pc is not None and pc.callback_time < ms:
                    self.saved[key] = pc.callback_time
                    self._period(pc, ms)

        def teardown(self, worker: Any) -> None:
            from cosim.campaign.runner import close_runners

            close_runners()
            callbacks = getattr(worker, "periodic_callbacks", {})
            for key, ms in self.saved.items():
                pc = callbacks.get(key)
                if pc is not None:
                    self._period(pc, ms)

    return RunnerCachePlugin()


def _check_seconds(name: str, value: object) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or \
            not (math.isfinite(value) and value > 0):
        raise CampaignError(f"{name}: must be a positive finite number of seconds, "
                            f"got {value!r}")


@contextlib.contextmanager
def _client(workers: int | None, scheduler: str | None, connect_timeout: float,
            prepare: Callable[[], None] = lambda: None) -> Iterator[Any]:
    """A dask client on a fresh local cluster, or on the cluster at ``scheduler``.

    ``prepare`` runs once: before the local cluster starts, or once ``scheduler`` answers.
    Inside :func:`shared_cluster` the local cluster is the shared one.
    """
    from distributed import Client

    _check_seconds("connect_timeout", connect_timeout)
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
    shared = _SHARED.get("stack")
    if shared is not None:  # inside shared_cluster(): its cluster, started by the first
        if "client" not in _SHARED:
            _SHARED["client"] = shared.enter_context(_local_client(n))
            _SHARED["workers"] = n
        elif _SHARED["workers"] != n:
            raise CampaignError(f"workers: the shared cluster has {_SHARED['workers']} "
                                f"workers, this campaign asks for {n}")
        yield _SHARED["client"]
        return
    with _local_client(n) as client:
        yield client


#: The settings of every local cluster we start (``n_workers`` apart): one-thread worker
#: processes on loopback; the scheduler's and the dashboard's port the system picks (the
#: workers' are picked so by default), so two clusters at once never ask for the same one
#: (dask's default dashboard port 8787 made the second warn and move); logs at
#: ``logging.ERROR`` only (a killed worker is expected).
LOCAL_CLUSTER: dict[str, Any] = {"threads_per_worker": 1, "processes": True, "host": "127.0.0.1",
                                 "scheduler_port": 0, "dashboard_address": "127.0.0.1:0",
                                 "silence_logs": 40}


@contextlib.contextmanager
def _local_client(n: int) -> Iterator[Any]:
    """A client on a new local cluster of ``n`` one-thread worker processes."""
    import dask
    from distributed import Client, LocalCluster

    # The scheduler and the nannies, in this process, as quiet as the workers.
    quiet = {"distributed.worker.profile.enabled": QUIET_WORKER["profile"] < PAUSED_MS,
             "distributed.admin.tick.interval": f"{QUIET_WORKER['tick']:g}ms",
             "distributed.admin.system-monitor.interval": f"{QUIET_WORKER['monitor']:g}ms"}
    with dask.config.set({"distributed.scheduler.allowed-failures": 0,
                          "distributed.worker.daemon": True, **quiet}):
        cluster = LocalCluster(n_workers=n, **LOCAL_CLUSTER)
        try:
            client = Client(cluster)
            try:
                yield client
            finally:
                _stop_heartbeats(client)
                client.close()
        finally:
            cluster.close()


def _stop_worker_heartbeat(dask_worker: Any) -> None:
    """On a worker: stop its heartbeat to the scheduler (and the stream's keep-alive)."""
    for key in ("heartbeat", "keep-alive"):
        pc = dask_worker.periodic_callbacks.get(key)
        if pc is not None:
            pc.stop()


def _stop_heartbeats(client: Any) -> None:
    """Before a local cluster closes: no worker heartbeats any more.

    A worker keeps its heartbeat running until late in its own close (after its plugins'
    teardown), and a heartbeat that meets the closing scheduler is logged by the worker
    process as ``ERROR - Failed to communicate with scheduler during heartbeat`` with a
    traceback, on the terminal of ``zpm mc`` / ``zpm reproduce`` after a run that went
    well. Stopped here, while the scheduler still answers, none is left to fail; the
    scheduler does not miss them in the seconds the close takes (its worker TTL is
    minutes). A worker that does not answer within ``_STOP_HEARTBEAT_TIMEOUT`` is left to
    its nanny, which closes (at worst kills) it before the scheduler closes."""
    with contextlib.suppress(Exception):  # callback_timeout: Client.sync's, not the function's
        client.run(_stop_worker_heartbeat, on_error="ignore",
                   callback_timeout=_STOP_HEARTBEAT_TIMEOUT)


_STOP_HEARTBEAT_TIMEOUT = 10.0  # [s]


_SHARED: dict[str, Any] = {}


@contextlib.contextmanager
def shared_cluster() -> Iterator[None]:
    """Run every campaign inside on one local cluster, started by the first campaign (after
    its runner's ``prepare``) and stopped at the exit, instead of one cluster each.

    For several campaigns in one process (``zpm reproduce``'s three tables): the cluster's
    start-up and the workers' imports are paid once. The workers' runners are still closed
    and set up again per campaign (its worker plugin), and a campaign asking another
    ``workers`` than the first is refused (``CampaignError``). A campaign with
    ``scheduler`` uses that cluster, not this one. Not reentrant.
    """
    if _SHARED:
        raise CampaignError("shared_cluster: already inside one")
    with contextlib.ExitStack() as stack:
        _SHARED["stack"] = stack
        try:
            yield
        finally:
            _SHARED.clear()


def _lost(spec: CampaignSpec, strategy: str, index: int, exc: BaseException) -> dict[str, Any]:
    """A failed result for a task whose worker died or whose future was lost."""
    try:
        params: dict[str, Any] | None = spec.params(strategy, index)
    except Exception:  # the draw itself is recorded by the worker when it can
        params = None
    return {"strategy": strategy, "index": index, "params": params, "metrics": None,
            "status": "lost", "error": f"worker lost: {type(exc).__name__}: {exc}",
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
            f"but this run computes {nv!r} (the nominal trajectory, the step or a replaced "
            f"FMU changed since); use --db another file for a new campaign")
    nominals.add(nv)


def run_campaign(spec: CampaignSpec, store: ResultStore, *, resume: bool = False,
                 workers: int | None = None, scheduler: str | None = None,
                 progress: bool = True, connect_timeout: float = 20.0,
                 on_result: Callable[[dict[str, Any], str], None] | None = None,
                 no_worker_timeout: float = NO_WORKER_TIMEOUT) -> CampaignSummary:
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
    no_worker_timeout:
        [s] a campaign whose cluster has had no worker this long while samples wait stops
        with ``CampaignError`` (what is committed stays; ``--resume`` runs the rest).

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
    _check_seconds("no_worker_timeout", no_worker_timeout)
    token = store.new_token()
    info = store.open_campaign(
        scenario=spec.scenario, scenario_source=spec.scenario_source,
        scenario_text=spec.scenario_text, title=spec.title, seed=spec.seed,
        samples=spec.samples, engine=spec.engine, engine_options=spec.engine_options,
        strategies=spec.strategies, code_version=code_version(), resume=resume,
        lease_token=token)
    with store.held_lease(info.id, token) as lease_lost:
        n_todo, n_lost = store.count_todo(info.id, spec.strategies, spec.samples)
        summary = CampaignSummary(campaign=info, submitted=n_todo, lost_before=n_lost)
        if n_todo:
            try:
                _run(spec, store, info, token, lease_lost, summary, workers=workers,
                     scheduler=scheduler, progress=progress, connect_timeout=connect_timeout,
                     on_result=on_result, no_worker_timeout=no_worker_timeout)
            except CampaignError:
                store.drop_if_empty(info.id)  # e.g. no cluster: nothing blocks the rerun
                raise
    summary.campaign = store.find_campaign(spec.scenario, spec.seed, spec.engine,
                                           spec.engine_options) or info
    return summary


def _run(spec: CampaignSpec, store: ResultStore, info: CampaignInfo, token: str,
         lease_lost: Any, summary: CampaignSummary, *, workers: int | None,
         scheduler: str | None, progress: bool, connect_timeout: float,
         on_result: Callable[[dict[str, Any], str], None] | None,
         no_worker_timeout: float) -> None:
    """The body of :func:`run_campaign` once the campaign and its lease are held: start the
    cluster, keep a window of samples in flight, commit each result as it comes."""
    t_start, c_start = time.perf_counter(), time.process_time()
    prepare = functools.partial(prepare_runner, spec.engine, spec.engine_options)
    with _client(workers, scheduler, connect_timeout, prepare) as client, \
            _progress(progress, f"{spec.scenario} [{spec.engine}]", summary.submitted) as bar:
        workers_info = client.scheduler_info(n_workers=-1)["workers"]
        summary.n_workers = len(workers_info)
        threads = sum(int(w.get("nthreads", 1)) for w in workers_info.values())
        summary.startup_time = time.perf_counter() - t_start
        plugin = _worker_plugin()
        client.register_plugin(plugin, name=plugin.name)
        shipped = shipping.plugin(spec.engine_options)  # the FMUs/nominal, by content
        if shipped is not None:
            client.register_plugin(shipped, name=shipped.name)
        d = _Dispatch(spec, store, info, token, client, summary, bar,
                      window=_IN_FLIGHT_PER_THREAD * max(1, threads))
        d.refill()
        try:
            for fut in _finished(d, client, no_worker_timeout):
                result, status = d.commit(fut, lease_lost)
                if on_result is not None:
                    on_result(result, status)
                d.refill()
        finally:
            pending = list(d.meta)
            if pending:
                client.cancel(pending)
            with contextlib.suppress(Exception):
                client.unregister_worker_plugin(plugin.name)
            if shipped is not None:
                with contextlib.suppress(Exception):
                    client.unregister_worker_plugin(shipped.name)
            summary.wall_time = time.perf_counter() - t_start
            summary.driver_cpu_time = time.process_time() - c_start


def _finished(d: _Dispatch, client: Any, no_worker_timeout: float) -> Iterator[Any]:
    """The samples in flight of ``d`` as they finish (it may submit more meanwhile).

    Raises ``CampaignError`` once the cluster has had no worker for ``no_worker_timeout``
    seconds while samples wait: a remote cluster scaled to zero would otherwise leave the
    campaign waiting for ever. On our local cluster a nanny that gave up (it failed to
    restart its worker) is replaced first (:func:`_replace_dead_local_workers`)."""
    from distributed import wait

    alone_since: float | None = None
    while d.meta:
        try:
            done, _ = wait(list(d.meta), timeout=min(_WATCH_PERIOD, no_worker_timeout),
                           return_when="FIRST_COMPLETED")
        except TimeoutError:
            if client.scheduler_info(n_workers=-1)["workers"]:
                alone_since = None
                continue
            _replace_dead_local_workers(client)
            now = time.monotonic()
            alone_since = now if alone_since is None else alone_since
            if now - alone_since >= no_worker_timeout:
                raise CampaignError(
                    f"scheduler: no worker in the cluster for {no_worker_timeout:g} s while "
                    f"{len(d.meta)} samples wait; the results so far are committed: start "
                    f"workers and rerun with --resume") from None
            continue
        alone_since = None
        for fut in done:
            if fut in d.meta:
                yield fut


def _replace_dead_local_workers(client: Any) -> int:
    """On a local cluster of ours: replace each nanny that gave up with a new one.

    A nanny restarts its worker after the worker's death, but if that new worker fails to
    start (on a loaded machine, after a run that killed its worker three times) the nanny
    stays closed, and the cluster has a worker less for good; with every nanny gone the
    campaign would wait for ``no_worker_timeout`` and stop. Its spec is given a new name,
    so that the cluster closes the dead nanny and starts a new one (``SpecCluster`` opens
    and closes workers by the names of ``worker_spec``). Returns how many were replaced;
    0 on a ``--scheduler`` cluster, which is not ours to mend."""
    from distributed.core import Status

    cluster = getattr(client, "cluster", None)
    specs = getattr(cluster, "worker_spec", None)
    if cluster is None or specs is None or cluster.status != Status.running:
        return 0
    dead = [name for name, w in list(cluster.workers.items())
            if name in specs and getattr(w, "status", None) in (
                Status.closing, Status.closed, Status.failed)]
    for name in dead:
        specs[f"{name}+"] = specs.pop(name)
    if dead:
        cluster.scale(len(specs))  # closes the dead, starts their replacements
    return len(dead)


class _Dispatch:
    """The samples in flight of one :func:`_run`: what to submit next, and what a finished
    sample's result means (committed, rerun after a lost worker, retried after a failure, or
    given up)."""

    def __init__(self, spec: CampaignSpec, store: ResultStore, info: CampaignInfo, token: str,
                 client: Any, summary: CampaignSummary, bar: _Bar, window: int) -> None:
        self.spec, self.store, self.info, self.token = spec, store, info, token
        self.client, self.summary, self.bar = client, summary, bar
        self.window = window
        self.version = code_version()
        self.nominals = store.nominal_versions(info.id)
        self.todo = store.iter_todo(info.id, spec.strategies, spec.samples)
        self.meta: dict[Any, tuple[str, int]] = {}  # future -> (strategy, sample index)
        self.lost_here: dict[tuple[str, int], int] = {}
        self.consecutive_lost = 0
        self.seq = 0

    def submit(self, strategy: str, index: int, first: bool = False) -> None:
        self.seq += 1  # earlier samples first; a rerun goes before new samples
        fut = self.client.submit(
            run_sample, self.spec.task(strategy, index), pure=False,
            priority=-self.seq if first else 1,
            key=f"zpm-sample-{strategy}-{index}-{uuid.uuid4().hex[:12]}")
        self.meta[fut] = (strategy, index)

    def refill(self) -> None:
        while len(self.meta) < self.window:
            nxt = next(self.todo, None)
            if nxt is None:
                return
            self.submit(*nxt, first=True)

    def commit(self, fut: Any, lease_lost: Any) -> tuple[dict[str, Any], str]:
        """Store the result of ``fut``; returns it with the store's status for it."""
        spec, store, info = self.spec, self.store, self.info
        strategy, index = self.meta.pop(fut)
        try:
            result = fut.result()
        except _LOST_ERRORS as exc:
            result = _lost(spec, strategy, index, exc)
        fut.release()
        if lease_lost.is_set():
            raise CampaignError(f"lease: this runner lost campaign {info.id} in "
                                f"{store.path} to another (stalled for more than "
                                f"{store.lease_ttl:g} s); stopped")
        _check_nominal(result, self.nominals, spec, store)
        status, attempts = store.record(info.id, result, self.version, lease_token=self.token)
        self.summary.setup_cpu_time += float(result.get("setup_cpu_time") or 0.0)
        if status == "lost":
            self._lost(strategy, index, result)
            return result, status
        self.consecutive_lost = 0
        summary, bar = self.summary, self.bar
        if status == "ok":
            if result["status"] == "ok":
                summary.ok += 1
                summary.sample_time += float(result.get("wall_time") or 0.0)
                summary.sample_cpu_time += float(result.get("cpu_time") or 0.0)
                summary.sample_thread_cpu_time += float(result.get("thread_cpu_time") or 0.0)
            bar.advance(ok=True)
        elif attempts < MAX_ATTEMPTS:
            summary.retried += 1
            self.submit(strategy, index)
            bar.note_retry()
        else:
            summary.failed += 1
            bar.advance(ok=False)
        return result, status

    def _lost(self, strategy: str, index: int, result: dict[str, Any]) -> None:
        """A sample whose worker died: rerun it a few times, unless the cluster is gone."""
        self.consecutive_lost += 1
        if self.consecutive_lost > MAX_LOST_PER_CALL * (self.window + 2):
            raise CampaignError(
                f"scheduler: {self.consecutive_lost} runs in a row were lost with "
                f"their workers (last: {result['error']}); the cluster is gone? "
                f"The results so far are committed: rerun with --resume")
        key = (strategy, index)
        n = self.lost_here[key] = self.lost_here.get(key, 0) + 1
        if n < MAX_LOST_PER_CALL:
            self.summary.rerun += 1
            self.submit(strategy, index)
            self.bar.note_retry()
        else:
            self.summary.lost += 1
            self.bar.advance(ok=False)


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
    _check_samples(samples)
    return dataclasses.replace(spec, samples=samples)
