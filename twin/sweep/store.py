"""The results store of a sweep: one SQLite file, ``DIR/results.sqlite``.

Why SQLite (stdlib ``sqlite3``) in WAL mode:

* transactional: a run's ``runs`` entry and all its ``rows`` are committed in one transaction,
  so a run is either fully stored or not at all, never half;
* crash-safe: after a SIGKILL (or a crash of the machine) the last committed transaction is
  there and nothing partial is; with ``synchronous=FULL`` a commit survives a power cut too;
* no extra dependency (Parquet/DuckDB would need pyarrow or duckdb) and one file to copy;
* one writer: only the parent process writes, as results arrive from the workers, so there is
  no lock contention; WAL lets ``twin sweep-report`` read while a sweep is still writing.

Tables: ``meta(key, value)`` (format, spec digest, canonical spec, base world geometry for the
plots), ``runs(run_key PRIMARY KEY, point_key, point_index, params_json, seed, status, error,
attempts, started, finished, wall_s, worker, info_json)`` and ``rows(run_key, station, phase,
...)`` with ``PRIMARY KEY (run_key, station, phase)``. Rerunning skips runs whose status is
``ok``; a ``failed`` run is retried (its rows, if any, replaced) unless asked not to.
"""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from twin.errors import InputError
from twin.sweep.runner import RunResult
from twin.sweep.static import ROW_FIELDS

DB_NAME = "results.sqlite"
STORE_FORMAT = "1"

_ROW_TYPES = {"station": "TEXT NOT NULL", "station_index": "INTEGER", "phase": "INTEGER NOT NULL",
              "n_visible": "INTEGER", "visible_ids": "TEXT", "n_matched": "INTEGER",
              "matched_ids": "TEXT", "n_wrong": "INTEGER", "n_detections": "INTEGER",
              "pos_error_m": "REAL", "heading_error_rad": "REAL", "status": "TEXT",
              "gdop_used": "REAL", "gdop_visible": "REAL", "crlb_pos_sigma_m": "REAL",
              "residual_m": "REAL", "printed": "INTEGER", "skip_reason": "TEXT"}
assert set(_ROW_TYPES) == set(ROW_FIELDS)

SCHEMA = f"""
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    run_key TEXT PRIMARY KEY,
    point_key TEXT NOT NULL,
    point_index INTEGER NOT NULL,
    params_json TEXT NOT NULL,
    seed INTEGER NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('ok', 'failed')),
    error TEXT,
    attempts INTEGER NOT NULL DEFAULT 1,
    started REAL,
    finished REAL,
    wall_s REAL,
    worker TEXT,
    info_json TEXT
);
CREATE TABLE IF NOT EXISTS rows (
    run_key TEXT NOT NULL REFERENCES runs(run_key),
    {", ".join(f"{k} {t}" for k, t in _ROW_TYPES.items())},
    PRIMARY KEY (run_key, station, phase)
);
"""


def _connect(path: Path) -> sqlite3.Connection:
    try:
        con = sqlite3.connect(str(path), isolation_level=None, timeout=30.0)
        con.execute("PRAGMA journal_mode=WAL")
        con.execute("PRAGMA synchronous=FULL")
        con.execute("PRAGMA foreign_keys=ON")
    except sqlite3.Error as exc:
        raise _corrupt(path, exc) from None
    return con


def _corrupt(path: Path, exc: Exception) -> InputError:
    return InputError(str(path), "<file>", f"a sweep results database ({exc}); move it away "
                      "or choose another --out")


