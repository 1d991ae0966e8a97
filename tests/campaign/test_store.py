"""Results store: WAL mode, one committed row per sample, no duplicates, all-or-nothing."""

from __future__ import annotations

import math
import sqlite3
import struct

import numpy as np
import pytest

from cosim.campaign.store import MAX_ATTEMPTS, ResultStore, StoreError

TEXT = 'name = "x"\ntitle = "t"\n[dispersion]\nsamples = 5\n'


def _open(store: ResultStore, resume: bool = False, text: str = TEXT, samples: int = 5,
          lease_token: str | None = None):
    return store.open_campaign(
        scenario="x", scenario_source="x.toml", scenario_text=text, title="t", seed=1,
        samples=samples, engine="fake", engine_options={}, strategies=["rtac", "ltac"],
        code_version="test", resume=resume, lease_token=lease_token)


def _ok(index: int, strategy: str = "rtac", value: float = 1.0) -> dict:
    return {"strategy": strategy, "index": index, "status": "ok", "params": {"index": index},
            "metrics": {"attitude_error_deg": value, "omega_error": value / 3,
                        "h_cmg_error": value * 7, "H_error": -value},
            "wall_time": 0.5, "worker": "w", "engine": "fake", "nominal_version": "n"}


def _failed(index: int, strategy: str = "rtac", error: str = "boom") -> dict:
    return {"strategy": strategy, "index": index, "status": "failed", "params": None,
            "metrics": None, "error": error, "wall_time": 0.1, "worker": "w",
            "engine": "fake", "nominal_version": "n"}


def test_wal_mode_and_each_result_is_visible_to_another_connection_at_once(tmp_path):
    path = tmp_path / "r.db"
    with ResultStore(path) as store:
        assert store.journal_mode() == "wal"
        c = _open(store)
        store.record(c.id, _ok(0), "v")
        other = sqlite3.connect(path)  # a reader that did not take part: the row is committed
        assert other.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        assert other.execute("SELECT COUNT(*) FROM sample").fetchone()[0] == 1
        store.record(c.id, _ok(1), "v")
        assert other.execute("SELECT COUNT(*) FROM sample").fetchone()[0] == 2
        other.close()


def test_floats_are_stored_exactly(tmp_path):
    rng = np.random.default_rng(0)
    values = [float(v) for v in rng.normal(size=20) * 10.0 ** rng.integers(-300, 300, 20)]
    values += [5e-324, 1.0 + 2**-52, math.pi]
    with ResultStore(tmp_path / "r.db") as store:
        c = _open(store, samples=len(values))
        for i, v in enumerate(values):
            store.record(c.id, _ok(i, value=v), "v")
        rows = store.samples(c.id)
    got = [r.metrics["attitude_error_deg"] for r in rows]
    assert [struct.pack("<d", v) for v in got] == [struct.pack("<d", v) for v in values]


def test_unique_key_an_ok_row_is_never_duplicated_nor_overwritten(tmp_path):
    with ResultStore(tmp_path / "r.db") as store:
        c = _open(store)
        assert store.record(c.id, _ok(0, value=1.0), "v") == ("ok", 1)
        assert store.record(c.id, _ok(0, value=2.0), "v") == ("ok", 1)  # ignored
        assert store.record(c.id, _failed(0), "v") == ("ok", 1)  # ignored
        rows = store.samples(c.id)
        assert len(rows) == 1 and rows[0].metrics["attitude_error_deg"] == 1.0
        with pytest.raises(sqlite3.IntegrityError):  # the key itself, not only our upsert
            store._conn.execute(
                "INSERT INTO sample (campaign_id, strategy, sample_index, status, attempts, "
                "engine, code_version, nominal_version, finished) "
                "VALUES (?, 'rtac', 0, 'failed', 1, 'e', 'c', 'n', 0)", (c.id,))


