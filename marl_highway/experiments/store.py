"""Sweep results in SQLite (standard library, WAL mode): one transaction per cell.

Tables: ``meta`` (the sweep's definition and fingerprint), ``cells`` (one row per
parameter combination x algorithm x seed: config, seed, package version, status,
traceback of a failure) and ``episodes`` (one row per episode, every swept parameter
as a column). A cell's episodes and its ``done`` status are written in one
transaction, so a sweep killed at any moment leaves every cell either whole or absent.
"""

from __future__ import annotations

import json
import re
import sqlite3
from collections.abc import Iterable, Sequence
from pathlib import Path

from .rows import EPISODE_COLUMNS

_INTEGER = {"collision", "reached", "stalled", "seed", "episode", "steps", "n"}
_TEXT = {"label", "algorithm", "scenario", "epsilon_schedule", "phase"}


def _sql_type(column: str) -> str:
    return "INTEGER" if column in _INTEGER else "TEXT" if column in _TEXT else "REAL"


def column_name(param: str) -> str:
    """SQL-safe column for a dotted scenario field: comms.channel.loss -> comms_channel_loss."""
    name = re.sub(r"[^0-9a-zA-Z_]", "_", param)
    if name in EPISODE_COLUMNS or name in ("cell_id",):
        name = f"param_{name}"
    return name


SWEEP_TABLES = {"meta", "cells", "episodes"}


