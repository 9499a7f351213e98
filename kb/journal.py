"""The durable record: an append-only SQLite journal of transactions.

One row per transaction: sequence number, server UTC time, actor, operation,
reason, the query text and the concrete changes it made (Prolog term text,
see `kb_store:apply_changes/2`).  Replaying the changes reproduces the store
exactly; nothing re-runs `new_iri` or reads the clock.  The database runs in
WAL mode with `synchronous=FULL`, so a committed row survives a crash.
"""

from __future__ import annotations

import sqlite3
import threading
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

SCHEMA = """
CREATE TABLE IF NOT EXISTS tx (
    seq     INTEGER PRIMARY KEY,
    time    REAL    NOT NULL,
    utc     TEXT    NOT NULL,
    actor   TEXT    NOT NULL,
    op      TEXT    NOT NULL,
    reason  TEXT,
    query   TEXT    NOT NULL,
    changes TEXT    NOT NULL
);
"""


def rfc3339(seconds: float) -> str:
    """UTC time as RFC 3339 with microseconds and a `Z`."""
    return datetime.fromtimestamp(seconds, timezone.utc).strftime("%Y-%m-%dT%H:%M:%S.%fZ")


@dataclass(frozen=True)
class Entry:
    """One journaled transaction."""

    seq: int
    time: float
    actor: str
    op: str
    reason: str | None
    query: str
    changes: str


class Journal:
    """Append-only transaction log in `<data_dir>/journal.sqlite`."""

    def __init__(self, path: Path, read_only: bool = False) -> None:
        self.path = path
        self.read_only = read_only
        if read_only:
            if not path.is_file():
                raise FileNotFoundError(f"no journal at {path}")
            self._db = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True,
                                       isolation_level=None, check_same_thread=False)
        else:
            self._db = sqlite3.connect(path, isolation_level=None, check_same_thread=False)
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=FULL")
            self._db.executescript(SCHEMA)
        self._lock = threading.Lock()

    def last(self) -> tuple[int, float]:
        """The newest sequence number and transaction time (0, 0.0 when empty)."""
        row = self._db.execute("SELECT seq, time FROM tx ORDER BY seq DESC LIMIT 1").fetchone()
        return (row[0], row[1]) if row else (0, 0.0)

    def append(self, entries: Sequence[Entry]) -> None:
        """Commits entries in one transaction; returns only once they are durable."""
        if self.read_only:
            raise PermissionError("the journal is open read-only")
        rows = [(e.seq, e.time, rfc3339(e.time), e.actor, e.op, e.reason, e.query, e.changes) for e in entries]
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                self._db.executemany("INSERT INTO tx VALUES (?, ?, ?, ?, ?, ?, ?, ?)", rows)
            except BaseException:
                self._db.execute("ROLLBACK")
                raise
            self._db.execute("COMMIT")

    def entries(self, after: int = 0, batch: int = 2000) -> Iterator[list[tuple[int, float, str]]]:
        """Yields (seq, time, changes) rows after `after`, in order, in batches."""
        cursor = self._db.execute("SELECT seq, time, changes FROM tx WHERE seq > ? ORDER BY seq", (after,))
        while rows := cursor.fetchmany(batch):
            yield rows

    def close(self) -> None:
        with self._lock:
            self._db.close()
