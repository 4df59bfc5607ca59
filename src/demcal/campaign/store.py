"""The campaign store: one SQLite row per simulation, written as each run finishes.

A simulation is identified by the SHA-256 of its full inputs (virtual test, plate,
every contact parameter, grains, seed, engine version, preset settings): a run whose
hash is already ``done`` is never recomputed, whatever stage or study asks for it.
Each write is its own transaction in WAL mode, so a SIGKILL at any moment loses only
the runs in flight. Runs left ``running`` by a killed campaign and ``failed`` runs
(kept with their error text) are computed again by the next invocation.

Only the main process writes; workers compute and return.
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    input_hash    TEXT PRIMARY KEY,
    stage         TEXT NOT NULL,
    design_point  TEXT NOT NULL,
    replicate     INTEGER NOT NULL,
    seed          INTEGER NOT NULL,
    test          TEXT NOT NULL,
    plate         TEXT NOT NULL,
    parameters    TEXT NOT NULL,
    inputs        TEXT NOT NULL,
    status        TEXT NOT NULL CHECK (status IN ('running', 'done', 'failed')),
    responses     TEXT,
    engine_version TEXT NOT NULL,
    error         TEXT,
    attempts      INTEGER NOT NULL DEFAULT 0,
    submitted_at  REAL,
    finished_at   REAL,
    wall_s        REAL,
    host          TEXT
);
CREATE TABLE IF NOT EXISTS invocations (
    id            INTEGER PRIMARY KEY AUTOINCREMENT,
    started_at    REAL NOT NULL,
    finished_at   REAL,
    study         TEXT NOT NULL,
    preset        TEXT NOT NULL,
    status        TEXT NOT NULL,
    computed      INTEGER NOT NULL DEFAULT 0,
    reused        INTEGER NOT NULL DEFAULT 0,
    failed        INTEGER NOT NULL DEFAULT 0,
    summary       TEXT
);
"""


def canonical(obj: Any) -> str:
    """Canonical JSON: sorted keys, floats written with 12 significant digits.

    Rounding makes 0.1 + 0.2 and 0.3 the same input, so arithmetic noise in a design
    never defeats reuse.
    """

    def norm(x):
        if isinstance(x, float):
            return float(f"{x:.12g}")
        if isinstance(x, dict):
            return {str(k): norm(v) for k, v in x.items()}
        if isinstance(x, list | tuple):
            return [norm(v) for v in x]
        return x

    return json.dumps(norm(obj), sort_keys=True, separators=(",", ":"))


def input_hash(inputs: dict) -> str:
    return hashlib.sha256(canonical(inputs).encode()).hexdigest()


@dataclass
class RunRecord:
    input_hash: str
    stage: str
    design_point: str
    replicate: int
    seed: int
    status: str
    parameters: dict
    responses: dict | None
    error: str | None
    wall_s: float | None
    engine_version: str


class Store:
    """SQLite store of a campaign's simulations (``path``; ``":memory:"`` for tests)."""

    def __init__(self, path: str | Path):
        self.path = str(path)
        if self.path != ":memory:":
            Path(self.path).parent.mkdir(parents=True, exist_ok=True)
        self.con = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
        self.con.execute("PRAGMA journal_mode=WAL")
        self.con.execute("PRAGMA synchronous=NORMAL")
        self.con.executescript(SCHEMA)

    def close(self) -> None:
        self.con.close()

    # ------------------------------------------------------------------ runs
    def get(self, h: str) -> RunRecord | None:
        row = self.con.execute(
            "SELECT input_hash, stage, design_point, replicate, seed, status, parameters, "
            "responses, error, wall_s, engine_version FROM runs WHERE input_hash = ?",
            (h,),
        ).fetchone()
        if row is None:
            return None
        return RunRecord(
            input_hash=row[0], stage=row[1], design_point=row[2], replicate=row[3],
            seed=row[4], status=row[5], parameters=json.loads(row[6]),
            responses=None if row[7] is None else json.loads(row[7]), error=row[8],
            wall_s=row[9], engine_version=row[10],
        )

    def mark_running(self, h: str, *, stage: str, design_point: str, replicate: int,
                     seed: int, test: str, plate: str, parameters: dict, inputs: dict,
                     engine_version: str) -> None:
        """Record a submitted run (or a retry of a failed/interrupted one)."""
        now = time.time()
        with self.con:  # one transaction
            self.con.execute("BEGIN IMMEDIATE")
            self.con.execute(
                "INSERT INTO runs (input_hash, stage, design_point, replicate, seed, test, "
                "plate, parameters, inputs, status, engine_version, attempts, submitted_at) "
                "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, 'running', ?, 1, ?) "
                "ON CONFLICT(input_hash) DO UPDATE SET status = 'running', "
                "attempts = attempts + 1, submitted_at = excluded.submitted_at, "
                "error = NULL WHERE status != 'done'",
                (h, stage, design_point, replicate, seed, test, plate,
                 canonical(parameters), canonical(inputs), engine_version, now),
            )

    def finish(self, h: str, result: dict) -> None:
        """Write a worker's result (done or failed) in one transaction."""
        with self.con:
            self.con.execute("BEGIN IMMEDIATE")
            self.con.execute(
                "UPDATE runs SET status = ?, responses = ?, error = ?, finished_at = ?, "
                "wall_s = ?, host = ? WHERE input_hash = ?",
                (
                    result["status"],
                    None if result.get("responses") is None else json.dumps(result["responses"]),
                    result.get("error"),
                    time.time(),
                    result.get("wall_s"),
                    result.get("host"),
                    h,
                ),
            )

    def counts(self) -> dict[str, int]:
        rows = self.con.execute("SELECT status, COUNT(*) FROM runs GROUP BY status").fetchall()
        return {s: n for s, n in rows}

    def all_runs(self) -> list[RunRecord]:
        hs = [r[0] for r in self.con.execute("SELECT input_hash FROM runs ORDER BY rowid")]
        return [self.get(h) for h in hs]

    def done_wall_times(self) -> list[float]:
        return [
            r[0]
            for r in self.con.execute(
                "SELECT wall_s FROM runs WHERE status = 'done' AND wall_s IS NOT NULL"
            )
        ]

    # ------------------------------------------------------------------ invocations
    def begin_invocation(self, study: str, preset: str) -> int:
        with self.con:
            cur = self.con.execute(
                "INSERT INTO invocations (started_at, study, preset, status) "
                "VALUES (?, ?, ?, 'running')",
                (time.time(), study, preset),
            )
        return int(cur.lastrowid)

    def end_invocation(self, inv: int, status: str, computed: int, reused: int, failed: int,
                       summary: dict | None = None) -> None:
        with self.con:
            self.con.execute(
                "UPDATE invocations SET finished_at = ?, status = ?, computed = ?, reused = ?, "
                "failed = ?, summary = ? WHERE id = ?",
                (time.time(), status, computed, reused, failed,
                 None if summary is None else json.dumps(summary), inv),
            )

    def invocations(self) -> list[dict]:
        cur = self.con.execute(
            "SELECT id, started_at, finished_at, preset, status, computed, reused, failed "
            "FROM invocations ORDER BY id"
        )
        cols = [c[0] for c in cur.description]
        return [dict(zip(cols, r, strict=True)) for r in cur.fetchall()]