def test_failure_then_retry_keeps_the_error_and_counts_attempts(tmp_path):
    with ResultStore(tmp_path / "r.db") as store:
        c = _open(store)
        assert store.record(c.id, _failed(2, error="worker lost: KilledWorker"), "v") == (
            "failed", 1)
        assert store.record(c.id, _ok(2), "v") == ("ok", 2)
        (row,) = store.samples(c.id)
        assert row.status == "ok" and row.attempts == 2
        assert "KilledWorker" in row.error
        assert row.params == {"index": 2}  # a lost result has no params; the retry's kept


def test_todo_is_everything_not_ok_minus_the_twice_failed(tmp_path):
    with ResultStore(tmp_path / "r.db") as store:
        c = _open(store)
        store.record(c.id, _ok(0), "v")
        store.record(c.id, _failed(1), "v")  # one failure: still to do (its retry)
        store.record(c.id, _failed(2), "v")
        store.record(c.id, _failed(2), "v")  # failed twice: given up
        assert MAX_ATTEMPTS == 2
        todo = store.todo(c.id, ["rtac", "ltac"], 5)
        assert todo == [("rtac", 1), ("rtac", 3), ("rtac", 4)] + [("ltac", i) for i in range(5)]


def test_a_failing_transaction_leaves_nothing_half_written(tmp_path):
    with ResultStore(tmp_path / "r.db") as store:
        c = _open(store)
        with pytest.raises(StoreError, match="metrics"):
            store.record(c.id, {**_ok(0), "metrics": {"attitude_error_deg": 1.0}}, "v")
        with pytest.raises(StoreError, match="metrics"):
            store.record(c.id, _ok(0, value=math.nan), "v")
        with pytest.raises(RuntimeError), store.transaction() as conn:
            conn.execute("UPDATE campaign SET samples = 99")
            conn.execute("INSERT INTO sample (campaign_id, strategy, sample_index, status, "
                         "attempts, engine, code_version, nominal_version, finished) "
                         "VALUES (?, 'rtac', 4, 'failed', 1, 'e', 'c', 'n', 0)", (c.id,))
            raise RuntimeError("crash in the middle")
        assert store.samples(c.id) == []
        assert store.campaigns()[0].samples == 5


def test_existing_campaign_needs_resume_and_the_same_scenario_text(tmp_path):
    with ResultStore(tmp_path / "r.db") as store:
        c = _open(store)
        store.record(c.id, _ok(0), "v")
        with pytest.raises(StoreError, match="--resume"):
            _open(store)
        again = _open(store, resume=True, samples=8)
        assert again.id == c.id and again.samples == 8
        with pytest.raises(StoreError, match="changed"):
            _open(store, resume=True, text=TEXT + "# edited\n")


def test_not_a_store_is_a_clear_error(tmp_path):
    bad = tmp_path / "junk.db"
    bad.write_bytes(b"this is not sqlite" * 100)
    with pytest.raises(StoreError, match="db:"):
        ResultStore(bad)
    with pytest.raises(StoreError, match="db: folder"):
        ResultStore(tmp_path / "missing" / "r.db")


def test_another_applications_sqlite_file_is_refused_untouched(tmp_path):
    """Issue 15 item 3: no table added, no switch to WAL, not a byte changed."""
    path = tmp_path / "app.db"
    con = sqlite3.connect(path)
    con.execute("CREATE TABLE users (id INTEGER PRIMARY KEY, name TEXT)")
    con.execute("INSERT INTO users (name) VALUES ('ada')")
    con.commit()
    con.close()
    before = path.read_bytes()
    with pytest.raises(StoreError, match=r"db: .*tables \['users'\]\), not a campaign store"):
        ResultStore(path)
    assert path.read_bytes() == before
    assert not (tmp_path / "app.db-wal").exists()
    con = sqlite3.connect(path)
    assert con.execute("PRAGMA journal_mode").fetchone()[0] == "delete"
    assert [r[0] for r in con.execute("SELECT name FROM sqlite_master")] == ["users"]
    con.close()


def test_a_store_whose_tables_have_other_columns_is_a_clear_error(tmp_path):
    path = tmp_path / "r.db"
    with ResultStore(path) as store:
        _open(store)
    con = sqlite3.connect(path)
    con.execute("ALTER TABLE sample ADD COLUMN extra TEXT")
    con.commit()
    con.close()
    with pytest.raises(StoreError, match=r"db: .*table 'sample' has columns .*'extra'"):
        ResultStore(path)


