"""Fault injection on `zpm mc` (issue 15): workers killed again and again, the driver killed,
two drivers on one store at once. In the end every sample is stored exactly once, ok, never
charged for a death it did not cause, and bit-identical to an undisturbed run."""

from __future__ import annotations

import contextlib
import os
import re
import signal
import sqlite3
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest
from _campaign_runners import CLOSED_FORM

from cosim.campaign.engine import CampaignSpec, run_campaign
from cosim.campaign.store import ResultStore

STRATEGIES = ("traditional", "ltac", "rtac")


def _cmd(db: Path, samples: int, log: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "cosim.cli", "mc", "table4", "--samples", str(samples),
            "--workers", "2", "--engine", CLOSED_FORM, "--engine-option", "sleep=0.3",
            "--engine-option", f"log={log}", "--db", str(db), "--no-progress", *extra]


def _count(db: Path) -> int:
    if not db.exists():
        return 0
    try:
        with contextlib.closing(sqlite3.connect(db, timeout=5)) as con:
            return con.execute("SELECT COUNT(*) FROM sample WHERE status = 'ok'").fetchone()[0]
    except sqlite3.OperationalError:  # not created yet
        return 0


def _wait_for(db: Path, n: int, proc: subprocess.Popen, timeout: float = 90.0) -> int:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        got = _count(db)
        if got >= n or proc.poll() is not None:
            return got
        time.sleep(0.05)
    raise AssertionError(f"fewer than {n} samples after {timeout} s")


def _busy_worker(log: Path, driver: int, killed: set[int]) -> int | None:
    """A live worker process that has run a sample (its runner logs by pid)."""
    for f in sorted(log.iterdir(), key=lambda f: f.stat().st_mtime, reverse=True):
        pid = int(f.stem)
        if pid in killed or pid == driver or "run" not in f.read_text():
            continue
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, 0)
            return pid
    return None


def _bits(db: Path) -> dict[tuple[str, int], tuple]:
    with ResultStore(db) as store:
        (c,) = store.campaigns()
        rows = store.samples(c.id)
    return {(r.strategy, r.index): (r.params, tuple(struct.pack("<d", r.metrics[m])
                                                    for m in sorted(r.metrics)))
            for r in rows}


def _reference(tmp_path: Path, samples: int) -> dict[tuple[str, int], tuple]:
    db = tmp_path / "undisturbed.db"
    with ResultStore(db) as store:
        run_campaign(CampaignSpec.from_scenario("table4", samples=samples, engine=CLOSED_FORM),
                     store, workers=1, progress=False)
    return _bits(db)


def _kill_group(proc: subprocess.Popen) -> None:
    """The driver and whatever of its cluster outlived it (its own session)."""
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGKILL)
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=30)


def _campaign_under_fire(tmp_path: Path, samples: int, worker_kills: int,
                         driver_kills: int) -> None:
    db, log = tmp_path / "r.db", tmp_path / "log"
    log.mkdir()
    total = len(STRATEGIES) * samples
    env = {**os.environ}
    killed: set[int] = set()
    first = True
    for round_ in range(driver_kills + 1):
        args = () if first else ("--resume",)
        first = False
        driver = subprocess.Popen(_cmd(db, samples, log, *args), env=env, text=True,
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                  start_new_session=True)
        try:
            _wait_for(db, _count(db) + 2, driver)
            # A second driver on the same store at the same time (started while this one
            # runs, long before it can finish) is refused, clearly.
            second = subprocess.Popen(_cmd(db, samples, log, "--resume"), env=env,
                                      text=True, stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, start_new_session=True)
            # Workers killed (kill -9) one after the other while samples run.
            for _ in range(worker_kills):
                _wait_for(db, _count(db) + 2, driver)
                pid = _busy_worker(log, driver.pid, killed)
                if pid is not None and driver.poll() is None:
                    os.kill(pid, signal.SIGKILL)
                    killed.add(pid)
            try:
                _, err2 = second.communicate(timeout=120)
            finally:
                _kill_group(second)
            if second.returncode == 0 and driver.poll() is not None:
                # Only on a machine so loaded that the first finished before the second
                # started: then the second must have found nothing left to run.
                assert re.search(r"(?m)^0 to run", err2), err2
            else:
                assert second.returncode == 2, err2
                assert "lease:" in err2 and "another 'zpm mc'" in err2
                assert str(driver.pid) in err2
            if round_ < driver_kills:
                _wait_for(db, _count(db) + 2, driver)
                if driver.poll() is None:
                    os.kill(driver.pid, signal.SIGKILL)  # the driver dies, lease and all
            else:
                _, err = driver.communicate(timeout=180)
                if driver.returncode != 0:  # a last worker kill can leave a sample lost
                    assert "--resume" in err, err
        finally:
            _kill_group(driver)
    assert killed, "no worker was killed: the test did not inject its fault"
    done = subprocess.run(_cmd(db, samples, log, "--resume"), env=env, capture_output=True,
                          text=True, timeout=180)
    assert done.returncode == 0, done.stderr
    with contextlib.closing(sqlite3.connect(db)) as con:
        rows = con.execute("SELECT strategy, sample_index, status, attempts, lost FROM sample"
                           ).fetchall()
        leases = con.execute("SELECT COUNT(*) FROM lease").fetchone()[0]
    assert len(rows) == total == len({(s, i) for s, i, *_ in rows})  # each exactly once
    assert {(st, a) for _, _, st, a, _ in rows} == {("ok", 1)}  # nobody charged for a death
    assert sum(n for *_, n in rows) >= 1  # the deaths were seen and rerun
    assert leases == 0
    assert _bits(db) == _reference(tmp_path, samples)


def test_workers_and_driver_killed_two_drivers_at_once_nothing_lost_nothing_twice(tmp_path):
    _campaign_under_fire(tmp_path, samples=8, worker_kills=2, driver_kills=1)


@pytest.mark.slow
def test_campaign_under_sustained_fire(tmp_path):
    _campaign_under_fire(tmp_path, samples=30, worker_kills=5, driver_kills=3)