def _check_store(con: sqlite3.Connection, path: Path) -> None:
    """A results database of this format: the tables and the format entry are there."""
    try:
        tables = {t for (t,) in con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        fmt = (con.execute("SELECT value FROM meta WHERE key = 'format'").fetchone()
               if "meta" in tables else None)
    except sqlite3.Error as exc:
        con.close()
        raise _corrupt(path, exc) from None
    if not {"meta", "runs", "rows"} <= tables or fmt is None or fmt[0] != STORE_FORMAT:
        con.close()
        raise InputError(str(path), "meta.format", f"a sweep results database of format "
                         f"{STORE_FORMAT} (tables meta, runs, rows)")


class ResultStore:
    """The parent process's handle on ``DIR/results.sqlite``."""

    def __init__(self, con: sqlite3.Connection, path: Path) -> None:
        self.con = con
        self.path = path

    # -- opening ---------------------------------------------------------------------------
    @classmethod
    def create_or_resume(cls, out_dir: Path, spec_digest: str, meta: dict[str, str]) -> ResultStore:
        """Open DIR's store for this spec; refuse a DIR that holds another spec."""
        path = out_dir / DB_NAME
        existing = path.is_file()
        if existing:
            probe = _connect(path)
            _check_store(probe, path)
            probe.close()
            held = read_meta(path).get("spec_digest")
            if held != spec_digest:
                raise InputError(str(out_dir), "--out", f"a new directory or the directory of "
                                 f"this spec (it holds the results of another spec, digest "
                                 f"{held}; this spec is {spec_digest})")
        out_dir.mkdir(parents=True, exist_ok=True)
        con = _connect(path)
        con.executescript(SCHEMA)
        if not existing:
            with _tx(con):
                con.executemany("INSERT OR REPLACE INTO meta(key, value) VALUES (?, ?)",
                                [("format", STORE_FORMAT), ("spec_digest", spec_digest),
                                 *meta.items()])
        return cls(con, path)

    @classmethod
    def open_existing(cls, out_dir: Path) -> ResultStore:
        path = out_dir / DB_NAME
        if not path.is_file():
            raise InputError(str(out_dir), DB_NAME, "a sweep directory (run `twin sweep SPEC "
                             "--out DIR` first)")
        con = _connect(path)
        _check_store(con, path)
        return cls(con, path)

    def close(self) -> None:
        self.con.close()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- reading ---------------------------------------------------------------------------
    def meta(self) -> dict[str, str]:
        return dict(self.con.execute("SELECT key, value FROM meta").fetchall())

    def finished_keys(self, include_failed: bool = False) -> set[str]:
        q = "SELECT run_key FROM runs" + ("" if include_failed else " WHERE status = 'ok'")
        return {k for (k,) in self.con.execute(q)}

    def attempts(self) -> dict[str, int]:
        return dict(self.con.execute("SELECT run_key, attempts FROM runs").fetchall())

    def runs(self) -> list[dict[str, Any]]:
        cur = self.con.execute("SELECT * FROM runs ORDER BY point_index, seed")
        names = [d[0] for d in cur.description]
        return [dict(zip(names, r, strict=True)) for r in cur.fetchall()]

    def rows(self) -> list[dict[str, Any]]:
        cur = self.con.execute("SELECT * FROM rows ORDER BY run_key, station_index, phase")
        names = [d[0] for d in cur.description]
        return [dict(zip(names, r, strict=True)) for r in cur.fetchall()]

    def table(self) -> list[tuple[Any, ...]]:
        """The result table (timing columns left out): what a rerun must reproduce exactly."""
        runs = self.con.execute("SELECT run_key, point_key, params_json, seed, status, error "
                                "FROM runs ORDER BY run_key").fetchall()
        rows = self.con.execute(f"SELECT run_key, {', '.join(_ROW_TYPES)} FROM rows "
                                "ORDER BY run_key, station, phase").fetchall()
        return [("run", *r) for r in runs] + [("row", *r) for r in rows]

    # -- writing ---------------------------------------------------------------------------
    def commit(self, result: RunResult, point_key: str, point_index: int,
               params: dict[str, Any], seed: int) -> None:
        """Store one finished run and its rows in one transaction."""
        with _tx(self.con):
            prev = self.con.execute("SELECT attempts FROM runs WHERE run_key = ?",
                                    (result.run_key,)).fetchone()
            self.con.execute("DELETE FROM rows WHERE run_key = ?", (result.run_key,))
            self.con.execute(
                "INSERT OR REPLACE INTO runs(run_key, point_key, point_index, params_json, seed, "
                "status, error, attempts, started, finished, wall_s, worker, info_json) "
                "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (result.run_key, point_key, point_index, json.dumps(params, sort_keys=True),
                 seed, result.status, result.error, (prev[0] if prev else 0) + 1, result.started,
                 result.finished, result.wall_s, result.worker,
                 json.dumps(result.info, sort_keys=True)))
            self.con.executemany(
                f"INSERT INTO rows(run_key, {', '.join(_ROW_TYPES)}) "
                f"VALUES (?, {', '.join('?' for _ in _ROW_TYPES)})",
                [(result.run_key, *(r.get(k) for k in _ROW_TYPES)) for r in result.rows])


class _tx:
    """BEGIN IMMEDIATE ... COMMIT (ROLLBACK on error) on an autocommit connection."""

    def __init__(self, con: sqlite3.Connection) -> None:
        self.con = con

    def __enter__(self) -> None:
        self.con.execute("BEGIN IMMEDIATE")

    def __exit__(self, exc_type: object, *exc: object) -> None:
        self.con.execute("ROLLBACK" if exc_type is not None else "COMMIT")


def read_meta(path: Path) -> dict[str, str]:
    con = sqlite3.connect(str(path), timeout=30.0)
    try:
        return dict(con.execute("SELECT key, value FROM meta").fetchall())
    except sqlite3.DatabaseError:
        return {}
    finally:
        con.close()


def table_of(out_dir: Path) -> list[tuple[Any, ...]]:
    with ResultStore.open_existing(out_dir) as st:
        return st.table()


def columns() -> Sequence[str]:
    return tuple(_ROW_TYPES)
