"""The embedded results store of Monte-Carlo campaigns: one SQLite file in WAL mode.

Tables
------
``campaign``
    One row per campaign: scenario name, the SHA-256 of the scenario file's text, seed,
    number of samples requested, engine and its options, strategies, code version. A
    campaign is identified by ``(scenario, seed, engine, engine_options)``; running it again
    with ``--resume`` continues it.
``sample``
    One row per ``(campaign, strategy, sample index)`` (a UNIQUE key): the drawn parameters
    (JSON), the four terminal metrics (REAL: IEEE doubles, stored exactly), wall time,
    worker, status ``ok``/``failed``/``lost``, the error text of the last failure, the
    attempt count (runs that ended on a worker: ok or the sample's own error) and the lost
    count (runs lost with their worker or connection, not charged to the sample), engine,
    code and nominal version, finish time.
``lease``
    At most one row per campaign: the driver that runs it (host, pid, heartbeat). A second
    driver is refused while the lease is live; a lease whose process is gone (same host)
    or whose heartbeat is older than the lease's time to live is taken over.

Every finished sample is committed in its own transaction as soon as it arrives, so an
interruption loses at most the samples that were still running. An ``ok`` row is never
overwritten: a second result for the same key is ignored (no duplicates). A file that is not
a campaign store (another application's SQLite file, other tables or columns) is refused
before anything is written to it.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import socket
import sqlite3
import threading
import time
import uuid
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from zpm_models.metrics import TERMINAL_METRIC_NAMES

__all__ = ["LEASE_TTL", "MAX_ATTEMPTS", "CampaignInfo", "Lease", "LeaseError", "ResultStore",
           "SampleRow", "StoreError", "scenario_hash"]

#: A sample whose run ends with its own error is tried at most this often (the first run and
#: one retry). Runs lost with their worker are not counted.
MAX_ATTEMPTS = 2

#: [s] a driver's lease is taken over when its heartbeat is older than this (the driver
#: renews it every LEASE_TTL / 6 s); on the same host a dead pid frees it at once.
LEASE_TTL = 60.0

#: Version 2 added ``lost``, the status ``lost`` and the ``lease`` table; version 3 the CPU
#: times ``cpu_time`` and ``setup_cpu_time`` (NULL in rows from before). Older files are
#: migrated in place when opened.
SCHEMA_VERSION = 3

#: The columns each version added to ``sample`` (at its end) and the tables it added.
_ADDED = {2: (["lost"], ["lease"]), 3: (["cpu_time", "setup_cpu_time"], [])}

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (
    key TEXT PRIMARY KEY,
    value TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS campaign (
    id INTEGER PRIMARY KEY,
    scenario TEXT NOT NULL,
    scenario_source TEXT NOT NULL,
    scenario_hash TEXT NOT NULL,
    scenario_text TEXT NOT NULL,
    title TEXT NOT NULL,
    seed INTEGER NOT NULL,
    samples INTEGER NOT NULL CHECK (samples >= 1),
    engine TEXT NOT NULL,
    engine_options TEXT NOT NULL,
    strategies TEXT NOT NULL,
    code_version TEXT NOT NULL,
    created REAL NOT NULL,
    updated REAL NOT NULL,
    UNIQUE (scenario, seed, engine, engine_options)
);
CREATE TABLE IF NOT EXISTS sample (
    id INTEGER PRIMARY KEY,
    campaign_id INTEGER NOT NULL REFERENCES campaign(id) ON DELETE CASCADE,
    strategy TEXT NOT NULL,
    sample_index INTEGER NOT NULL CHECK (sample_index >= 0),
    params TEXT,
    attitude_error_deg REAL,
    omega_error REAL,
    h_cmg_error REAL,
    H_error REAL,
    wall_time REAL,
    worker TEXT,
    status TEXT NOT NULL CHECK (status IN ('ok', 'failed', 'lost')),
    error TEXT,
    attempts INTEGER NOT NULL CHECK (attempts >= 0),
    lost INTEGER NOT NULL DEFAULT 0 CHECK (lost >= 0),
    engine TEXT NOT NULL,
    code_version TEXT NOT NULL,
    nominal_version TEXT NOT NULL,
    finished REAL NOT NULL,
    cpu_time REAL,
    setup_cpu_time REAL,
    UNIQUE (campaign_id, strategy, sample_index),
    CHECK (attempts + lost >= 1),
    CHECK (status != 'ok' OR (attitude_error_deg IS NOT NULL AND omega_error IS NOT NULL
           AND h_cmg_error IS NOT NULL AND H_error IS NOT NULL))
);
CREATE TABLE IF NOT EXISTS lease (
    campaign_id INTEGER PRIMARY KEY REFERENCES campaign(id) ON DELETE CASCADE,
    token TEXT NOT NULL,
    host TEXT NOT NULL,
    pid INTEGER NOT NULL,
    acquired REAL NOT NULL,
    heartbeat REAL NOT NULL
);
"""

