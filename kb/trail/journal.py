"""The durable record: an append-only SQLite journal of transactions.

One row per entry: sequence number, server UTC time, actor, role, operation,
reason, the query text (or the event's detail) and the concrete changes it
made (Prolog term text, see `kb_store:apply_changes/2`): `add(Polarity, S, P,
O, Since, Until)` for a fact added, `end(Polarity, S, P, O, Since, Until,
BelievedSince)` for a belief ended, which is its whole old value.  Replaying
the changes reproduces the store exactly; nothing re-runs `new_iri` or reads
the clock.  The database runs in WAL mode with `synchronous=FULL`, so a
committed row survives a crash; it and its `-wal` and `-shm` files have mode 0600.

The entries are the leaves of a Merkle tree (`tracekb.kb.trail.merkle`), in `seq` order.
An entry's canonical bytes are the UTF-8 JSON object of the nine fields
`FIELDS` with sorted keys, `,` and `:` separators and no other whitespace,
non-ASCII characters unescaped, `seq` an integer, `time` the shortest decimal
that reads back as the stored double (Python's `repr`), absent `reason` or
`role` as `null` - exactly `json.dumps(row, sort_keys=True,
separators=(",", ":"), ensure_ascii=False)`.  Each row also stores its leaf
hash (`leaf`), which the writer uses for proofs and the verifier recomputes.
"""

from __future__ import annotations

import json
import sqlite3
import threading
from array import array
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from tracekb.kb.files import make_private

from .merkle import Frontier, Tree, leaf_hash

FIELDS = ("seq", "time", "utc", "actor", "role", "op", "reason", "query", "changes")

SCHEMA = """
CREATE TABLE IF NOT EXISTS tx (
    seq     INTEGER PRIMARY KEY,
    time    REAL    NOT NULL,
    utc     TEXT    NOT NULL,
    actor   TEXT    NOT NULL,
    op      TEXT    NOT NULL,
    reason  TEXT,
    query   TEXT    NOT NULL,
    changes TEXT    NOT NULL,
    role    TEXT,
    leaf    BLOB
);
"""

_SELECT = "SELECT seq, time, utc, actor, {role}, op, reason, query, changes FROM tx"
_string = json.encoder.encode_basestring  # the C encoder json.dumps uses with ensure_ascii=False
_TEMPLATE = '{"actor":%s,"changes":%s,"op":%s,"query":%s,"reason":%s,"role":%s,"seq":%d,"time":%s,"utc":%s}'


def rfc3339(seconds: float) -> str:
    """UTC time as RFC 3339 with microseconds and a `Z`."""
    return datetime.fromtimestamp(seconds, timezone.utc).strftime("%Y-%m-%dT%H:%M:%S.%fZ")


def canonical(row: Sequence[Any]) -> bytes:
    """The canonical bytes of a row given in `FIELDS` order (see the module docstring)."""
    seq, time, utc, actor, role, op, reason, query, changes = row
    if type(seq) is int and type(time) is float:
        try:
            return (_TEMPLATE % (
                _string(actor), _string(changes), _string(op), _string(query),
                "null" if reason is None else _string(reason), "null" if role is None else _string(role),
                seq, float.__repr__(time), _string(utc),
            )).encode("utf-8")
        except TypeError:
            pass
    # A value of an unexpected type (only a damaged or edited row has one).
    return json.dumps(dict(zip(FIELDS, row)), sort_keys=True, separators=(",", ":"),
                      ensure_ascii=False, default=repr).encode("utf-8", "backslashreplace")


def connect_read_only(path: Path, check_same_thread: bool = True) -> sqlite3.Connection:
    """A read-only connection to a journal that creates and changes no file, SQLite's
    `-wal` and `-shm` included, so it works on read-only media too.

    While a writer has the journal open, or after one died, its `-wal` and `-shm`
    exist: they are read with `readonly_shm`, which never writes the shared index,
    so every committed entry is seen.  Without them the database file is the whole
    journal and is opened `immutable`, since a plain `mode=ro` open of a WAL
    database creates both files.  A writer that starts after that open is not seen.
    """
    wal, shm = Path(f"{path}-wal"), Path(f"{path}-shm")
    if wal.exists() and shm.exists():
        parameters = "mode=ro&readonly_shm=1"
    elif wal.exists() and wal.stat().st_size > 0:
        raise sqlite3.OperationalError(f"{wal} has entries but {shm.name} is missing; a writer "
                                       f"(tracekb serve) recovers them when it opens the journal")
    else:
        parameters = "immutable=1"
    return sqlite3.connect(f"{path.resolve().as_uri()}?{parameters}", uri=True, isolation_level=None,
                           check_same_thread=check_same_thread)