class Store:
    """A sweep database. ``read_only``: opened as it is, never changed (export); it must
    be a sweep database already. Opened for writing, an SQLite file that holds other
    tables is refused rather than given ours."""

    def __init__(self, path: str | Path, read_only: bool = False):
        self.path = Path(path)
        if read_only:
            self.db = self._open_read_only()
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self.db = sqlite3.connect(self.path, timeout=30.0)
            foreign = self._tables() - SWEEP_TABLES
            if foreign:
                self.db.close()
                raise ValueError(f"--db {str(path)!r}: an SQLite database with other tables "
                                 f"({', '.join(sorted(foreign))}), not a marl-highway sweep database; use another --db")
            self.db.execute("PRAGMA journal_mode=WAL")
            self.db.execute("PRAGMA synchronous=NORMAL")
            self.db.executescript("""
                CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
                CREATE TABLE IF NOT EXISTS cells (
                    cell_id INTEGER PRIMARY KEY, cell_key TEXT UNIQUE NOT NULL, algorithm TEXT NOT NULL,
                    seed INTEGER NOT NULL, params TEXT NOT NULL, config TEXT NOT NULL,
                    package_version TEXT NOT NULL, status TEXT NOT NULL, error TEXT, wall_s REAL,
                    finished_at TEXT);
            """)
        except sqlite3.DatabaseError as err:
            raise ValueError(f"--db {str(path)!r}: not a marl-highway sweep database ({err})") from None

    def _tables(self) -> set[str]:
        return {r[0] for r in self.db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}

    def _open_read_only(self) -> sqlite3.Connection:
        where = f"--db {str(self.path)!r}"
        if not self.path.is_file():
            raise ValueError(f"{where}: no such database")
        try:
            db = sqlite3.connect(f"{self.path.resolve().as_uri()}?mode=ro", uri=True, timeout=30.0)
            self.db = db
            missing = {"cells", "episodes"} - self._tables()
        except sqlite3.DatabaseError as err:
            raise ValueError(f"{where}: not a marl-highway sweep database ({err})") from None
        if missing:
            db.close()
            raise ValueError(f"{where}: not a marl-highway sweep database (no {' or '.join(sorted(missing))} "
                             "table)")
        return db

    def close(self) -> None:
        self.db.close()

    # -- the sweep's identity -------------------------------------------------------------
    def claim(self, fingerprint: dict, params: Sequence[str], append: bool) -> None:
        """Bind this database to a sweep; refuse a different one unless ``append``."""
        text = json.dumps(fingerprint, sort_keys=True)
        row = self.db.execute("SELECT value FROM meta WHERE key = 'fingerprint'").fetchone()
        if row is not None and row[0] != text and not append:
            raise ValueError(f"--db {str(self.path)!r} holds a different sweep ({row[0]}); use another --db, "
                             "or --append to add these cells to it")
        with self.db:
            if row is None:
                self.db.execute("INSERT INTO meta VALUES ('fingerprint', ?)", (text,))
            self._episode_table(params)

    def _episode_table(self, params: Sequence[str]) -> None:
        cols = ", ".join(f'"{c}" {_sql_type(c)}' for c in EPISODE_COLUMNS)
        self.db.execute(f"CREATE TABLE IF NOT EXISTS episodes (cell_id INTEGER NOT NULL, {cols})")
        have = {r[1] for r in self.db.execute("PRAGMA table_info(episodes)")}
        for c in EPISODE_COLUMNS:  # a database of an older version lacks the newer columns (e.g. phase)
            if c not in have:
                self.db.execute(f'ALTER TABLE episodes ADD COLUMN "{c}" {_sql_type(c)}')
        for p in params:
            if column_name(p) not in have:
                self.db.execute(f'ALTER TABLE episodes ADD COLUMN "{column_name(p)}"')
        self.db.execute("CREATE INDEX IF NOT EXISTS episodes_cell ON episodes (cell_id)")

    # -- cells ----------------------------------------------------------------------------
    def add_cells(self, cells: Iterable[dict]) -> None:
        with self.db:
            self.db.executemany(
                "INSERT OR IGNORE INTO cells (cell_key, algorithm, seed, params, config, package_version, status)"
                " VALUES (:cell_key, :algorithm, :seed, :params, :config, :package_version, 'pending')",
                [{**c, "params": json.dumps(c["params"], sort_keys=True)} for c in cells])

    def status(self) -> dict[str, str]:
        return dict(self.db.execute("SELECT cell_key, status FROM cells"))

    def finish(self, cell_key: str, params: dict, rows: list[tuple], wall_s: float) -> None:
        """A cell's episodes and its done status, in one transaction."""
        names = [column_name(p) for p in params]
        cols = ", ".join(["cell_id"] + [f'"{c}"' for c in EPISODE_COLUMNS] + [f'"{c}"' for c in names])
        marks = ", ".join(["?"] * (1 + len(EPISODE_COLUMNS) + len(names)))
        values = list(params.values())
        with self.db:
            (cell_id,) = self.db.execute("SELECT cell_id FROM cells WHERE cell_key = ?", (cell_key,)).fetchone()
            self.db.execute("DELETE FROM episodes WHERE cell_id = ?", (cell_id,))
            self.db.executemany(f"INSERT INTO episodes ({cols}) VALUES ({marks})",
                                [(cell_id, *r, *values) for r in rows])
            self.db.execute("UPDATE cells SET status = 'done', error = NULL, wall_s = ?, "
                            "finished_at = datetime('now') WHERE cell_id = ?", (wall_s, cell_id))

    def fail(self, cell_key: str, error: str) -> None:
        with self.db:
            self.db.execute("UPDATE cells SET status = 'failed', error = ?, finished_at = datetime('now') "
                            "WHERE cell_key = ?", (error, cell_key))

    # -- reading ----------------------------------------------------------------------------
    def episodes(self, param: str | None = None, values: Iterable = ()) -> tuple[list[str], list[tuple]]:
        """Every episode row (only those whose ``param`` column is one of ``values``, if given)
        with its cell's status columns, ordered by cell then episode."""
        where, args = "", ()
        if param is not None:
            args = tuple(values)
            where = f'WHERE e."{column_name(param)}" IN ({", ".join("?" * len(args))}) '
        cur = self.db.execute("SELECT e.*, c.cell_key, c.package_version FROM episodes e "
                              f"JOIN cells c USING (cell_id) {where}ORDER BY e.cell_id, e.episode", args)
        return [d[0] for d in cur.description], cur.fetchall()