#: The tables of a campaign store (and of nothing else).
_TABLES = ("meta", "campaign", "sample", "lease")


def _expected_columns() -> dict[str, list[str]]:
    """Columns of each table, read from :data:`_SCHEMA` itself (one source)."""
    con = sqlite3.connect(":memory:")
    try:
        con.executescript(_SCHEMA)
        return {t: [r[1] for r in con.execute(f"PRAGMA table_info({t})")] for t in _TABLES}
    finally:
        con.close()


def _columns(version: int) -> dict[str, list[str]]:
    """Columns of each table of a store of schema ``version``."""
    cols = _expected_columns()
    for v in range(version + 1, SCHEMA_VERSION + 1):
        added_cols, added_tables = _ADDED[v]
        for t in added_tables:
            del cols[t]
        cols["sample"] = [c for c in cols["sample"] if c not in added_cols]
    return cols



class StoreError(ValueError):
    """The results file is not a campaign store, or a request contradicts what it holds."""


class LeaseError(StoreError):
    """Another driver runs the campaign (its lease is live)."""


@dataclass(frozen=True)
class Lease:
    """The driver that holds a campaign."""

    campaign_id: int
    token: str
    host: str
    pid: int
    acquired: float
    heartbeat: float

    def describe(self) -> str:
        return (f"pid {self.pid} on {self.host}, since "
                f"{time.strftime('%Y-%m-%d %H:%M:%S', time.localtime(self.acquired))}, "
                f"heartbeat {max(0.0, time.time() - self.heartbeat):.0f} s ago")


def _pid_alive(pid: int) -> bool:
    """Whether a process of this host runs ``pid`` (a zombie counts as dead)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return True
    return stat.rpartition(")")[2].split()[0] != "Z"


def _renew(conn: sqlite3.Connection, campaign_id: int, token: str) -> bool:
    """Refresh the heartbeat of ``token``'s lease; ``False`` if the lease is not its own."""
    cur = conn.execute("UPDATE lease SET heartbeat = ? WHERE campaign_id = ? AND token = ?",
                       (time.time(), campaign_id, token))
    return cur.rowcount == 1


def _inspect(path: Path) -> int | None:
    """The schema version of an existing campaign store, ``None`` for a new (empty) file.

    Opened read-only: a file that is not a campaign store is refused untouched.
    """
    if not path.exists() or path.stat().st_size == 0:
        return None
    try:
        con = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True, timeout=30.0)
    except sqlite3.Error as exc:
        raise StoreError(f"db: cannot open {path}: {exc}") from None
    try:
        tables = sorted(r[0] for r in con.execute(
            "SELECT name FROM sqlite_master WHERE type = 'table' "
            "AND name NOT LIKE 'sqlite_%'"))
        if not tables:
            return None
        if "meta" not in tables:
            raise StoreError(f"db: {path} is an SQLite file of something else (tables "
                             f"{tables}), not a campaign store; nothing was changed, give "
                             f"--db a new file")
        row = con.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
        if row is None or not str(row[0]).isdigit():
            raise StoreError(f"db: {path} has a 'meta' table without a schema_version: not a "
                             f"campaign store; nothing was changed")
        version = int(row[0])
        if not 1 <= version <= SCHEMA_VERSION:
            raise StoreError(f"db: {path}: schema version {version}, this code reads "
                             f"versions 1 to {SCHEMA_VERSION}")
        expected = _columns(version)
        for table, cols in expected.items():
            have = [r[1] for r in con.execute(f"PRAGMA table_info({table})")]
            if have != cols:
                raise StoreError(f"db: {path}: table {table!r} has columns {have}, a campaign "
                                 f"store (schema {version}) has {cols}; nothing was changed")
        return version
    except sqlite3.DatabaseError as exc:
        raise StoreError(f"db: {path} is not a campaign results file: {exc}") from None
    finally:
        con.close()