def test_lost_runs_are_not_charged_and_stay_to_do(tmp_path):
    with ResultStore(tmp_path / "r.db") as store:
        c = _open(store)
        lost = {**_failed(1, error="worker lost: KilledWorker"), "status": "lost"}
        assert store.record(c.id, lost, "v") == ("lost", 0)
        assert store.record(c.id, lost, "v") == ("lost", 0)
        assert store.record(c.id, lost, "v") == ("lost", 0)
        assert store.record(c.id, _failed(1), "v") == ("failed", 1)
        assert ("rtac", 1) in store.todo(c.id, ["rtac"], 5)  # one own failure: retried
        assert store.record(c.id, _failed(1), "v") == ("failed", 2)
        assert ("rtac", 1) not in store.todo(c.id, ["rtac"], 5)  # given up
        (row,) = store.samples(c.id)
        assert (row.attempts, row.lost) == (2, 3)
        assert store.count_todo(c.id, ["rtac", "ltac"], 5) == (9, 0)


def test_the_lease_is_kept_alive_and_a_stale_one_is_taken_over(tmp_path):
    """A held lease is renewed by its thread (so it never goes stale while held); one whose
    heartbeat is older than the time to live is free even if its pid looks alive."""
    import time

    from cosim.campaign.store import LeaseError

    with ResultStore(tmp_path / "r.db", lease_ttl=0.6) as store:
        c = _open(store, lease_token="a")
        with store.held_lease(c.id, "a") as lost:
            beat0 = store.lease(c.id).heartbeat
            time.sleep(1.0)  # longer than the ttl: only the renewals keep it live
            assert store.lease(c.id).heartbeat > beat0 and not lost.is_set()
            with pytest.raises(LeaseError, match="another 'zpm mc'"):
                store.acquire_lease(c.id, "b")
            with pytest.raises(LeaseError, match="no longer holds"):
                store.record(c.id, _ok(0), "v", lease_token="b")
            store.record(c.id, _ok(0), "v", lease_token="a")
        assert store.lease(c.id) is None  # released
        store.acquire_lease(c.id, "a")
        store._conn.execute("UPDATE lease SET heartbeat = heartbeat - 1.0")  # our pid, stale
        store.acquire_lease(c.id, "b")
        assert store.lease(c.id).token == "b"


def test_cpu_times_are_stored_exactly_and_a_schema_2_file_gains_them_empty(tmp_path):
    """Schema 3 keeps each sample's CPU times; a schema-2 store (without the columns) is
    migrated in place, its rows keep NULL, and new results carry theirs; a setup's CPU adds
    up over a sample's attempts."""
    path = tmp_path / "r.db"
    with ResultStore(path) as store:
        c = _open(store)
        store.record(c.id, _ok(0), "v")
    con = sqlite3.connect(path)  # back to schema 2: the sample table without the columns
    con.executescript("""
        ALTER TABLE sample DROP COLUMN cpu_time; ALTER TABLE sample DROP COLUMN setup_cpu_time;
        UPDATE meta SET value = '2' WHERE key = 'schema_version';""")
    con.close()
    cpu = 1.0 / 3.0
    with ResultStore(path) as store:
        assert [(r.cpu_time, r.setup_cpu_time) for r in store.samples(c.id)] == [(None, None)]
        store.record(c.id, {**_failed(1), "cpu_time": 0.5, "setup_cpu_time": 0.25}, "v")
        store.record(c.id, {**_ok(1), "cpu_time": cpu, "setup_cpu_time": 0.125}, "v")
        row = next(r for r in store.samples(c.id) if r.index == 1)
        assert (row.cpu_time, row.setup_cpu_time) == (cpu, 0.375)  # exactly
        for bad in (-1.0, math.nan, math.inf, "1"):
            with pytest.raises(StoreError, match=r"cpu_time: must be a finite number"):
                store.record(c.id, {**_ok(2), "cpu_time": bad}, "v")
    con = sqlite3.connect(path)
    assert con.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone() == \
        ("3",)
    con.close()
