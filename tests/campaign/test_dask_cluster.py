"""A real ``dask scheduler`` and ``dask worker`` on loopback: a small campaign through them,
the death of the worker process mid-campaign, and a clean shutdown."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from _campaign_runners import CLOSED_FORM, closed_form

from cosim.campaign.engine import CampaignSpec, run_campaign
from cosim.campaign.store import ResultStore
from cosim.scenario import load_scenario

DASK = str(Path(sys.executable).with_name("dask"))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _wait_port(port: int, proc: subprocess.Popen, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"dask scheduler exited with {proc.returncode}")
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.1)
    raise TimeoutError(f"scheduler port {port} not open after {timeout} s")


@pytest.fixture
def dask_cluster(tmp_path: Path) -> Iterator[tuple[str, subprocess.Popen, subprocess.Popen]]:
    """``dask scheduler`` + ``dask worker --nworkers 1 --nthreads 1`` on 127.0.0.1."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    # As on the local cluster: the death of a worker is an error of its task, not a silent
    # re-run elsewhere, so that the campaign records it.
    env = {**os.environ, "DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "0"}
    logs = {n: open(tmp_path / f"{n}.log", "w") for n in ("scheduler", "worker")}  # noqa: SIM115
    sched = subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                              "--no-dashboard", "--no-show"], env=env, stdout=logs["scheduler"],
                             stderr=subprocess.STDOUT)
    worker = None
    try:
        _wait_port(port, sched)
        worker = subprocess.Popen([DASK, "worker", address, "--nworkers", "1", "--nthreads",
                                   "1", "--host", "127.0.0.1", "--no-dashboard",
                                   "--name", "test-worker"], env=env,
                                  stdout=logs["worker"], stderr=subprocess.STDOUT)
        yield address, sched, worker
    finally:
        for p in (worker, sched):
            if p is not None and p.poll() is None:
                p.terminate()
        for p in (worker, sched):
            if p is not None:
                try:
                    p.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    p.kill()
        for f in logs.values():
            f.close()


def test_campaign_on_an_external_scheduler_and_worker(tmp_path, dask_cluster):
    address, sched, worker = dask_cluster
    sc = load_scenario("table4")
    h_x = float(sc.sample_case("ltac", 1)[0].h_cmg_error_B[0])
    marker = tmp_path / "crashed"
    log = tmp_path / "runs"
    log.mkdir()
    spec = CampaignSpec.from_scenario(
        "table4", samples=4, strategies=["ltac", "rtac"], engine=CLOSED_FORM,
        engine_options={"crash_on": h_x, "marker": str(marker), "log": str(log)})
    with ResultStore(tmp_path / "r.db") as store:
        s = run_campaign(spec, store, scheduler=address, progress=False, connect_timeout=60)
        rows = store.samples(s.campaign.id)
    assert marker.exists()  # the worker process died once, its nanny started a new one
    # The lost runs (the crashing sample and whatever was queued with it) are reruns, not
    # failures of their samples: nothing retried, nothing charged.
    assert s.n_workers == 1 and s.failed == 0 and s.lost == 0 and s.retried == 0
    assert s.rerun >= 1
    assert sorted((r.strategy, r.index) for r in rows) == sorted(
        (st, i) for st in ("ltac", "rtac") for i in range(4))
    for r in rows:
        assert r.status == "ok"
        assert r.metrics == closed_form(sc.sample_case(r.strategy, r.index)[0]).as_dict()
        assert "test-worker" in r.worker or "127.0.0.1" in r.worker
    assert {r.attempts for r in rows} == {1}
    assert sum(r.lost for r in rows) == s.rerun
    assert any(r.lost and "KilledWorker" in r.error for r in rows if r.index == 1)

    # Clean shutdown: the client asks scheduler and worker to stop; both exit by themselves.
    from distributed import Client

    def profiler(dask_worker) -> tuple[bool, float, float]:
        pcs = dask_worker.periodic_callbacks
        return pcs["profile"].is_running(), pcs["profile"].callback_time, \
            pcs["tick"].callback_time

    with Client(address, timeout=30) as client:
        # The campaign paused the worker's profiler (every run saw it paused) and slowed its
        # tick while it ran; it gave them back when it ended.
        runs = [line for f in log.iterdir() for line in f.read_text().splitlines()
                if line.startswith("run")]
        assert runs and set(runs) == {"run quiet"}, runs
        assert set(client.run(profiler).values()) == {(True, 10.0, 20.0)}
        client.shutdown()
    assert sched.wait(timeout=30) == 0
    worker.wait(timeout=30)
    assert worker.returncode is not None