#: v1 -> v2: a failed row whose last error was the loss of its worker becomes ``lost`` (its
#: attempts, which v1 charged, become losses: it is rerun on ``--resume``).
_MIGRATE_V1 = """
ALTER TABLE sample RENAME TO sample_v1;
{create_sample};
INSERT INTO sample (id, campaign_id, strategy, sample_index, params, attitude_error_deg,
    omega_error, h_cmg_error, H_error, wall_time, worker, status, error, attempts, lost,
    engine, code_version, nominal_version, finished)
SELECT id, campaign_id, strategy, sample_index, params, attitude_error_deg, omega_error,
    h_cmg_error, H_error, wall_time, worker,
    CASE WHEN status = 'failed' AND error LIKE 'worker lost:%' THEN 'lost' ELSE status END,
    error,
    CASE WHEN status = 'failed' AND error LIKE 'worker lost:%' THEN 0 ELSE attempts END,
    CASE WHEN status = 'failed' AND error LIKE 'worker lost:%' THEN attempts ELSE 0 END,
    engine, code_version, nominal_version, finished FROM sample_v1;
DROP TABLE sample_v1
"""

#: v2 -> v3: the CPU times, unknown (NULL) for the rows of before.
_MIGRATE_V2 = """
ALTER TABLE sample ADD COLUMN cpu_time REAL;
ALTER TABLE sample ADD COLUMN setup_cpu_time REAL
"""


def scenario_hash(text: str) -> str:
    """SHA-256 (hex) of a scenario file's text: identifies the dispersion and the paper data."""
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass(frozen=True)
class CampaignInfo:
    """A row of the ``campaign`` table."""

    id: int
    scenario: str
    scenario_source: str
    scenario_hash: str
    scenario_text: str
    title: str
    seed: int
    samples: int
    engine: str
    engine_options: dict[str, Any]
    strategies: tuple[str, ...]
    code_version: str
    created: float
    updated: float


@dataclass(frozen=True)
class SampleRow:
    """A row of the ``sample`` table."""

    campaign_id: int
    strategy: str
    index: int
    params: dict[str, Any] | None
    metrics: dict[str, float] | None
    wall_time: float | None
    worker: str | None
    status: str
    error: str | None
    attempts: int
    lost: int
    engine: str
    code_version: str
    nominal_version: str
    finished: float
    cpu_time: float | None = None  # [s] see cosim.campaign.runner.CPU_TIMES (NULL before v3)
    setup_cpu_time: float | None = None


def _seconds(result: Mapping[str, Any], key: str) -> float | None:
    """A result's CPU time ``key``: ``None`` if absent, else a finite number >= 0."""
    v = result.get(key)
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, int | float) or not (math.isfinite(v)
                                                                     and v >= 0):
        raise StoreError(f"{key}: must be a finite number of seconds >= 0, got {v!r}")
    return float(v)


def _options_json(options: Mapping[str, Any] | None) -> str:
    return json.dumps(dict(options or {}), sort_keys=True)


