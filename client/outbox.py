"""A durable, ordered queue of tells not yet acknowledged by the KB (one SQLite file).

Entries are appended with `synchronous=FULL`, so an entry that `append` returned survives a
crash of the robot process or of the machine. They are delivered oldest first and removed only
after the KB acknowledged them; a crash between the acknowledgement and the removal delivers
the entry again, which is harmless for the self-contained, idempotent tells the tracing layer
writes (see `client.tracing`). Entries the KB refused as malformed (400, 413) move to the
`rejected` table with the error: they are kept, never retried automatically, and never block
the entries behind them.

The file is created on the first `append`; reading a missing outbox answers "empty" without
creating it. One `Outbox` may be shared by threads; several processes may share a file (SQLite
locks it), but then each may deliver an entry once, so give each robot process its own.
"""

from __future__ import annotations

import hashlib
import os
import sqlite3
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from .errors import KBError

_SCHEMA = """
CREATE TABLE IF NOT EXISTS outbox (
    seq     INTEGER PRIMARY KEY AUTOINCREMENT,
    created REAL NOT NULL,
    kind    TEXT NOT NULL CHECK (kind IN ('tell', 'untell')),
    query   TEXT NOT NULL,
    reason  TEXT
);
CREATE TABLE IF NOT EXISTS rejected (
    seq        INTEGER PRIMARY KEY,
    created    REAL NOT NULL,
    kind       TEXT NOT NULL,
    query      TEXT NOT NULL,
    reason     TEXT,
    status     INTEGER,
    error_type TEXT NOT NULL,
    message    TEXT NOT NULL,
    rejected   REAL NOT NULL
);
"""


@dataclass(frozen=True)
class Entry:
    """A queued tell (`kind` "tell") or untell (`kind` "untell"), in order of `seq`."""

    seq: int
    created: float
    kind: str
    query: str
    reason: str | None


@dataclass(frozen=True)
class Rejected:
    """An entry the KB refused, with its error."""

    entry: Entry
    status: int | None
    error_type: str
    message: str


def user_data_dir() -> Path:
    """The per-user data directory for tracekb (XDG on Linux; the platform's usual place elsewhere)."""
    if sys.platform == "win32":
        root = Path(os.environ.get("LOCALAPPDATA") or Path.home() / "AppData" / "Local")
    elif sys.platform == "darwin":
        root = Path.home() / "Library" / "Application Support"
    else:
        root = Path(os.environ.get("XDG_DATA_HOME") or Path.home() / ".local" / "share")
    return root / "tracekb"


def default_path(url: str) -> Path:
    """`<user data dir>/outbox-<hash of url>.sqlite`: one outbox per KB, so tells go where they were meant to."""
    digest = hashlib.sha256(url.rstrip("/").encode()).hexdigest()[:16]
    return user_data_dir() / f"outbox-{digest}.sqlite"


class Outbox:
    """A durable FIFO of tells at `path`."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self._lock = threading.Lock()
        self._db: sqlite3.Connection | None = None

    def _open(self, create: bool) -> sqlite3.Connection | None:
        if self._db is None:
            if not create and not self.path.exists():
                return None
            self.path.parent.mkdir(parents=True, exist_ok=True)
            if not self.path.exists():
                os.close(os.open(self.path, os.O_CREAT | os.O_WRONLY, 0o600))  # queries may be confidential
            db = sqlite3.connect(self.path, check_same_thread=False, isolation_level=None)
            db.execute("PRAGMA journal_mode=WAL")
            db.execute("PRAGMA synchronous=FULL")
            db.executescript(_SCHEMA)
            self._db = db
        return self._db

    def append(self, kind: str, query: str, reason: str | None = None) -> int:
        """Store an entry durably and return its sequence number."""
        with self._lock:
            db = self._open(create=True)
            assert db is not None
            cur = db.execute(
                "INSERT INTO outbox (created, kind, query, reason) VALUES (?, ?, ?, ?)",
                (time.time(), kind, query, reason),
            )
            return int(cur.lastrowid)

    def peek(self, limit: int = 100) -> list[Entry]:
        """The oldest `limit` entries, oldest first."""
        with self._lock:
            db = self._open(create=False)
            if db is None:
                return []
            rows = db.execute(
                "SELECT seq, created, kind, query, reason FROM outbox ORDER BY seq LIMIT ?", (limit,)
            ).fetchall()
        return [Entry(*row) for row in rows]

    def remove(self, seq: int) -> None:
        """Forget a delivered entry."""
        with self._lock:
            db = self._open(create=False)
            if db is not None:
                db.execute("DELETE FROM outbox WHERE seq = ?", (seq,))

    def reject(self, entry: Entry, error: KBError) -> None:
        """Move an entry the KB refused to the `rejected` table, with the error."""
        with self._lock:
            db = self._open(create=True)
            assert db is not None
            db.execute("BEGIN IMMEDIATE")
            try:
                db.execute(
                    "INSERT OR REPLACE INTO rejected VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                    (entry.seq, entry.created, entry.kind, entry.query, entry.reason,
                     error.status, error.type, error.message, time.time()),
                )
                db.execute("DELETE FROM outbox WHERE seq = ?", (entry.seq,))
                db.execute("COMMIT")
            except BaseException:
                db.execute("ROLLBACK")
                raise

    def pending(self) -> int:
        """Number of entries not yet delivered."""
        with self._lock:
            db = self._open(create=False)
            if db is None:
                return 0
            return int(db.execute("SELECT count(*) FROM outbox").fetchone()[0])

    def rejected(self) -> list[Rejected]:
        """Entries the KB refused, oldest first."""
        with self._lock:
            db = self._open(create=False)
            if db is None:
                return []
            rows = db.execute(
                "SELECT seq, created, kind, query, reason, status, error_type, message"
                " FROM rejected ORDER BY seq"
            ).fetchall()
        return [Rejected(Entry(*row[:5]), row[5], row[6], row[7]) for row in rows]

    def close(self) -> None:
        with self._lock:
            if self._db is not None:
                self._db.close()
                self._db = None

    def __enter__(self) -> Outbox:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