@dataclass(frozen=True)
class Entry:
    """One journal entry."""

    seq: int
    time: float
    actor: str
    op: str
    reason: str | None
    query: str
    changes: str
    role: str | None = None

    def row(self) -> tuple[Any, ...]:
        """The entry in `FIELDS` order."""
        return (self.seq, self.time, rfc3339(self.time), self.actor, self.role, self.op,
                self.reason, self.query, self.changes)


class Journal:
    """Append-only transaction log in `<data_dir>/journal.sqlite`.

    A writable journal keeps the Merkle tree's right edge (`frontier`): pass
    the frontier saved with the newest checkpoint and only the entries after
    it are read at open.
    """

    def __init__(self, path: Path, read_only: bool = False, frontier: Frontier | None = None) -> None:
        self.path = path
        self.read_only = read_only
        if read_only:
            if not path.is_file():
                raise FileNotFoundError(f"no journal at {path}")
            self._db = connect_read_only(path, check_same_thread=False)
        else:
            # The trail is as private as the key and the tokens.  SQLite creates the -wal and -shm
            # files with the database file's mode; older ones are tightened here too.
            make_private(path)
            for side in (path.with_name(path.name + "-wal"), path.with_name(path.name + "-shm")):
                if side.exists():
                    make_private(side)
            self._db = sqlite3.connect(path, isolation_level=None, check_same_thread=False)
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=FULL")
            self._db.executescript(SCHEMA)
            self._migrate()
        columns = {row[1] for row in self._db.execute("PRAGMA table_info(tx)")}
        self._select = _SELECT.format(role="role" if "role" in columns else "NULL")
        self._has_leaf = "leaf" in columns
        self._lock = threading.Lock()
        self.frontier = None if read_only else self._frontier(frontier)
        # The whole tree, for proofs: built on the first one, then extended with the entries
        # committed since, so a proof costs O(new entries + log n) instead of a rebuild.
        self._tree = Tree()
        self._tree_lock = threading.Lock()
        # IRI -> the seqs of the entries that mention it (see `mentioning`)
        self._mentions: dict[str, array[int]] = {}
        self._mentions_upto = 0
        self._mentions_lock = threading.Lock()

    def _migrate(self) -> None:
        """Adds the columns of older journals; their rows get their leaf hashes once."""
        columns = {row[1] for row in self._db.execute("PRAGMA table_info(tx)")}
        if "role" in columns and "leaf" in columns:
            return
        self._db.execute("BEGIN IMMEDIATE")
        try:
            if "role" not in columns:
                self._db.execute("ALTER TABLE tx ADD COLUMN role TEXT")
            if "leaf" not in columns:
                self._db.execute("ALTER TABLE tx ADD COLUMN leaf BLOB")
                rows = self._db.execute(_SELECT.format(role="role")).fetchall()
                self._db.executemany("UPDATE tx SET leaf = ? WHERE seq = ?",
                                     [(leaf_hash(canonical(r)), r[0]) for r in rows])
        except BaseException:
            self._db.execute("ROLLBACK")
            raise
        self._db.execute("COMMIT")

    def _frontier(self, saved: Frontier | None) -> Frontier:
        """The tree's right edge: `saved` when it fits, extended by the later entries."""
        size = self.count()
        frontier = saved if saved is not None and saved.size <= size else Frontier()
        for leaves in self.leaves(after=frontier.size):
            for leaf in leaves:
                frontier.append(leaf)
        return frontier

    def last(self) -> tuple[int, float]:
        """The newest sequence number and transaction time (0, 0.0 when empty)."""
        row = self._db.execute("SELECT seq, time FROM tx ORDER BY seq DESC LIMIT 1").fetchone()
        return (row[0], row[1]) if row else (0, 0.0)

    def count(self) -> int:
        return self._db.execute("SELECT count(*) FROM tx").fetchone()[0]

    def append(self, entries: Sequence[Entry]) -> None:
        """Commits entries in one transaction; returns only once they are durable."""
        if self.read_only:
            raise PermissionError("the journal is open read-only")
        rows = []
        leaves = []
        for e in entries:
            row = e.row()
            leaf = leaf_hash(canonical(row))
            rows.append((*row, leaf))
            leaves.append(leaf)
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                self._db.executemany(
                    "INSERT INTO tx (seq, time, utc, actor, role, op, reason, query, changes, leaf) "
                    "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)", rows)
                self._db.execute("COMMIT")
            except BaseException:
                if self._db.in_transaction:
                    self._db.execute("ROLLBACK")
                raise
            assert self.frontier is not None
            for leaf in leaves:
                self.frontier.append(leaf)

    def tree_head(self) -> tuple[int, bytes, list[bytes]]:
        """(size, root, frontier subtrees) of the committed entries, taken atomically."""
        if self.frontier is None:
            raise PermissionError("the journal is open read-only")
        with self._lock:
            return self.frontier.size, self.frontier.root(), list(self.frontier.subtrees)

    def entries(self, after: int = 0, batch: int = 2000) -> Iterator[list[tuple[int, float, str]]]:
        """Yields (seq, time, changes) rows after `after`, in order, in batches."""
        cursor = self._db.execute("SELECT seq, time, changes FROM tx WHERE seq > ? ORDER BY seq", (after,))
        while rows := cursor.fetchmany(batch):
            yield rows

    def rows(self, after: int = 0, upto: int | None = None, where: str = "", batch: int = 2000
             ) -> Iterator[list[tuple[Any, ...]]]:
        """Yields whole rows in `FIELDS` order with seq in (after, upto], in batches.

        `where` is an extra SQL condition written by this package, never by a caller."""
        sql = self._select + " WHERE seq > ?" + ("" if upto is None else " AND seq <= ?") + (f" AND {where}" if where else "")
        cursor = self._db.execute(sql + " ORDER BY seq", (after,) if upto is None else (after, upto))
        while rows := cursor.fetchmany(batch):
            yield rows

    def row(self, seq: int) -> tuple[Any, ...] | None:
        return self._db.execute(self._select + " WHERE seq = ?", (seq,)).fetchone()

    def leaves(self, after: int = 0, upto: int | None = None, batch: int = 10_000) -> Iterator[list[bytes]]:
        """Yields the leaf hashes of the entries in (after, upto], in order.

        A row without a stored leaf hash (older, or written outside TraceKB)
        gets one computed from its content."""
        if not self._has_leaf:
            for rows in self.rows(after, upto, batch=batch):
                yield [leaf_hash(canonical(r)) for r in rows]
            return
        sql = self._select.replace(" FROM tx", ", leaf FROM tx") + " WHERE seq > ?" + ("" if upto is None else " AND seq <= ?")
        cursor = self._db.execute(sql + " ORDER BY seq", (after,) if upto is None else (after, upto))
        while rows := cursor.fetchmany(batch):
            yield [r[9] if isinstance(r[9], bytes) and len(r[9]) == 32 else leaf_hash(canonical(r[:9])) for r in rows]

    def inclusion_proofs(self, seqs: Iterable[int], size: int) -> list[list[bytes]]:
        """The audit path of each entry `seqs` (1-based) in the tree of the first `size` entries."""
        with self._tree_lock:
            if size > self._tree.size:
                self._tree.extend(b"".join(b"".join(batch) for batch in self.leaves(after=self._tree.size, upto=size)))
            return [self._tree.inclusion_proof(seq - 1, size) for seq in seqs]

    def mentioning(self, atoms: Iterable[str]) -> list[int]:
        """Seqs of the committed entries whose query or changes contain one of `atoms` as a quoted atom.

        Splitting at quotes finds every quoted atom of Prolog text among the pieces.  For
        IRIs (atoms with a colon) an index of them answers, built on the first call and then
        extended with the entries committed since, so an export's bundle does not read the
        whole journal again; other atoms are looked for by reading it."""
        wanted = set()
        for a in atoms:
            wanted.add(a)
            wanted.add(a.replace("\\", "\\\\").replace("'", "\\'"))
        if not wanted:
            return []
        if not all(":" in a for a in wanted):
            return [seq for seq, pieces in self._pieces(0, None) if not wanted.isdisjoint(pieces)]
        with self._mentions_lock:
            committed = self._committed()
            for seq, pieces in self._pieces(self._mentions_upto, committed):
                for piece in pieces:
                    if ":" in piece:
                        self._mentions.setdefault(piece, array("I")).append(seq)
            self._mentions_upto = max(self._mentions_upto, committed)
            found = set()
            for a in wanted:
                found.update(self._mentions.get(a, ()))
        return sorted(found)

    def _committed(self) -> int:
        """Entries committed so far: a writer's rows inside an open transaction are not yet."""
        if self.frontier is None:
            return self.count()
        with self._lock:
            return self.frontier.size

    def _pieces(self, after: int, upto: int | None) -> Iterator[tuple[int, set[str]]]:
        """(seq, the pieces of its query and changes between quotes) of the entries in (after, upto]."""
        sql = "SELECT seq, query, changes FROM tx WHERE seq > ?" + ("" if upto is None else " AND seq <= ?")
        cursor = self._db.execute(sql + " ORDER BY seq", (after,) if upto is None else (after, upto))
        while rows := cursor.fetchmany(5000):
            for seq, query, changes in rows:
                yield seq, set(changes.split("'")).union(query.split("'"))

    def close(self) -> None:
        with self._lock:
            self._db.close()
