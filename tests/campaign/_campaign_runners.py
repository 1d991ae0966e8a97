"""Cheap runners for the campaign tests (imported by the dask workers as ``module:Class``).

The metrics are closed forms of the drawn errors, so a sample costs microseconds (plus an
optional sleep), results are deterministic, and a chosen sample can fail or kill its worker.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path
from typing import ClassVar

import numpy as np
from distributed import WorkerPlugin

from zpm_models.case import Case
from zpm_models.metrics import TerminalMetrics

MODULE = "_campaign_runners"

#: The closed-form test runner, as an engine import path (what workers import).
CLOSED_FORM = f"{MODULE}:ClosedFormRunner"

_FACTOR = {"traditional": 1.0, "ltac": 0.1, "rtac": 0.01}


def burn(seconds: float) -> None:
    """Spend ``seconds`` of this thread's CPU."""
    end = time.thread_time() + seconds
    while time.thread_time() < end:
        pass


def worker_is_quiet() -> bool:
    """Whether this process is a dask worker whose statistical profiler is off or paused."""
    try:
        from distributed import get_worker

        pc = get_worker().periodic_callbacks.get("profile")
    except (ImportError, ValueError):
        return False
    from cosim.campaign.engine import PAUSED_MS

    return pc is None or not pc.is_running() or pc.callback_time >= PAUSED_MS


def closed_form(case: Case) -> TerminalMetrics:
    """Terminal 'errors' as fixed functions of the drawn initial errors."""
    f = _FACTOR[case.strategy.value]
    att = math.degrees(4.0 * math.atan(float(np.linalg.norm(case.attitude_error_BO))))
    scale = float(np.trace(case.J_true) / np.trace(case.mission.inertia_B))
    return TerminalMetrics(
        attitude_error_deg=f * att * scale,
        omega_error=f * float(np.linalg.norm(case.omega_error_B)),
        h_cmg_error=f * float(np.linalg.norm(case.h_cmg_error_B)) * math.pi,
        H_error=f * float(np.sum(np.abs(case.h_cmg_error_B))) / 3.0)


class ClosedFormRunner:
    """Closed-form metrics; counts its setups and runs (per process) for the reuse test."""

    engine: ClassVar[str] = "closed-form"
    setups: ClassVar[int] = 0

    def __init__(self, sleep: float = 0.0, fail_on: float | None = None,
                 crash_on: float | None = None, marker: str | None = None,
                 log: str | None = None, prepared: str | None = None,
                 crashes: int = 1, busy: float = 0.0, setup_busy: float = 0.0) -> None:
        self.sleep = sleep
        self.busy, self.setup_busy = busy, setup_busy  # [s] CPU burnt per run / at setup
        self.fail_on = fail_on  # h_cmg_error_B[0] of the sample that always fails
        self.crash_on = crash_on  # ... of the sample that kills its worker once
        self.marker = marker  # file that records the crashes, one line each
        self.crashes = crashes  # ... and the sample kills its worker this many times
        self.log = log  # folder: one line per setup/run/close, per process
        self.nominal_version = ""
        self.runs = 0

    @classmethod
    def prepare(cls, prepared: str | None = None, **options: object) -> None:
        """Main-process hook: records the pid of the process that called it."""
        if prepared:
            Path(prepared).write_text(str(os.getpid()))

    def _log(self, what: str) -> None:
        if self.log:
            with open(Path(self.log) / f"{os.getpid()}.log", "a") as f:
                f.write(what + "\n")

    def setup(self) -> None:
        burn(self.setup_busy)
        type(self).setups += 1
        self.nominal_version = os.environ.get("ZPM_TEST_NOMINAL_VERSION", "closed-form-v1")
        self._log("setup")

    def run(self, case: Case) -> TerminalMetrics:
        self.runs += 1
        self._log("run quiet" if worker_is_quiet() else "run")
        if self.sleep:
            time.sleep(self.sleep)
        burn(self.busy)
        hx = float(case.h_cmg_error_B[0])
        if self.fail_on is not None and hx == self.fail_on:
            raise RuntimeError("deterministic failure of this sample (test)")
        if self.crash_on is not None and hx == self.crash_on:
            marker = Path(self.marker or "")
            done = marker.read_text().splitlines() if marker.is_file() else []
            if len(done) < self.crashes:
                with open(marker, "a") as f:
                    f.write(f"{os.getpid()}\n")
                os._exit(17)  # the worker process dies mid-task
        return closed_form(case)

    def close(self) -> None:
        self._log("close")


class HeartbeatAfterTheScheduler(WorkerPlugin):
    """A worker plugin whose teardown, in the
    worker's close, makes the scheduler unreachable and lasts ``seconds``: what a worker
    sees when its close is slow (a loaded machine) and the scheduler goes first. A worker
    whose heartbeat still runs then logs ``Failed to communicate with scheduler during
    heartbeat`` with a traceback; one whose heartbeat was stopped logs nothing."""

    name = "zpm-test-heartbeat-after-the-scheduler"

    def __init__(self, seconds: float = 1.5) -> None:
        self.seconds = seconds

    async def teardown(self, worker: object) -> None:
        import asyncio

        worker.scheduler = worker.rpc("tcp://127.0.0.1:9")  # type: ignore[attr-defined]
        pc = worker.periodic_callbacks["heartbeat"]  # type: ignore[attr-defined]
        pc.callback_time = 100  # [ms] from its next call on
        await asyncio.sleep(self.seconds)
