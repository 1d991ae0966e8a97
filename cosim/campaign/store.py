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
    worker, status ``ok``/``failed``, the error text of the last failure, attempt count,
    engine, code and nominal version, finish time.

Every finished sample is committed in its own transaction as soon as it arrives, so an
interruption loses at most the samples that were still running. An ``ok`` row is never
overwritten: a second result for the same key is ignored (no duplicates).
"""

from __future__ import annotations

import hashlib
import json
import math
import sqlite3
import time
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from zpm_models.metrics import TERMINAL_METRIC_NAMES

__all__ = ["MAX_ATTEMPTS", "CampaignInfo", "ResultStore", "SampleRow", "StoreError",
           "scenario_hash"]

#: A sample is tried at most this often (the first run and one retry).
MAX_ATTEMPTS = 2

SCHEMA_VERSION = 1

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
    status TEXT NOT NULL CHECK (status IN ('ok', 'failed')),
    error TEXT,
    attempts INTEGER NOT NULL CHECK (attempts >= 1),
    engine TEXT NOT NULL,
    code_version TEXT NOT NULL,
    nominal_version TEXT NOT NULL,
    finished REAL NOT NULL,
    UNIQUE (campaign_id, strategy, sample_index),
    CHECK (status = 'failed' OR (attitude_error_deg IS NOT NULL AND omega_error IS NOT NULL
           AND h_cmg_error IS NOT NULL AND H_error IS NOT NULL))
);
"""


class StoreError(ValueError):
    """The results file is not a campaign store, or a request contradicts what it holds."""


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
    engine: str
    code_version: str
    nominal_version: str
    finished: float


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

    def __init__(self, path: str | Path, timeout: float = 30.0) -> None:
        self.path = Path(path)
        if self.path.exists() and self.path.is_dir():
            raise StoreError(f"db: {self.path} is a directory, expected a results file")
        if not self.path.parent.exists():
            raise StoreError(f"db: folder {self.path.parent} does not exist")
        try:
            self._conn = sqlite3.connect(self.path, timeout=timeout, isolation_level=None)
            self._conn.execute("PRAGMA foreign_keys = ON")
            mode = self._conn.execute("PRAGMA journal_mode = WAL").fetchone()[0]
            if str(mode).lower() != "wal":
                raise StoreError(f"db: {self.path}: cannot switch to WAL mode (got {mode!r})")
            self._conn.execute("PRAGMA synchronous = NORMAL")
            with self.transaction() as c:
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
                      code_version: str, resume: bool) -> CampaignInfo:
        """Create the campaign, or (``resume``) continue the existing one.

        Raises
        ------
        StoreError
            The campaign exists and ``resume`` is false; or it exists with another scenario
            text (the file changed since the campaign started).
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
                c.execute(
                    "INSERT INTO campaign (scenario, scenario_source, scenario_hash, "
                    "scenario_text, title, seed, samples, engine, engine_options, strategies, "
                    "code_version, created, updated) VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?)",
                    (scenario, scenario_source, digest, scenario_text, title, seed, samples,
                     engine, opts, json.dumps(list(strategies)), code_version, now, now))
            else:
                cid, old_hash, old_samples, old_strats = row
                if not resume:
                    n = c.execute("SELECT COUNT(*) FROM sample WHERE campaign_id = ?",
                                  (cid,)).fetchone()[0]
                    raise StoreError(
                        f"resume: campaign {scenario!r} (seed {seed}, engine {engine!r}) already "
                        f"exists in {self.path} with {n} results; pass --resume to continue "
                        f"it, or --db another file")
                if old_hash != digest:
                    raise StoreError(
                        f"scenario: the file of {scenario!r} changed since the campaign started "
                        f"(hash {old_hash[:12]}..., now {digest[:12]}...); use another --db "
                        f"to start a new campaign")
                strats = list(json.loads(old_strats))
                strats += [s for s in strategies if s not in strats]
                c.execute("UPDATE campaign SET samples = ?, strategies = ?, updated = ?, "
                          "code_version = ? WHERE id = ?",
                          (max(samples, int(old_samples)), json.dumps(strats), now,
                           code_version, cid))
        info = self.find_campaign(scenario, seed, engine, engine_options)
        assert info is not None
        return info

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
    def record(self, campaign_id: int, result: Mapping[str, Any], code_version: str
               ) -> tuple[str, int]:
        """Commit one finished attempt of a sample, at once, in one transaction.

        Parameters
        ----------
        campaign_id:
            The campaign.
        result:
            ``strategy``, ``index``, ``status`` (ok/failed), ``params``, ``metrics`` (dict or
            None), ``error``, ``wall_time``, ``worker``, ``engine``, ``nominal_version``.
        code_version:
            Version of the code that produced it.

        Returns
        -------
        tuple of (str, int)
            The sample's status and attempt count after the commit. An ``ok`` row is never
            changed, so a duplicate result is ignored; every other result adds one to the
            attempt count, and the error text of a failure is kept even if a later attempt
            succeeds.
        """
        status = result["status"]
        if status not in ("ok", "failed"):
            raise StoreError(f"status: must be 'ok' or 'failed', got {status!r}")
        metrics = result.get("metrics") or {}
        values = [metrics.get(m) for m in TERMINAL_METRIC_NAMES]
        if status == "ok" and any(v is None or not math.isfinite(float(v)) for v in values):
            raise StoreError(f"metrics: an ok result needs four finite metrics, got {metrics}")
        values = [None if v is None else float(v) for v in values]
        params = result.get("params")
        row = (campaign_id, str(result["strategy"]), int(result["index"]),
               None if params is None else json.dumps(params), *values,
               result.get("wall_time"), result.get("worker"), status, result.get("error"),
               str(result.get("engine", "")), code_version,
               str(result.get("nominal_version", "")), time.time())
        with self.transaction() as c:
            c.execute(
                "INSERT INTO sample (campaign_id, strategy, sample_index, params, "
                "attitude_error_deg, omega_error, h_cmg_error, H_error, wall_time, worker, "
                "status, error, attempts, engine, code_version, nominal_version, finished) "
                "VALUES (?,?,?,?,?,?,?,?,?,?,?,?,1,?,?,?,?) "
                "ON CONFLICT (campaign_id, strategy, sample_index) DO UPDATE SET "
                "params = coalesce(excluded.params, params), "
                "attitude_error_deg = excluded.attitude_error_deg, "
                "omega_error = excluded.omega_error, h_cmg_error = excluded.h_cmg_error, "
                "H_error = excluded.H_error, wall_time = excluded.wall_time, "
                "worker = excluded.worker, status = excluded.status, "
                "error = coalesce(excluded.error, error), attempts = attempts + 1, "
                "engine = excluded.engine, code_version = excluded.code_version, "
                "nominal_version = excluded.nominal_version, finished = excluded.finished "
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

    def todo(self, campaign_id: int, strategies: Iterable[str], samples: int
             ) -> list[tuple[str, int]]:
        """What a (resumed) campaign still has to run, in (strategy, index) order.

        Every ``(strategy, index)`` with ``index < samples`` that is not ``ok``, minus those
        that already failed :data:`MAX_ATTEMPTS` times.
        """
        done = self.attempts(campaign_id)
        out = []
        for s in strategies:
            for i in range(samples):
                st, att = done.get((s, i), ("", 0))
                if st != "ok" and att < MAX_ATTEMPTS:
                    out.append((s, i))
        return out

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
             "engine, code_version, nominal_version, finished FROM sample WHERE campaign_id = ?")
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
                engine=r[13], code_version=r[14], nominal_version=r[15], finished=r[16]))
        return out