class ResultStore:
    """A campaign results file (SQLite, WAL journal, foreign keys on).

    Parameters
    ----------
    path:
        The database file; created with its schema if it does not exist.
    timeout:
        Seconds to wait for a lock held by another connection.
    """

    def __init__(self, path: str | Path, timeout: float = 30.0,
                 lease_ttl: float = LEASE_TTL) -> None:
        self.path = Path(path)
        if not (isinstance(lease_ttl, int | float) and math.isfinite(lease_ttl)
                and lease_ttl > 0):
            raise StoreError(f"lease_ttl: must be a positive number of seconds, got "
                             f"{lease_ttl!r}")
        self.lease_ttl = float(lease_ttl)
        self._timeout = timeout
        if self.path.exists() and self.path.is_dir():
            raise StoreError(f"db: {self.path} is a directory, expected a results file")
        if not self.path.parent.is_dir():
            raise StoreError(f"db: folder {self.path.parent} does not exist")
        if self.path.exists() and not os.access(self.path, os.R_OK | os.W_OK):
            raise StoreError(f"db: {self.path} is not readable and writable")
        version = _inspect(self.path)  # refuses a foreign file before anything is written
        try:
            self._conn = sqlite3.connect(self.path, timeout=timeout, isolation_level=None)
            self._conn.execute("PRAGMA foreign_keys = ON")
            mode = self._conn.execute("PRAGMA journal_mode = WAL").fetchone()[0]
            if str(mode).lower() != "wal":
                raise StoreError(f"db: {self.path}: cannot switch to WAL mode (got {mode!r})")
            self._conn.execute("PRAGMA synchronous = NORMAL")
            with self.transaction() as c:
                # Re-read under the write lock: another process may have migrated it since.
                if version is not None and version < SCHEMA_VERSION:
                    self._migrate(c)
                for stmt in _SCHEMA.split(";"):
                    if stmt.strip():
                        c.execute(stmt)
                row = c.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
                if row is None:
                    c.execute("INSERT INTO meta VALUES ('schema_version', ?)",
                              (str(SCHEMA_VERSION),))
                elif int(row[0]) != SCHEMA_VERSION:
                    raise StoreError(f"db: {self.path}: schema version {row[0]}, this code "
                                     f"reads version {SCHEMA_VERSION}")
        except sqlite3.DatabaseError as exc:
            raise StoreError(f"db: {self.path} is not a campaign results file: {exc}") from None
        except sqlite3.Error as exc:  # e.g. a read-only folder
            raise StoreError(f"db: cannot write {self.path}: {exc}") from None

    @staticmethod
    def _migrate(c: sqlite3.Connection) -> None:
        """Bring the file to :data:`SCHEMA_VERSION` (inside the caller's transaction)."""
        version = int(c.execute("SELECT value FROM meta WHERE key = 'schema_version'"
                                ).fetchone()[0])
        if version == SCHEMA_VERSION:
            return
        if version == 1:  # recreates ``sample`` as it is now: every later column with it
            create = next(s for s in _SCHEMA.split(";") if "TABLE IF NOT EXISTS sample" in s)
            script = _MIGRATE_V1.format(create_sample=create.strip())
        else:
            script = _MIGRATE_V2
        for stmt in script.split(";"):
            if stmt.strip():
                c.execute(stmt)
        c.execute("UPDATE meta SET value = ? WHERE key = 'schema_version'",
                  (str(SCHEMA_VERSION),))

    # ------------------------------------------------------------------ plumbing
    @contextmanager
    def transaction(self) -> Iterator[sqlite3.Connection]:
        """``BEGIN IMMEDIATE`` ... ``COMMIT``; rolled back on any exception (all or nothing)."""
        self._conn.execute("BEGIN IMMEDIATE")
        try:
            yield self._conn
        except BaseException:
            self._conn.execute("ROLLBACK")
            raise
        self._conn.execute("COMMIT")

    def journal_mode(self) -> str:
        """The journal mode in force (``wal``)."""
        return str(self._conn.execute("PRAGMA journal_mode").fetchone()[0])

    def close(self) -> None:
        """Close the connection (the WAL is checkpointed by SQLite)."""
        self._conn.close()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ campaigns
    def open_campaign(self, *, scenario: str, scenario_source: str, scenario_text: str,
                      title: str, seed: int, samples: int, engine: str,
                      engine_options: Mapping[str, Any] | None, strategies: Sequence[str],
                      code_version: str, resume: bool, lease_token: str | None = None
                      ) -> CampaignInfo:
        """Create the campaign, or (``resume``) continue the existing one.

        With ``lease_token`` the campaign's lease is taken in the same transaction (see
        :meth:`acquire_lease`): nothing changes if another driver holds it.

        Raises
        ------
        StoreError
            The campaign exists and ``resume`` is false; ``resume`` and it does not exist;
            or it exists with another scenario text (the file changed since it started).
        LeaseError
            Another live driver holds the campaign.
        """
        if samples < 1:
            raise StoreError(f"samples: must be >= 1, got {samples}")
        digest = scenario_hash(scenario_text)
        opts = _options_json(engine_options)
        now = time.time()
        with self.transaction() as c:
            row = c.execute("SELECT id, scenario_hash, samples, strategies FROM campaign "
                            "WHERE scenario = ? AND seed = ? AND engine = ? "
                            "AND engine_options = ?", (scenario, seed, engine, opts)).fetchone()
            if row is None:
                if resume:
                    raise StoreError(
                        f"resume: {self.path} holds no campaign {scenario!r} (seed {seed}, "
                        f"engine {engine!r}, options {opts}); run without --resume to start "
                        f"it{self._others(c, scenario)}")
                cur = c.execute(
                    "INSERT INTO campaign (scenario, scenario_source, scenario_hash, "
                    "scenario_text, title, seed, samples, engine, engine_options, strategies, "
                    "code_version, created, updated) VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?)",
                    (scenario, scenario_source, digest, scenario_text, title, seed, samples,
                     engine, opts, json.dumps(list(strategies)), code_version, now, now))
                if lease_token is not None:
                    self._take_lease(c, int(cur.lastrowid or 0), lease_token)
            else:
                cid, old_hash, old_samples, old_strats = row
                if lease_token is not None:  # first: a running campaign is refused as such
                    self._take_lease(c, cid, lease_token)
                n = c.execute("SELECT COUNT(*) FROM sample WHERE campaign_id = ?",
                              (cid,)).fetchone()[0]
                if n == 0 and not resume:
                    # A campaign without a result (its start failed, e.g. no cluster) is
                    # started afresh: it must not block the rerun.
                    c.execute("UPDATE campaign SET scenario_source = ?, scenario_hash = ?, "
                              "scenario_text = ?, title = ?, samples = ?, strategies = ?, "
                              "code_version = ?, updated = ? WHERE id = ?",
                              (scenario_source, digest, scenario_text, title, samples,
                               json.dumps(list(strategies)), code_version, now, cid))
                else:
                    if not resume:
                        raise StoreError(
                            f"resume: campaign {scenario!r} (seed {seed}, engine {engine!r}) "
                            f"already exists in {self.path} with {n} results; pass --resume "
                            f"to continue it, or --db another file")
                    if old_hash != digest:
                        raise StoreError(
                            f"scenario: the file of {scenario!r} changed since the campaign "
                            f"started (hash {old_hash[:12]}..., now {digest[:12]}...); use "
                            f"another --db to start a new campaign")
                    strats = list(json.loads(old_strats))
                    strats += [s for s in strategies if s not in strats]
                    c.execute("UPDATE campaign SET samples = ?, strategies = ?, updated = ?, "
                              "code_version = ? WHERE id = ?",
                              (max(samples, int(old_samples)), json.dumps(strats), now,
                               code_version, cid))
        info = self.find_campaign(scenario, seed, engine, engine_options)
        assert info is not None
        return info

    def drop_if_empty(self, campaign_id: int) -> bool:
        """Delete a campaign that has no sample row (a start that failed); whether it did."""
        with self.transaction() as c:
            n = c.execute("SELECT COUNT(*) FROM sample WHERE campaign_id = ?",
                          (campaign_id,)).fetchone()[0]
            if n:
                return False
            c.execute("DELETE FROM campaign WHERE id = ?", (campaign_id,))
            return True

    @staticmethod
    def _others(c: sqlite3.Connection, scenario: str) -> str:
        rows = c.execute("SELECT seed, engine, engine_options FROM campaign WHERE scenario = ?",
                         (scenario,)).fetchall()
        if not rows:
            return ""
        return "; it holds " + ", ".join(f"(seed {s}, engine {e!r}, options {o})"
                                         for s, e, o in rows)

    # ------------------------------------------------------------------ the lease
    def lease(self, campaign_id: int) -> Lease | None:
        """The campaign's lease row (live or stale), or ``None``."""
        row = self._conn.execute("SELECT * FROM lease WHERE campaign_id = ?",
                                 (campaign_id,)).fetchone()
        return None if row is None else Lease(*row)

    def lease_is_live(self, lease: Lease) -> bool:
        """Heartbeat younger than ``lease_ttl`` and, on this host, its process alive."""
        if time.time() - lease.heartbeat > self.lease_ttl:
            return False
        return lease.host != socket.gethostname() or _pid_alive(lease.pid)

    def _take_lease(self, c: sqlite3.Connection, campaign_id: int, token: str) -> None:
        row = c.execute("SELECT * FROM lease WHERE campaign_id = ?", (campaign_id,)).fetchone()
        if row is not None:
            held = Lease(*row)
            if held.token != token and self.lease_is_live(held):
                raise LeaseError(
                    f"lease: campaign {campaign_id} in {self.path} is being run by another "
                    f"'zpm mc' ({held.describe()}); one campaign has one runner at a time: "
                    f"wait for it to finish or stop it (a killed runner's lease is freed "
                    f"at once on its host, elsewhere after {self.lease_ttl:g} s)")
        now = time.time()
        c.execute("INSERT OR REPLACE INTO lease VALUES (?, ?, ?, ?, ?, ?)",
                  (campaign_id, token, socket.gethostname(), os.getpid(), now, now))

    def acquire_lease(self, campaign_id: int, token: str) -> None:
        """Take the campaign's lease for the driver ``token``; :class:`LeaseError` if live."""
        with self.transaction() as c:
            self._take_lease(c, campaign_id, token)

    def renew_lease(self, campaign_id: int, token: str) -> bool:
        """Refresh the heartbeat; ``False`` if the lease is no longer ours."""
        return _renew(self._conn, campaign_id, token)

    def release_lease(self, campaign_id: int, token: str) -> None:
        """Give the lease up (no-op if it is not ours)."""
        with self.transaction() as c:
            c.execute("DELETE FROM lease WHERE campaign_id = ? AND token = ?",
                      (campaign_id, token))

    @contextmanager
    def held_lease(self, campaign_id: int, token: str) -> Iterator[threading.Event]:
        """Keep the (acquired) lease alive from a thread; released at exit.

        Yields an event that is set if the lease was lost (taken over after a stall).
        """
        lost, stop = threading.Event(), threading.Event()

        def beat() -> None:  # with a connection of this thread
            conn = sqlite3.connect(self.path, timeout=self._timeout, isolation_level=None)
            try:
                while not stop.wait(self.lease_ttl / 6.0):
                    try:
                        if not _renew(conn, campaign_id, token):
                            lost.set()
                            return
                    except sqlite3.Error:  # busy for long: try again at the next beat
                        continue
            finally:
                conn.close()

        thread = threading.Thread(target=beat, name="zpm-campaign-lease", daemon=True)
        thread.start()
        try:
            yield lost
        finally:
            stop.set()
            thread.join()
            with contextlib.suppress(sqlite3.Error):
                self.release_lease(campaign_id, token)

    @staticmethod
    def new_token() -> str:
        """A driver's lease token."""
        return uuid.uuid4().hex

    def find_campaign(self, scenario: str, seed: int, engine: str,
                      engine_options: Mapping[str, Any] | None = None) -> CampaignInfo | None:
        """The campaign with this identity, or ``None``."""
        row = self._conn.execute(
            "SELECT * FROM campaign WHERE scenario = ? AND seed = ? AND engine = ? "
            "AND engine_options = ?",
            (scenario, seed, engine, _options_json(engine_options))).fetchone()
        return None if row is None else self._campaign(row)

    def campaigns(self) -> list[CampaignInfo]:
        """Every campaign in the file, oldest first."""
        rows = self._conn.execute("SELECT * FROM campaign ORDER BY id").fetchall()
        return [self._campaign(r) for r in rows]

    @staticmethod
    def _campaign(row: Sequence[Any]) -> CampaignInfo:
        return CampaignInfo(
            id=row[0], scenario=row[1], scenario_source=row[2], scenario_hash=row[3],
            scenario_text=row[4], title=row[5], seed=row[6], samples=row[7], engine=row[8],
            engine_options=json.loads(row[9]), strategies=tuple(json.loads(row[10])),
            code_version=row[11], created=row[12], updated=row[13])

    # ------------------------------------------------------------------ samples
    def record(self, campaign_id: int, result: Mapping[str, Any], code_version: str,
               lease_token: str | None = None) -> tuple[str, int]:
        """Commit one finished attempt of a sample, at once, in one transaction.

        Parameters
        ----------
        campaign_id:
            The campaign.
        result:
            ``strategy``, ``index``, ``status`` (``ok``; ``failed``: the sample's own error;
            ``lost``: the run was lost with its worker or connection), ``params``,
            ``metrics`` (dict or None), ``error``, ``wall_time``, ``worker``, ``engine``,
            ``nominal_version``, and optionally ``cpu_time`` and ``setup_cpu_time``
            (:data:`cosim.campaign.runner.CPU_TIMES`; a sample's setups add up over its
            attempts, its ``cpu_time`` is that of the attempt kept).
        code_version:
            Version of the code that produced it.
        lease_token:
            When given, the commit happens only while this driver holds the campaign's
            lease (:class:`LeaseError` otherwise): a driver that lost its lease stores
            nothing more.

        Returns
        -------
        tuple of (str, int)
            The sample's status and attempt count after the commit. An ``ok`` row is never
            changed, so a duplicate result is ignored; ``ok`` and ``failed`` add one to the
            attempts, ``lost`` to the losses only, and the error text of a failure is kept
            even if a later attempt succeeds.
        """
        status = result["status"]
        if status not in ("ok", "failed", "lost"):
            raise StoreError(f"status: must be 'ok', 'failed' or 'lost', got {status!r}")
        metrics = result.get("metrics") or {}
        values = [metrics.get(m) for m in TERMINAL_METRIC_NAMES]
        if status == "ok" and any(v is None or not math.isfinite(float(v)) for v in values):
            raise StoreError(f"metrics: an ok result needs four finite metrics, got {metrics}")
        values = [None if v is None else float(v) for v in values]
        params = result.get("params")
        charged = 0 if status == "lost" else 1
        cpu = [_seconds(result, k) for k in ("cpu_time", "setup_cpu_time")]
        row = (campaign_id, str(result["strategy"]), int(result["index"]),
               None if params is None else json.dumps(params), *values,
               result.get("wall_time"), result.get("worker"), status, result.get("error"),
               charged, 1 - charged, str(result.get("engine", "")), code_version,
               str(result.get("nominal_version", "")), time.time(), *cpu)
        with self.transaction() as c:
            if lease_token is not None:
                held = c.execute("SELECT token FROM lease WHERE campaign_id = ?",
                                 (campaign_id,)).fetchone()
                if held is None or held[0] != lease_token:
                    raise LeaseError(f"lease: this runner no longer holds campaign "
                                     f"{campaign_id} in {self.path} (taken over after a "
                                     f"stall of more than {self.lease_ttl:g} s); stopped")
            c.execute(
                "INSERT INTO sample (campaign_id, strategy, sample_index, params, "
                "attitude_error_deg, omega_error, h_cmg_error, H_error, wall_time, worker, "
                "status, error, attempts, lost, engine, code_version, nominal_version, "
                "finished, cpu_time, setup_cpu_time) "
                "VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?) "
                "ON CONFLICT (campaign_id, strategy, sample_index) DO UPDATE SET "
                "params = coalesce(excluded.params, params), "
                "attitude_error_deg = excluded.attitude_error_deg, "
                "omega_error = excluded.omega_error, h_cmg_error = excluded.h_cmg_error, "
                "H_error = excluded.H_error, wall_time = excluded.wall_time, "
                "worker = excluded.worker, status = excluded.status, "
                "error = coalesce(excluded.error, error), "
                "attempts = attempts + excluded.attempts, lost = lost + excluded.lost, "
                "engine = excluded.engine, code_version = excluded.code_version, "
                "nominal_version = excluded.nominal_version, finished = excluded.finished, "
                "cpu_time = excluded.cpu_time, "
                "setup_cpu_time = coalesce(setup_cpu_time, 0) + "
                "coalesce(excluded.setup_cpu_time, 0) "
                "WHERE status != 'ok'", row)
            final, attempts = c.execute(
                "SELECT status, attempts FROM sample WHERE campaign_id = ? AND strategy = ? "
                "AND sample_index = ?", (campaign_id, row[1], row[2])).fetchone()
        return str(final), int(attempts)

    def attempts(self, campaign_id: int) -> dict[tuple[str, int], tuple[str, int]]:
        """``(strategy, index) -> (status, attempts)`` of every recorded sample."""
        rows = self._conn.execute(
            "SELECT strategy, sample_index, status, attempts FROM sample WHERE campaign_id = ?",
            (campaign_id,)).fetchall()
        return {(s, i): (st, a) for s, i, st, a in rows}

    #: SQL of a row that needs no further run: ok, or failed with its own error too often.
    _SETTLED = f"(status = 'ok' OR (status = 'failed' AND attempts >= {MAX_ATTEMPTS}))"

    def iter_todo(self, campaign_id: int, strategies: Iterable[str], samples: int,
                  chunk: int = 4096) -> Iterator[tuple[str, int]]:
        """What a (resumed) campaign still has to run, in (strategy, index) order, streamed.

        Every ``(strategy, index)`` with ``index < samples`` that is not ``ok``, minus those
        whose own error ended :data:`MAX_ATTEMPTS` runs; runs lost with their worker do not
        count. Reads the store ``chunk`` indices at a time (memory independent of
        ``samples``); no statement stays open between items.
        """
        for s in list(strategies):
            for lo in range(0, samples, chunk):
                hi = min(samples, lo + chunk)
                settled = {r[0] for r in self._conn.execute(
                    f"SELECT sample_index FROM sample WHERE campaign_id = ? AND strategy = ? "
                    f"AND sample_index >= ? AND sample_index < ? AND {self._SETTLED}",
                    (campaign_id, s, lo, hi))}
                for i in range(lo, hi):
                    if i not in settled:
                        yield s, i

    def todo(self, campaign_id: int, strategies: Iterable[str], samples: int
             ) -> list[tuple[str, int]]:
        """:meth:`iter_todo` as a list (for small campaigns and tests)."""
        return list(self.iter_todo(campaign_id, strategies, samples))

    def count_todo(self, campaign_id: int, strategies: Sequence[str], samples: int
                   ) -> tuple[int, int]:
        """``(to run, of which lost with their worker before)``, without listing them."""
        strategies = list(strategies)
        if not strategies:
            return 0, 0
        marks = ",".join("?" * len(strategies))
        args = (campaign_id, *strategies, samples)
        where = (f"campaign_id = ? AND strategy IN ({marks}) AND sample_index < ?")
        settled = self._conn.execute(f"SELECT COUNT(*) FROM sample WHERE {where} AND "
                                     f"{self._SETTLED}", args).fetchone()[0]
        lost = self._conn.execute(f"SELECT COUNT(*) FROM sample WHERE {where} AND "
                                  f"status = 'lost'", args).fetchone()[0]
        return len(strategies) * samples - int(settled), int(lost)

    def nominal_versions(self, campaign_id: int) -> set[str]:
        """The distinct, non-empty ``nominal_version`` of the campaign's ``ok`` samples."""
        rows = self._conn.execute(
            "SELECT DISTINCT nominal_version FROM sample WHERE campaign_id = ? "
            "AND status = 'ok' AND nominal_version != ''", (campaign_id,)).fetchall()
        return {r[0] for r in rows}

    def samples(self, campaign_id: int, status: str | None = None) -> list[SampleRow]:
        """The campaign's sample rows ordered by (strategy, index), optionally one status."""
        q = ("SELECT campaign_id, strategy, sample_index, params, attitude_error_deg, "
             "omega_error, h_cmg_error, H_error, wall_time, worker, status, error, attempts, "
             "lost, engine, code_version, nominal_version, finished, cpu_time, setup_cpu_time "
             "FROM sample "
             "WHERE campaign_id = ?")
        args: tuple[Any, ...] = (campaign_id,)
        if status is not None:
            q += " AND status = ?"
            args += (status,)
        rows = self._conn.execute(q + " ORDER BY strategy, sample_index", args).fetchall()
        out = []
        for r in rows:
            metrics = None if r[10] != "ok" else dict(zip(TERMINAL_METRIC_NAMES, r[4:8],
                                                          strict=True))
            out.append(SampleRow(
                campaign_id=r[0], strategy=r[1], index=r[2],
                params=None if r[3] is None else json.loads(r[3]), metrics=metrics,
                wall_time=r[8], worker=r[9], status=r[10], error=r[11], attempts=r[12],
                lost=r[13], engine=r[14], code_version=r[15], nominal_version=r[16],
                finished=r[17], cpu_time=r[18], setup_cpu_time=r[19]))
        return out
