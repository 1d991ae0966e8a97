"""The dask engine on a local cluster: every sample committed once, determinism, resume after
an interruption, retry-once of failures, the death of a worker mid-campaign, runner reuse."""

from __future__ import annotations

import math
import os
import signal
import socket
import sqlite3
import struct
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest
from _campaign_runners import CLOSED_FORM, closed_form

from cosim.campaign.engine import LOCAL_CLUSTER, CampaignError, CampaignSpec, run_campaign
from cosim.campaign.runner import RunnerError
from cosim.campaign.store import LeaseError, ResultStore, StoreError
from cosim.cli import main
from cosim.scenario import load_scenario

N = 6


def _spec(samples: int = N, **options) -> CampaignSpec:
    return CampaignSpec.from_scenario("table5", samples=samples, engine=CLOSED_FORM,
                                      engine_options=options)


def _bits(store: ResultStore) -> list[tuple]:
    c = store.campaigns()[0]
    return [(r.strategy, r.index, r.params, tuple(struct.pack("<d", r.metrics[m]) for m in
                                                   sorted(r.metrics)))
            for r in store.samples(c.id)]


def _h_x(index: int) -> float:
    case, _ = load_scenario("table5").sample_case("rtac", index)
    return float(case.h_cmg_error_B[0])


def test_campaign_commits_every_sample_once_with_the_runner_result(tmp_path):
    log = tmp_path / "log"
    log.mkdir()
    prepared = tmp_path / "prepared"
    with ResultStore(tmp_path / "a.db") as store:
        s = run_campaign(_spec(log=str(log), prepared=str(prepared)), store, workers=2,
                         progress=False)
    assert prepared.read_text() == str(os.getpid())  # prepare() ran once, here
    with ResultStore(tmp_path / "a.db") as store:
        assert (s.submitted, s.ok, s.failed, s.retried, s.n_workers) == (3 * N, 3 * N, 0, 0, 2)
        rows = store.samples(s.campaign.id)
    assert Counter((r.strategy, r.index) for r in rows) == {
        (st, i): 1 for st in ("traditional", "ltac", "rtac") for i in range(N)}
    sc = load_scenario("table5")
    for r in rows:
        case, params = sc.sample_case(r.strategy, r.index)
        assert r.metrics == closed_form(case).as_dict()  # exactly, through pickling and SQL
        assert r.params == params and r.status == "ok" and r.attempts == 1
        assert r.wall_time >= 0 and "pid" in r.worker and r.nominal_version == "closed-form-v1"
    # Each worker process set its runner up once and reused it for all its samples.
    events = [f.read_text().split() for f in log.iterdir()]
    assert sum(e.count("run") for e in events) == 3 * N
    assert all(e.count("setup") == 1 for e in events), events
    assert all(e[-1] == "close" for e in events), events  # plugin teardown closed them
    # ... and ran every sample with the worker's statistical profiler paused.
    assert sum(e.count("quiet") for e in events) == 3 * N, events


