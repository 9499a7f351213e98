"""Which journal entries mention an IRI: an index kept on disk beside the journal.

`Journal.mentioning` answers from it, so the first export after a start reads only the entries
committed since the index was last extended, not the whole journal.  The index is a cache in
`mentions.sqlite` (never part of what is verified): for each IRI quoted in an entry's query or
changes, a row (key, seq), the key being the first 8 bytes of the IRI's BLAKE2b digest, so a
row takes some 20 bytes whatever the IRI's length.  A key may (rarely) be shared by two IRIs:
the journal reads the candidate entries and keeps those that do quote one of the IRIs, so an
answer is exact.  The index also keeps the seq it covers and that entry's leaf hash: an index
whose leaf does not match the journal's (another journal's, a restored one) is started again.
"""

from __future__ import annotations

import hashlib
import sqlite3
from collections.abc import Iterable
from pathlib import Path

from .sqlite_store import connect_read_only

MENTIONS_NAME = "mentions.sqlite"

_SCHEMA = """
CREATE TABLE IF NOT EXISTS mention (key INTEGER NOT NULL, seq INTEGER NOT NULL, PRIMARY KEY (key, seq)) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS covered (id INTEGER PRIMARY KEY CHECK (id = 1), seq INTEGER NOT NULL, leaf BLOB);
"""


def key(iri: str) -> int:
    """The index key of an IRI: a signed 64-bit integer, as SQLite stores it."""
    return int.from_bytes(hashlib.blake2b(iri.encode("utf-8", "surrogatepass"), digest_size=8).digest(), "big",
                          signed=True)


class MentionIndex:
    """The on-disk index; its users serialise calls (the journal holds a lock)."""

    def __init__(self, path: Path | None, writable: bool) -> None:
        """`path` None keeps the index in memory (a journal without a data directory, or a
        reader of one that has no index yet); a reader (`writable` False) of a file only reads it."""
        self.path = path
        self.writable = writable or path is None
        self._db: sqlite3.Connection | None = None
        self.seq = 0
        self.leaf: bytes | None = None

    def open(self) -> None:
        """Opens (a writer creates) the index; a damaged file is started again by a writer and
        left unused (covering nothing) by a reader."""
        try:
            self._connect()
        except sqlite3.DatabaseError:
            self.close()
            if not self.writable or self.path is None:
                return
            self.path.unlink(missing_ok=True)
            self._connect()

    def _connect(self) -> None:
        if self.path is None:
            self._db = sqlite3.connect(":memory:", check_same_thread=False, isolation_level=None)
            self._db.executescript(_SCHEMA)
        elif self.writable:
            self.path.touch(mode=0o600, exist_ok=True)
            self._db = sqlite3.connect(self.path, check_same_thread=False, isolation_level=None)
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=OFF")  # a cache: a lost write is indexed again
            self._db.executescript(_SCHEMA)
        elif self.path.exists():
            self._db = connect_read_only(self.path, check_same_thread=False)  # creates no file
        else:
            return
        self.refresh()

    def refresh(self) -> None:
        """Reads what the index covers (a reader's writer may have extended it since)."""
        if self._db is None:
            return
        row = self._db.execute("SELECT seq, leaf FROM covered WHERE id = 1").fetchone()
        self.seq, self.leaf = (row[0], bytes(row[1]) if row[1] is not None else None) if row else (0, None)

    @property
    def usable(self) -> bool:
        """Whether the index could be opened (a reader's file may not be readable)."""
        return self._db is not None

    def restart(self) -> None:
        """Forgets everything indexed (the index belonged to other entries)."""
        self.seq, self.leaf = 0, None
        if self._db is not None and self.writable:
            self._db.execute("BEGIN")
            self._db.execute("DELETE FROM mention")
            self._db.execute("DELETE FROM covered")
            self._db.execute("COMMIT")

    def add(self, mentions: Iterable[tuple[int, int]], seq: int, leaf: bytes) -> None:
        """Adds (key, seq) rows, now covering the entries up to `seq` (whose leaf hash is `leaf`)."""
        if self._db is None or not self.writable:
            return
        self._db.execute("BEGIN")
        try:
            self._db.executemany("INSERT OR IGNORE INTO mention VALUES (?, ?)", mentions)
            self._db.execute("INSERT OR REPLACE INTO covered VALUES (1, ?, ?)", (seq, leaf))
        except BaseException:
            self._db.execute("ROLLBACK")
            raise
        self._db.execute("COMMIT")
        self.seq, self.leaf = seq, leaf

    def seqs(self, keys: Iterable[int]) -> set[int]:
        """The seqs indexed under any of `keys`."""
        if self._db is None:
            return set()
        found: set[int] = set()
        for k in set(keys):
            found.update(row[0] for row in self._db.execute("SELECT seq FROM mention WHERE key = ?", (k,)))
        return found

    def close(self) -> None:
        if self._db is not None:
            self._db.close()
            self._db = None
