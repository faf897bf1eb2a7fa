"""The results store of ``vbident monitor``: one SQLite file.

Schema (every value from an event reaches SQL only as a bound parameter):

    events(event_id TEXT PRIMARY KEY, bridge_id, file, timestamp, status, error, objective,
           evaluations, elapsed_s, attempts, started_at, finished_at)
        status: 'pending' | 'done' | 'failed'
    vehicles(event_id, vehicle, model, speed_mps, lane_y, gross_weight_N, gross_weight_std_N,
             bwim_gross_weight_N, true_gross_weight_N, road_class, noise,
             bwim_calibrated_gross_weight_N)                               key (event_id, vehicle)
        bwim_gross_weight_N: B-WIM with the model's influence lines; bwim_calibrated_gross_weight_N:
        with the calibrated lines of the scenario's [bwim] influence_lines (NULL without them)
    parameters(event_id, vehicle, name, value, std)                          key (event_id, vehicle, name)

Exactly-once processing: an event's results and its 'done' status are written in one
transaction, so after any crash an event is either done with all its rows or still pending
with none; a re-run processes only what is not done (``pending()``), and recording the same
event twice replaces its rows instead of duplicating them. Only the driver process writes; the
database runs in WAL mode so that a report can read while a run writes.
"""

from __future__ import annotations

import sqlite3
import time
from pathlib import Path
from typing import Iterable

SCHEMA = """
CREATE TABLE IF NOT EXISTS events (
    event_id TEXT PRIMARY KEY,
    bridge_id TEXT,
    file TEXT NOT NULL,
    timestamp TEXT,
    status TEXT NOT NULL CHECK (status IN ('pending', 'done', 'failed')),
    error TEXT,
    objective REAL,
    evaluations INTEGER,
    elapsed_s REAL,
    attempts INTEGER NOT NULL DEFAULT 0,
    started_at TEXT,
    finished_at TEXT
);
CREATE TABLE IF NOT EXISTS vehicles (
    event_id TEXT NOT NULL REFERENCES events(event_id),
    vehicle INTEGER NOT NULL,
    model TEXT,
    speed_mps REAL,
    lane_y REAL,
    gross_weight_N REAL,
    gross_weight_std_N REAL,
    bwim_gross_weight_N REAL,
    true_gross_weight_N REAL,
    road_class TEXT,
    noise REAL,
    bwim_calibrated_gross_weight_N REAL,
    PRIMARY KEY (event_id, vehicle)
);
CREATE TABLE IF NOT EXISTS parameters (
    event_id TEXT NOT NULL REFERENCES events(event_id),
    vehicle INTEGER NOT NULL,
    name TEXT NOT NULL,
    value REAL,
    std REAL,
    PRIMARY KEY (event_id, vehicle, name)
);
"""

VEHICLE_COLUMNS = ("model", "speed_mps", "lane_y", "gross_weight_N", "gross_weight_std_N",
                   "bwim_gross_weight_N", "true_gross_weight_N", "road_class", "noise",
                   "bwim_calibrated_gross_weight_N")


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


class Store:
    """A results database (created if missing)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.db = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.execute("PRAGMA foreign_keys=ON")
        self.db.executescript(SCHEMA)
        have = {r[1] for r in self.db.execute("PRAGMA table_info(vehicles)")}
        if "bwim_calibrated_gross_weight_N" not in have:          # a store written before the column existed
            self.db.execute("ALTER TABLE vehicles ADD COLUMN bwim_calibrated_gross_weight_N REAL")

    def close(self) -> None:
        self.db.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def register(self, events: Iterable[tuple[str, str]]) -> int:
        """Add (event_id, file) pairs as pending unless already known; returns how many are new."""
        before = self.count()
        with self.db:
            self.db.execute("BEGIN")
            self.db.executemany("INSERT OR IGNORE INTO events (event_id, file, status) VALUES (?, ?, 'pending')",
                                list(events))
        return self.count() - before

    def count(self, status: str | None = None) -> int:
        if status is None:
            return self.db.execute("SELECT COUNT(*) FROM events").fetchone()[0]
        return self.db.execute("SELECT COUNT(*) FROM events WHERE status = ?", (status,)).fetchone()[0]

    def pending(self) -> list[tuple[str, str]]:
        """(event_id, file) of every event not done (pending, or failed to retry)."""
        return self.db.execute("SELECT event_id, file FROM events WHERE status = 'pending' ORDER BY event_id").fetchall()

    def record_success(self, event_id: str, *, bridge_id: str | None, timestamp: str | None, objective: float,
                       evaluations: int, elapsed_s: float, vehicles: list[dict], parameters: list[dict]) -> None:
        """Write an event's results and mark it done, atomically (replaces earlier rows)."""
        with self.db:
            self.db.execute("BEGIN IMMEDIATE")
            self.db.execute("DELETE FROM parameters WHERE event_id = ?", (event_id,))
            self.db.execute("DELETE FROM vehicles WHERE event_id = ?", (event_id,))
            for v in vehicles:
                self.db.execute(
                    f"INSERT INTO vehicles (event_id, vehicle, {', '.join(VEHICLE_COLUMNS)}) "
                    f"VALUES (?, ?, {', '.join('?' * len(VEHICLE_COLUMNS))})",
                    (event_id, int(v["vehicle"]), *[v.get(c) for c in VEHICLE_COLUMNS]))
            self.db.executemany("INSERT INTO parameters (event_id, vehicle, name, value, std) VALUES (?, ?, ?, ?, ?)",
                                [(event_id, int(p["vehicle"]), str(p["name"]), float(p["value"]), float(p["std"]))
                                 for p in parameters])
            self.db.execute("UPDATE events SET status = 'done', error = NULL, bridge_id = ?, timestamp = ?, "
                            "objective = ?, evaluations = ?, elapsed_s = ?, attempts = attempts + 1, "
                            "finished_at = ? WHERE event_id = ?",
                            (bridge_id, timestamp, objective, evaluations, elapsed_s, _now(), event_id))

    def record_failure(self, event_id: str, message: str) -> None:
        """Mark an event failed with its reason (kept; not retried by ``pending``)."""
        with self.db:
            self.db.execute("BEGIN IMMEDIATE")
            self.db.execute("UPDATE events SET status = 'failed', error = ?, attempts = attempts + 1, finished_at = ? "
                            "WHERE event_id = ?", (str(message)[:2000], _now(), event_id))

    def rows(self, sql: str, args: tuple = ()) -> list[sqlite3.Row]:
        """Read-only query helper (for reports)."""
        cur = self.db.cursor()
        cur.row_factory = sqlite3.Row
        return cur.execute(sql, args).fetchall()