def test_each_sample_carries_its_cpu_and_the_workers_setup_apart(tmp_path):
    """A runner whose setup burns 0.3 s of CPU and each run 0.05 s: the setup is charged to
    ``setup_cpu_time`` of one sample per worker, never to the maneuvers' ``cpu_time``; the
    store keeps both, and the summary and the store's breakdown agree.

    The upper bounds hold under any load: what a worker's own threads add to a sample
    (dask's event loop, heartbeats: more on a loaded machine, where a sample lasts longer)
    is taken from the samples that made no setup, in the same run, so a sample that made
    its worker's runner must stay within that plus half a setup (with the setup it would
    be a whole one above)."""
    from cosim.campaign.timing import (
        Breakdown,
        CampaignCost,
        breakdown_from_store,
        reference_maneuver_cpu,
    )

    busy, setup_busy = 0.05, 0.3
    with ResultStore(tmp_path / "cpu.db") as store:
        s = run_campaign(_spec(samples=3, busy=busy, setup_busy=setup_busy), store,
                         workers=2, progress=False)
        rows = store.samples(s.campaign.id)
        from_store = CampaignCost.from_store(store, s.campaign)
    assert s.ok == 9 and all(r.status == "ok" for r in rows)
    assert all(r.cpu_time >= busy for r in rows), [r.cpu_time for r in rows]
    setups = sorted(r.setup_cpu_time for r in rows)
    assert setups[:-s.n_workers] == [0.0] * (9 - s.n_workers)  # one setup per worker
    assert all(x >= setup_busy for x in setups[-s.n_workers:]), setups
    plain = sorted(r.cpu_time for r in rows if r.setup_cpu_time == 0.0)
    beside = plain[len(plain) // 2] - busy  # the median sample's CPU beside its run
    for r in rows:  # no sample's cpu_time holds a setup
        assert r.cpu_time < busy + beside + setup_busy / 2, \
            ([x.cpu_time for x in rows], [x.setup_cpu_time for x in rows])
    assert s.sample_cpu_time == pytest.approx(sum(r.cpu_time for r in rows), rel=1e-12)
    assert s.setup_cpu_time == pytest.approx(sum(setups), rel=1e-12)
    assert s.maneuver_cpu == pytest.approx(s.sample_cpu_time / 9, rel=1e-12)
    assert s.sample_thread_cpu_time >= s.setup_cpu_time + 9 * busy  # the thread's: setups in
    assert s.driver_cpu_time > 0
    ours = CampaignCost.from_summary("table5", s)
    assert (from_store.maneuvers, from_store.cpu) == (ours.maneuvers, pytest.approx(ours.cpu))
    assert from_store.setup_cpu == pytest.approx(ours.setup_cpu)
    b = Breakdown([ours, from_store], single_cpu=busy)
    assert b.ratio(ours) == pytest.approx(ours.cpu_per_maneuver / busy)
    text = b.format()
    assert text.splitlines()[-2].split()[:1] == ["total"] and "18" in text.splitlines()[-2]
    again = breakdown_from_store(tmp_path / "cpu.db", ["table4", "table5"], {"table5": 7.0})
    assert [(r.label, r.maneuvers, r.wall) for r in again.rows] == [("table5", 9, 7.0)]
    assert again.rows[0].cpu == pytest.approx(ours.cpu) and again.ratio(again.rows[0]) is None
    # The single run through the same runner: its run's CPU, as a worker times a sample's,
    # its setup apart (with it, it would be setup_busy above).
    ref = reference_maneuver_cpu(CLOSED_FORM, {"busy": busy, "setup_busy": setup_busy})
    assert busy <= ref < busy + setup_busy / 2


def test_the_local_cluster_closes_without_a_heartbeat_error(tmp_path, capfd):
    """``zpm reproduce`` ended with a worker's ``Failed to communicate with scheduler during
    heartbeat`` traceback: a worker heartbeats until late in its close. The workers' output
    reaches this process's stderr; a worker whose close is slow and whose scheduler is gone
    (``HeartbeatAfterTheScheduler``) must log nothing, as the local cluster stops the
    workers' heartbeats before it closes (in ``shared_cluster()`` too)."""
    from _campaign_runners import HeartbeatAfterTheScheduler

    from cosim.campaign import engine

    with engine.shared_cluster(), ResultStore(tmp_path / "hb.db") as store:
        s = run_campaign(_spec(samples=1), store, workers=2, progress=False)
        engine._SHARED["client"].register_plugin(HeartbeatAfterTheScheduler())
    err = capfd.readouterr().err
    assert s.ok == 3
    assert "heartbeat" not in err and "Traceback" not in err, err[-3000:]


def test_a_nanny_that_gave_up_is_replaced_and_the_campaign_goes_on(tmp_path, monkeypatch):
    """On a loaded machine a nanny whose worker died may fail to start a new one and stay
    closed: the one-worker campaign of the test below then had no worker for
    ``no_worker_timeout`` and stopped. Here the nanny is closed by hand after the first
    result; the engine replaces it (a new nanny, a new worker) and every sample ends ok.
    Without the replacement the campaign stops after ``no_worker_timeout``."""
    from cosim.campaign import engine

    monkeypatch.setattr(engine, "_WATCH_PERIOD", 0.5)  # the look for workers, not 5 s
    closed = []

    def close_the_nanny(result, status):
        if not closed:
            cluster = engine._SHARED["client"].cluster
            (nanny,) = cluster.workers.values()
            cluster.sync(nanny.close)
            closed.append(nanny)

    with engine.shared_cluster(), ResultStore(tmp_path / "n.db") as store:
        s = run_campaign(_spec(samples=2), store, workers=1, progress=False,
                         on_result=close_the_nanny, no_worker_timeout=20.0)
        now = dict(engine._SHARED["client"].cluster.workers)
        rows = store.samples(s.campaign.id)
    assert closed and s.ok == 6 and {r.status for r in rows} == {"ok"}, (s, rows)
    (name, nanny), = now.items()  # one worker, under the replacement's name
    assert name == "0+" and nanny is not closed[0]


def test_same_seed_gives_bit_identical_results_and_another_seed_does_not(tmp_path):
    bits = []
    for name, workers in (("a", 2), ("b", 1)):
        with ResultStore(tmp_path / f"{name}.db") as store:
            spec = CampaignSpec.from_scenario("table3", samples=4, engine=CLOSED_FORM)
            run_campaign(spec, store, workers=workers, progress=False)
            bits.append(_bits(store))
    assert bits[0] == bits[1]
    other = CampaignSpec.from_scenario("table3", samples=4, seed=12345, engine=CLOSED_FORM)
    assert [other.params("rtac", i) for i in range(4)] != [b[2] for b in bits[0][-4:]]


def test_interrupted_campaign_resumes_without_duplicate_or_missing_sample(tmp_path):
    spec = _spec(samples=8)
    seen = []

    def stop_after_five(result, status):
        seen.append((result["strategy"], result["index"]))
        if len(seen) == 5:
            raise KeyboardInterrupt

    with ResultStore(tmp_path / "r.db") as store:
        with pytest.raises(KeyboardInterrupt):
            run_campaign(spec, store, workers=2, progress=False, on_result=stop_after_five)
        before = {(r.strategy, r.index): r.finished for r in store.samples(1)}
        assert len(before) == 5
        with pytest.raises(Exception, match="--resume"):
            run_campaign(spec, store, workers=1, progress=False)
        s = run_campaign(spec, store, resume=True, workers=2, progress=False)
        assert s.submitted == 3 * 8 - 5 and s.ok == s.submitted
        rows = store.samples(1)
    assert sorted((r.strategy, r.index) for r in rows) == sorted(
        (st, i) for st in ("traditional", "ltac", "rtac") for i in range(8))
    assert all(r.attempts == 1 for r in rows)
    assert all(r.finished == before[(r.strategy, r.index)] for r in rows
               if (r.strategy, r.index) in before)  # not run again
    with ResultStore(tmp_path / "r.db") as store:  # nothing left: a no-op
        assert run_campaign(spec, store, resume=True, progress=False).submitted == 0


def test_resume_with_another_nominal_is_refused_and_stores_nothing(tmp_path, monkeypatch):
    """A campaign never mixes nominal trajectories: resuming after the nominal changed stops
    at the first result, which is not stored, and names the versions and the remedy."""
    spec = _spec(samples=4)
    seen = []

    def stop_after_three(result, status):
        seen.append(result)
        if len(seen) == 3:
            raise KeyboardInterrupt

    with ResultStore(tmp_path / "r.db") as store:
        with pytest.raises(KeyboardInterrupt):
            run_campaign(spec, store, workers=1, progress=False, on_result=stop_after_three)
        assert store.nominal_versions(1) == {"closed-form-v1"}
        monkeypatch.setenv("ZPM_TEST_NOMINAL_VERSION", "closed-form-v2")
        with pytest.raises(CampaignError, match=r"nominal_version: .*closed-form-v1.*"
                                                r"closed-form-v2.*--db"):
            run_campaign(spec, store, resume=True, workers=1, progress=False)
        assert len(store.samples(1)) == 3
        assert store.nominal_versions(1) == {"closed-form-v1"}
        monkeypatch.setenv("ZPM_TEST_NOMINAL_VERSION", "closed-form-v1")
        s = run_campaign(spec, store, resume=True, workers=1, progress=False)
        assert s.ok == 3 * 4 - 3 and len(store.samples(1)) == 12


def test_deterministic_failure_is_recorded_retried_once_and_the_campaign_completes(tmp_path):
    spec = _spec(fail_on=_h_x(3))
    with ResultStore(tmp_path / "r.db") as store:
        s = run_campaign(spec, store, workers=2, progress=False)
        assert (s.ok, s.failed, s.retried) == (3 * (N - 1), 3, 3)
        failed = store.samples(s.campaign.id, status="failed")
        assert [(r.index, r.attempts) for r in failed] == [(3, 2)] * 3
        assert all("deterministic failure of this sample" in r.error for r in failed)
        assert all(r.params["index"] == 3 for r in failed)
        # Failed twice: a resume does not run it again.
        assert run_campaign(spec, store, resume=True, progress=False).submitted == 0


def test_worker_killed_mid_campaign_is_a_rerun_not_a_failure_of_the_sample(tmp_path):
    marker = tmp_path / "crashed"
    spec = _spec(crash_on=_h_x(2), marker=str(marker), sleep=0.05)
    with ResultStore(tmp_path / "r.db") as store:
        s = run_campaign(CampaignSpec.from_scenario(
            "table5", samples=N, strategies=["rtac"], engine=CLOSED_FORM,
            engine_options=spec.engine_options), store, workers=2, progress=False)
        rows = store.samples(s.campaign.id)
    assert marker.exists()  # a worker process really died (os._exit in the runner)
    assert [r.index for r in rows] == list(range(N)) and s.failed == 0 and s.lost == 0
    assert all(r.status == "ok" for r in rows)
    # No sample is charged for the death: not the crashing one, not those queued with it.
    assert {r.attempts for r in rows} == {1} and s.retried == 0
    by_index = {r.index: r for r in rows}
    assert by_index[2].lost == 1
    assert "worker lost" in by_index[2].error and "KilledWorker" in by_index[2].error
    assert sum(r.lost for r in rows) == s.rerun >= 1


def test_a_run_that_kills_every_worker_is_left_lost_and_resume_reruns_it(tmp_path):
    """Bounded: after MAX_LOST_PER_CALL deaths the sample stays 'lost' (not 'failed'); the
    summary counts it and --resume runs it again (here it then succeeds)."""
    from cosim.campaign.engine import MAX_LOST_PER_CALL

    marker = tmp_path / "crashes"
    spec = CampaignSpec.from_scenario(
        "table5", samples=3, strategies=["rtac"], engine=CLOSED_FORM,
        engine_options={"crash_on": _h_x(1), "marker": str(marker),
                        "crashes": MAX_LOST_PER_CALL})
    with ResultStore(tmp_path / "r.db") as store:
        s = run_campaign(spec, store, workers=1, progress=False)
        assert len(marker.read_text().split()) == MAX_LOST_PER_CALL  # three real deaths
        assert (s.ok, s.failed, s.lost, s.rerun) == (2, 0, 1, MAX_LOST_PER_CALL - 1)
        (row,) = store.samples(s.campaign.id, status="lost")
        assert (row.index, row.attempts, row.lost) == (1, 0, MAX_LOST_PER_CALL)
        s2 = run_campaign(spec, store, resume=True, workers=1, progress=False)
        assert (s2.submitted, s2.lost_before, s2.ok, s2.lost) == (1, 1, 1, 0)
        assert {r.status for r in store.samples(s.campaign.id)} == {"ok"}


def test_a_store_from_before_the_fix_reruns_its_killed_samples_on_resume(tmp_path):
    """Schema 1 charged a worker death as an attempt: two deaths left a sample 'failed'
    for good (issue 15, item 1). The migration turns them into 'lost', and resume reruns."""
    db = tmp_path / "v1.db"
    spec = _spec(samples=2)
    with ResultStore(db) as store:
        run_campaign(spec, store, workers=1, progress=False)
    con = sqlite3.connect(db)
    con.executescript("""
        ALTER TABLE sample RENAME TO s2; DROP TABLE lease;
        CREATE TABLE sample AS SELECT id, campaign_id, strategy, sample_index, params,
            attitude_error_deg, omega_error, h_cmg_error, H_error, wall_time, worker, status,
            error, attempts, engine, code_version, nominal_version, finished FROM s2;
        DROP TABLE s2;
        UPDATE sample SET status = 'failed', attempts = 2, attitude_error_deg = NULL,
            error = 'worker lost: KilledWorker: boom' WHERE sample_index = 1;
        UPDATE meta SET value = '1' WHERE key = 'schema_version';""")
    con.close()
    with ResultStore(db) as store:
        assert {(r.index, r.status, r.attempts, r.lost) for r in store.samples(1)
                if r.strategy == "rtac"} == {(0, "ok", 1, 0), (1, "lost", 0, 2)}
        s = run_campaign(spec, store, resume=True, workers=1, progress=False)
        assert (s.submitted, s.lost_before, s.ok) == (3, 3, 3)
        assert {r.status for r in store.samples(1)} == {"ok"}


def test_engine_options_are_checked_before_anything_is_submitted(tmp_path):
    for opts, match in (({"step_size": 0}, "step_size"), ({"step_size": math.nan}, "finite"),
                        ({"step_size": "nan"}, "step_size"), ({"stepsize": 1.0}, "unknown"),
                        ({"step_size": math.inf}, "finite")):
        with pytest.raises(CampaignError, match=f"engine_option: .*{match}"):
            CampaignSpec.from_scenario("table3", samples=1, engine_options=opts)
    with pytest.raises(CampaignError, match=r"engine_option: .*rtol"):
        CampaignSpec.from_scenario("table3", samples=1, engine="truth",
                                   engine_options={"rtol": 2.0})
    with pytest.raises(CampaignError, match=r"engine_option: .*method.*DOP853"):
        CampaignSpec.from_scenario("table3", samples=1, engine="truth",
                                   engine_options={"method": "warp"})
    with pytest.raises(CampaignError, match="unknown"):
        _spec(sleeep=1)


def test_samples_are_bounded_and_the_todo_list_is_streamed(tmp_path):
    from cosim.scenario import MAX_SAMPLES

    with pytest.raises(CampaignError, match=f"samples: .*{MAX_SAMPLES}"):
        CampaignSpec.from_scenario("table3", samples=100_000_000_000)
    spec = CampaignSpec.from_scenario("table3", samples=MAX_SAMPLES, engine=CLOSED_FORM)
    with ResultStore(tmp_path / "r.db") as store:
        c = store.open_campaign(
            scenario=spec.scenario, scenario_source=spec.scenario_source,
            scenario_text=spec.scenario_text, title=spec.title, seed=spec.seed,
            samples=spec.samples, engine=spec.engine, engine_options={},
            strategies=spec.strategies, code_version="t", resume=False)
        assert store.count_todo(c.id, spec.strategies, spec.samples) == (3 * MAX_SAMPLES, 0)
        todo = store.iter_todo(c.id, spec.strategies, spec.samples)
        assert next(todo) == ("traditional", 0)  # a generator, not a list of 3e6 items
        assert not isinstance(todo, list)


def test_resume_of_a_campaign_the_store_lacks_is_refused(tmp_path):
    with ResultStore(tmp_path / "r.db") as store:
        run_campaign(_spec(samples=1), store, workers=1, progress=False)
        with pytest.raises(StoreError, match=r"resume: .*no campaign.*seed 7.*without --resume"):
            run_campaign(CampaignSpec.from_scenario("table5", samples=1, seed=7,
                                                    engine=CLOSED_FORM), store,
                         resume=True, workers=1, progress=False)
        assert len(store.campaigns()) == 1


def test_a_failed_scheduler_connection_leaves_nothing_that_blocks_the_rerun(tmp_path):
    spec = _spec(samples=1)
    with ResultStore(tmp_path / "r.db") as store:
        for timeout in (1.0, math.nan):
            with pytest.raises(CampaignError, match=r"scheduler|connect_timeout"):
                run_campaign(spec, store, scheduler="tcp://127.0.0.1:9",
                             connect_timeout=timeout, progress=False)
            assert store.campaigns() == [] and store.lease(1) is None
        s = run_campaign(spec, store, workers=1, progress=False)  # no --resume needed
        assert s.ok == 3


def test_a_second_runner_of_the_same_campaign_is_refused(tmp_path):
    """Two drivers on one store: the second is refused while the first holds the lease;
    the lease of a dead driver (same host) is taken over at once."""
    db = tmp_path / "r.db"
    spec = _spec(samples=2)
    refused = []

    def second_driver(result, status):
        if not refused:
            with ResultStore(db) as other, pytest.raises(
                    LeaseError, match=rf"lease: .*another 'zpm mc' \(pid {os.getpid()}"):
                run_campaign(spec, other, resume=True, workers=1, progress=False)
            refused.append(True)

    with ResultStore(db) as store:
        run_campaign(spec, store, workers=1, progress=False, on_result=second_driver)
        assert refused and store.lease(1) is None  # released at the end
        assert len(store.samples(1)) == 6
        dead = subprocess.Popen([sys.executable, "-c", "pass"])
        dead.wait()
        store._conn.execute("INSERT INTO lease VALUES (1, 'x', ?, ?, 0, ?)",
                            (socket.gethostname(), dead.pid, time.time()))
        assert run_campaign(spec, store, resume=True, progress=False).submitted == 0


def test_bad_input_names_the_field(tmp_path):
    with pytest.raises(CampaignError, match="samples"):
        CampaignSpec.from_scenario("table3", samples=0)
    with pytest.raises(CampaignError, match="seed"):
        CampaignSpec.from_scenario("table3", seed=-1)
    with pytest.raises(CampaignError, match="dispersion"):
        CampaignSpec.from_scenario("4.1")
    with pytest.raises(ValueError, match="scenario"):
        CampaignSpec.from_scenario("no-such-table")
    with pytest.raises(RunnerError, match="engine"):
        CampaignSpec.from_scenario("table3", engine="warp-drive")
    with pytest.raises(RunnerError, match="cannot import"):
        CampaignSpec.from_scenario("table3", engine="no_such_module:Runner")
    spec = CampaignSpec.from_scenario("table3", samples=1, engine=CLOSED_FORM)
    with ResultStore(tmp_path / "r.db") as store:
        with pytest.raises(CampaignError, match="scheduler: cannot connect"):
            run_campaign(spec, store, scheduler="tcp://127.0.0.1:9", connect_timeout=1.0,
                         progress=False)
        with pytest.raises(CampaignError, match="workers"):
            run_campaign(spec, store, scheduler="tcp://127.0.0.1:9", workers=2,
                         progress=False)
        with pytest.raises(CampaignError, match="workers"):
            run_campaign(spec, store, workers=0, progress=False)


def test_cli_bad_input_exits_2_with_the_field(capsys, tmp_path):
    db = str(tmp_path / "r.db")
    assert main(["mc", "table3", "--samples", "0", "--db", db]) == 2
    assert "samples" in capsys.readouterr().err
    assert main(["mc", "table9", "--db", db]) == 2
    assert "scenario" in capsys.readouterr().err
    assert main(["mc", "table3", "--samples", "1", "--scheduler", "tcp://127.0.0.1:9",
                 "--engine", CLOSED_FORM, "--connect-timeout", "1", "--db", db,
                 "--no-progress"]) == 2
    assert "scheduler" in capsys.readouterr().err
    assert main(["report", "--db", str(tmp_path / "none.db")]) == 2
    assert "db" in capsys.readouterr().err


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_cli_interrupted_by_a_signal_then_resumed(tmp_path, sig):
    """`zpm mc` in its own process, SIGINT or SIGTERM after a few commits, then `--resume`."""
    db = tmp_path / "r.db"
    cmd = [sys.executable, "-m", "cosim.cli", "mc", "table4", "--samples", "6", "--workers",
           "2", "--engine", CLOSED_FORM, "--engine-option", "sleep=0.25", "--db", str(db),
           "--no-progress"]
    env = {**os.environ}
    # A shell without job control starts background jobs with SIGINT ignored, and Python
    # keeps an ignored SIGINT: give the command the default, as a terminal would.
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=_default_sigint)
    try:
        deadline = time.monotonic() + 60
        n = 0
        while time.monotonic() < deadline and proc.poll() is None:
            if db.exists():
                with sqlite3.connect(db) as con:
                    try:
                        n = con.execute("SELECT COUNT(*) FROM sample").fetchone()[0]
                    except sqlite3.OperationalError:
                        n = 0
                if n >= 4:
                    break
            time.sleep(0.05)
        assert n >= 4, proc.communicate(timeout=30)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "--resume" in err
    with sqlite3.connect(db) as con:
        n_before = con.execute("SELECT COUNT(*) FROM sample").fetchone()[0]
    assert 4 <= n_before < 18
    done = subprocess.run([*cmd, "--resume"], env=env, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert "Table 4" in done.stdout and "(0.5808e4)" not in done.stdout
    with sqlite3.connect(db) as con:
        rows = con.execute("SELECT strategy, sample_index, attempts, status FROM sample"
                           ).fetchall()
    assert sorted((s, i) for s, i, _, _ in rows) == sorted(
        (s, i) for s in ("traditional", "ltac", "rtac") for i in range(6))
    assert {(a, st) for _, _, a, st in rows} == {(1, "ok")}


def test_closed_form_runner_module_is_where_the_workers_find_it():
    assert Path(sys.modules["_campaign_runners"].__file__).parent == Path(__file__).parent


def test_two_local_clusters_at_once_start_without_a_port_warning(recwarn):
    """Two campaigns at once (two zpm mc, a benchmark beside a campaign): neither cluster asks
    for a fixed port, so neither warns that one is in use (distributed's UserWarning when
    dashboard port 8787 was taken) and their dashboards differ."""
    from cosim.campaign.engine import _local_client

    with _local_client(1) as a, _local_client(1) as b:
        links = [c.dashboard_link for c in (a, b)]
        schedulers = [c.scheduler.address for c in (a, b)]
        workers = [len(c.scheduler_info()["workers"]) for c in (a, b)]
    in_use = [str(w.message) for w in recwarn if "in use" in str(w.message)]
    assert in_use == []
    assert workers == [1, 1]
    assert len(set(links)) == 2 and len(set(schedulers)) == 2
    assert not any(":8787/" in link for link in links), links


def test_a_campaign_whose_cluster_loses_every_worker_stops_instead_of_waiting(tmp_path):
    """A cluster left with no worker (here scaled to zero after the first result; under load
    a local nanny that fails to restart its worker) stops the campaign with an error after
    ``no_worker_timeout``, keeps what it committed, and ``--resume`` runs the rest."""
    import threading

    from distributed import LocalCluster

    spec = _spec(samples=4, sleep=0.5)
    db = tmp_path / "r.db"
    outcome: list[BaseException | None] = []
    with LocalCluster(n_workers=1, **LOCAL_CLUSTER) as cluster:

        def scale_to_zero(result, status):
            if status == "ok":
                cluster.scale(0)

        def drive() -> None:  # SQLite wants the store in the thread that uses it
            try:
                with ResultStore(db) as store:
                    run_campaign(spec, store, scheduler=cluster.scheduler_address,
                                 progress=False, on_result=scale_to_zero,
                                 no_worker_timeout=2.0)
                outcome.append(None)
            except BaseException as exc:  # handed to the test thread
                outcome.append(exc)

        t = threading.Thread(target=drive, daemon=True)
        t.start()
        t.join(timeout=120)
        assert not t.is_alive(), "the campaign waited for ever on a cluster without workers"
    (exc,) = outcome
    assert isinstance(exc, CampaignError) and "no worker in the cluster for 2 s" in str(exc)
    with ResultStore(db) as store:
        done = {(r.strategy, r.index) for r in store.samples(1) if r.status == "ok"}
        assert 1 <= len(done) < 12 and store.lease(1) is None
    with ResultStore(tmp_path / "r.db") as store:
        s = run_campaign(spec, store, resume=True, workers=1, progress=False)
        assert s.submitted == 12 - len(done) and s.ok == s.submitted
        assert {r.status for r in store.samples(1)} == {"ok"}


def test_a_scenario_without_dispersion_is_refused_naming_the_shipped_campaigns():
    with pytest.raises(CampaignError, match=r"4\.1.*no \[dispersion\].*shipped Monte-Carlo "
                                            r"scenarios are .*flyback_mc.*table5.*three_cmg"):
        CampaignSpec.from_scenario("4.1")


def test_campaigns_inside_shared_cluster_run_on_one_cluster_and_set_their_runners_up_again(
        tmp_path):
    """``shared_cluster()`` (for ``zpm reproduce``'s three tables): the second campaign runs
    on the first's worker processes without a start-up of its own, each campaign sets its
    runners up and closes them again, both are complete and exact, and the cluster stops at
    the exit; another worker count inside is refused."""
    from cosim.campaign.engine import shared_cluster

    log = tmp_path / "log"
    log.mkdir()
    summaries, pids = [], []
    with shared_cluster():
        for k, scenario in enumerate(("table3", "table4")):
            spec = CampaignSpec.from_scenario(scenario, samples=3, engine=CLOSED_FORM,
                                              engine_options={"log": str(log)})
            with ResultStore(tmp_path / f"{k}.db") as store:
                s = run_campaign(spec, store, workers=2, progress=False)
                rows = store.samples(s.campaign.id)
            summaries.append(s)
            pids.append({r.worker.split()[-1] for r in rows})
            sc = load_scenario(scenario)
            assert [r.metrics for r in rows] == [
                closed_form(sc.sample_case(r.strategy, r.index)[0]).as_dict() for r in rows]
        with ResultStore(tmp_path / "x.db") as store, \
                pytest.raises(CampaignError, match=r"workers: the shared cluster has 2"):
            run_campaign(_spec(samples=1), store, workers=1, progress=False)
    assert [s.ok for s in summaries] == [9, 9]
    assert pids[1] <= pids[0]  # the same worker processes
    assert summaries[1].startup_time < summaries[0].startup_time
    events = {f.stem: f.read_text().split() for f in log.iterdir()}
    assert set(events) <= pids[0] and all(
        e.count("setup") == e.count("close") == 2 for e in events.values()), events
    with ResultStore(tmp_path / "after.db") as store:  # outside: a cluster of its own again
        s = run_campaign(_spec(samples=1), store, workers=1, progress=False)
    assert s.ok == 3 and s.n_workers == 1
