"""The durable record: an append-only journal of transactions, in a `Store`.

One row per entry: sequence number, server UTC time, actor, role, operation,
reason, the query text (or the event's detail) and the concrete changes it
made (Prolog term text, see `kb_store:apply_changes/2`): `add(Polarity, S, P,
O, Since, Until)` for a fact added, `end(Polarity, S, P, O, Since, Until,
BelievedSince)` for a belief ended, which is its whole old value.  Replaying
the changes reproduces the store exactly; nothing re-runs `new_iri` or reads
the clock.  The rows live in the embedded SQLite journal (`tracekb.kb.trail.sqlite_store`,
the default) or in PostgreSQL (`tracekb.kb.trail.postgres`); this module is the same for both.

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
import threading
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from .checkpoints import load_frontier
from .mentions import MENTIONS_NAME, MentionIndex, key
from .merkle import Frontier, leaf_hash
from .sqlite_store import JOURNAL_NAME, SCHEMA, SqliteStore, connect_read_only  # noqa: F401 -- re-exported
from .store import Store, is_url, redact
from .tiles import TILES_NAME, ProofTree

FIELDS = ("seq", "time", "utc", "actor", "role", "op", "reason", "query", "changes")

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


def open_store(data_dir: Path, store: str | None = None, read_only: bool = False) -> Store:
    """The journal store of a data directory: the PostgreSQL database `store` names, or the
    embedded SQLite journal in `data_dir`.  FileNotFoundError when a read-only open finds no
    journal; `QueryError` (`existence_error`) when the data directory's journal was migrated."""
    if is_url(store):
        from .postgres import PostgresStore

        assert store is not None
        return PostgresStore(store, read_only=read_only)
    if store is not None:
        raise ValueError(f"--store must be a postgresql:// URL, not {redact(store)!r}")
    return SqliteStore(data_dir / JOURNAL_NAME, read_only=read_only)


class Journal:
    """Append-only transaction log in a `Store` (a path is the SQLite journal at that path).

    A writable journal keeps the Merkle tree's right edge (`frontier`): pass
    the frontier saved with the newest checkpoint and only the entries after
    it are read at open.
    """

    def __init__(self, store: Store | Path, read_only: bool = False, frontier: Frontier | None = None,
                 cache_dir: Path | None = None) -> None:
        """`cache_dir` (the data directory) keeps what the journal derives from its entries and
        would otherwise rebuild by reading them all: the tiles of the tree for proofs
        (`tracekb.kb.trail.tiles`) and the index of IRIs (`tracekb.kb.trail.mentions`)."""
        self.store: Store = SqliteStore(store, read_only) if isinstance(store, Path) else store
        self.read_only = read_only
        #: rows read from the store since the journal was opened (what a start costs)
        self.rows_read = 0
        if not read_only and isinstance(self.store, SqliteStore):
            self.store.add_columns(lambda rows: [leaf_hash(canonical(r)) for r in rows])
        columns = self.store.columns()
        self._select = _SELECT.format(role="role" if "role" in columns else "NULL")
        self._has_leaf = "leaf" in columns
        self._lock = threading.Lock()
        # The leaf hashes of a commit that failed: it may have committed all the same (the
        # connection to PostgreSQL broke after the server's commit), which `settle` finds out.
        self._in_doubt: list[bytes] | None = None
        self._cache_dir = cache_dir
        # The tree for proofs: a writer's follows its commits; a reader's is opened at its first proof.
        self._tree = ProofTree(self._packed_leaves, None if cache_dir is None else cache_dir / TILES_NAME)
        self._tree_open = False
        self._tree_lock = threading.Lock()
        self.frontier = None if read_only else self._frontier(frontier)
        if self.frontier is not None:
            self._tree.open(self.frontier, writer=True)
            self._tree_open = True
        # IRI -> the entries that mention it (see `mentioning`), opened at its first use
        self._mentions: MentionIndex | None = None
        self._mentions_lock = threading.Lock()

    def _query(self, sql: str, params: tuple[Any, ...], batch: int) -> Iterator[list[tuple[Any, ...]]]:
        """The store's rows of a query, counted in `rows_read`."""
        for rows in self.store.query(sql, params, batch):
            self.rows_read += len(rows)
            yield rows

    def _frontier(self, saved: Frontier | None) -> Frontier:
        """The tree's right edge: `saved` when it fits, extended by the later entries."""
        size = self.last()[0]  # seqs run 1..n without gaps (verification fails a journal that has one)
        frontier = saved if saved is not None and saved.size <= size else Frontier()
        for leaves in self.leaves(after=frontier.size):
            for leaf in leaves:
                frontier.append(leaf)
        return frontier

    def last(self) -> tuple[int, float]:
        """The newest sequence number and transaction time (0, 0.0 when empty)."""
        row = self.store.one("SELECT seq, time FROM tx ORDER BY seq DESC LIMIT 1")
        return (row[0], row[1]) if row else (0, 0.0)

    def count(self) -> int:
        row = self.store.one("SELECT count(*) FROM tx")
        return row[0] if row else 0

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
            try:
                self.store.insert(rows)
            except BaseException:
                self._in_doubt = leaves
                raise
            self._grow(leaves)

    def _grow(self, leaves: list[bytes]) -> None:
        """Adds committed entries' leaves to the frontier and the tree (caller holds the commit lock)."""
        assert self.frontier is not None
        for leaf in leaves:
            self.frontier.append(leaf)
        with self._tree_lock:
            self._tree.grow(leaves)

    def settle(self) -> list[tuple[int, float, str]]:
        """After a failed commit: the (seq, time, changes) of its entries when the store holds
        them all the same, now added to the tree; [] when it does not (or no commit failed).

        Only exactly the failed commit's entries are taken (by their leaf hashes): rows
        someone else wrote there are left for the next commit to fail on and `verify` to
        report.  The caller (the writer) reverted the entries in memory and applies them
        again.  Raises the store's error while it cannot be read."""
        if self._in_doubt is None:
            return []
        assert self.frontier is not None
        with self._lock:
            rows = [row for batch in self.rows(after=self.frontier.size) for row in batch]
            doubted, self._in_doubt = self._in_doubt, None
            if not rows or [leaf_hash(canonical(r)) for r in rows] != doubted:
                return []
            self._grow(doubted)
            return [(r[0], r[1], r[8]) for r in rows]

    def tree_head(self) -> tuple[int, bytes, list[bytes]]:
        """(size, root, frontier subtrees) of the committed entries, taken atomically."""
        if self.frontier is None:
            raise PermissionError("the journal is open read-only")
        with self._lock:
            return self.frontier.size, self.frontier.root(), list(self.frontier.subtrees)

    def entries(self, after: int = 0, batch: int = 2000) -> Iterator[list[tuple[int, float, str]]]:
        """Yields (seq, time, changes) rows after `after`, in order, in batches."""
        yield from self._query("SELECT seq, time, changes FROM tx WHERE seq > ? ORDER BY seq", (after,), batch)

    def rows(self, after: int = 0, upto: int | None = None, where: str = "", batch: int = 2000
             ) -> Iterator[list[tuple[Any, ...]]]:
        """Yields whole rows in `FIELDS` order with seq in (after, upto], in batches.

        `where` is an extra SQL condition written by this package, never by a caller."""
        sql = self._select + " WHERE seq > ?" + ("" if upto is None else " AND seq <= ?") + (f" AND {where}" if where else "")
        yield from self._query(sql + " ORDER BY seq", (after,) if upto is None else (after, upto), batch)

    def stored(self, after: int = 0, upto: int | None = None, batch: int = 200
               ) -> Iterator[list[tuple[tuple[Any, ...], bytes | None]]]:
        """Yields (whole row in `FIELDS` order, its stored leaf hash) with seq in (after, upto], in
        order, in batches: what a follower checks before it applies them.  The leaf is None when the
        journal has no leaf column (an older one), b"" when the row's is missing or malformed.
        A few hundred a batch, as recovery's replay reads them: the whole row is needed (its leaf is
        checked against it), and an entry can be a tell of a thousand facts."""
        if not self._has_leaf:
            for rows in self.rows(after, upto, batch=batch):
                yield [(r, None) for r in rows]
            return
        sql = self._select.replace(" FROM tx", ", leaf FROM tx") + " WHERE seq > ?" + ("" if upto is None else " AND seq <= ?")
        for rows in self.store.query(sql + " ORDER BY seq", (after,) if upto is None else (after, upto), batch):
            yield [(r[:9], _stored_leaf(r[9]) or b"") for r in rows]

    def row(self, seq: int) -> tuple[Any, ...] | None:
        return self.store.one(self._select + " WHERE seq = ?", (seq,))

    def leaves(self, after: int = 0, upto: int | None = None, batch: int = 10_000) -> Iterator[list[bytes]]:
        """Yields the leaf hashes of the entries in (after, upto], in order.

        A row without a stored leaf hash (older, or written outside TraceKB)
        gets one computed from its content.  Only the leaves are read otherwise: an entry's
        query and changes can be large (a tell of a thousand facts), and the tail of the tree
        read at each start must not pull them into memory."""
        if not self._has_leaf:
            for rows in self.rows(after, upto, batch=batch):
                yield [leaf_hash(canonical(r)) for r in rows]
            return
        sql = "SELECT seq, leaf FROM tx WHERE seq > ?" + ("" if upto is None else " AND seq <= ?")
        for rows in self._query(sql + " ORDER BY seq", (after,) if upto is None else (after, upto), batch):
            yield [_stored_leaf(leaf) or self._leaf_of_row(seq) for seq, leaf in rows]

    def _leaf_of_row(self, seq: int) -> bytes:
        """The leaf hash computed from entry `seq`'s content (its stored one is missing or malformed)."""
        row = self.row(seq)
        assert row is not None
        return leaf_hash(canonical(row))

    def inclusion_proofs(self, seqs: Iterable[int], size: int) -> list[list[bytes]]:
        """The audit path of each entry `seqs` (1-based) in the tree of the first `size` entries.

        From the kept tiles (`tracekb.kb.trail.tiles`): a proof reads at most two tiles of leaves."""
        with self._tree_lock:
            if not self._tree_open:
                self._tree.open(load_frontier(self.store.notes), writer=False)
                self._tree_open = True
            return self._tree.inclusion_proofs([seq - 1 for seq in seqs], size)

    def _packed_leaves(self, after: int, upto: int) -> bytes:
        """The leaf hashes of the entries in (after, upto], packed."""
        return b"".join(b"".join(batch) for batch in self.leaves(after=after, upto=upto)) if upto > after else b""

    def mentioning(self, atoms: Iterable[str]) -> list[int]:
        """Seqs of the committed entries whose query or changes contain one of `atoms` as a quoted atom.

        Splitting at quotes finds every quoted atom of Prolog text among the pieces.  For
        IRIs (atoms with a colon) the index of them (`tracekb.kb.trail.mentions`) answers for
        the entries it covers, after a writer has extended it with the entries committed
        since; the others are read.  Other atoms are looked for by reading the whole journal."""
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
            index = self._mention_index(committed)
            covered = min(index.seq, committed)
            candidates = sorted(seq for seq in index.seqs(key(a) for a in wanted) if seq <= covered)
        found = [seq for seq, pieces in self._pieces_of(candidates) if not wanted.isdisjoint(pieces)]
        found += [seq for seq, pieces in self._pieces(covered, committed) if not wanted.isdisjoint(pieces)]
        return found

    def index_mentions(self) -> int:
        """Extends a writer's index of IRIs with the entries committed since it was last; the
        number of entries indexed (the checkpoint thread calls it, so that a start finds the
        index nearly whole)."""
        with self._mentions_lock:
            before = self._mentions.seq if self._mentions is not None else 0
            index = self._mention_index(self._committed())
            return index.seq - before

    def _mention_index(self, committed: int) -> MentionIndex:
        """The index of IRIs, opened and checked against the journal at first use, and extended
        to `committed` when this journal may (caller holds the mentions lock)."""
        index = self._mentions
        if index is None:
            path = None if self._cache_dir is None else self._cache_dir / MENTIONS_NAME
            if path is not None and self.read_only and not path.exists():
                path = None  # a reader keeps its own index in memory
            index = MentionIndex(path, writable=not self.read_only)
            index.open()
            if not index.usable:  # a reader that cannot read the file keeps its own index
                index = MentionIndex(None, writable=True)
                index.open()
            self._mentions = index
            if index.seq and (index.seq > committed or index.leaf != self._leaf(index.seq)):
                index.restart()  # another journal's (or a restored one's)
        elif not index.writable:
            index.refresh()
        if index.writable and index.seq < committed:
            for seq, mentions in self._mentions_after(index.seq, committed):
                index.add(mentions, seq, self._leaf(seq))
        return index

    def _mentions_after(self, after: int, upto: int, batch: int = 50_000
                        ) -> Iterator[tuple[int, list[tuple[int, int]]]]:
        """(last seq, its (key, seq) rows) for the entries in (after, upto], about `batch` rows at a time."""
        mentions: list[tuple[int, int]] = []
        keys: dict[str, int] = {}  # an IRI's key, computed once a batch: predicates and classes recur
        last = yielded = after
        for seq, pieces in self._pieces(after, upto):
            for piece in pieces:
                if ":" in piece:
                    k = keys.get(piece)
                    if k is None:
                        k = keys[piece] = key(piece)
                    mentions.append((k, seq))
            last = seq
            if len(mentions) >= batch:
                yield last, mentions
                mentions, keys, yielded = [], {}, last
        if last > yielded:
            yield last, mentions

    def _leaf(self, seq: int) -> bytes | None:
        """The leaf hash of entry `seq`, None when there is none."""
        for leaves in self.leaves(after=seq - 1, upto=seq):
            return leaves[0] if leaves else None
        return None

    def _committed(self) -> int:
        """Entries committed so far: a writer's rows inside an open transaction are not yet."""
        if self.frontier is None:
            return self.last()[0]
        with self._lock:
            return self.frontier.size

    def _pieces(self, after: int, upto: int | None) -> Iterator[tuple[int, set[str]]]:
        """(seq, the pieces of its query and changes between quotes) of the entries in (after, upto]."""
        sql = "SELECT seq, query, changes FROM tx WHERE seq > ?" + ("" if upto is None else " AND seq <= ?")
        # a few hundred entries a batch: one can hold a tell of a thousand facts
        for rows in self._query(sql + " ORDER BY seq", (after,) if upto is None else (after, upto), 200):
            for seq, query, changes in rows:
                yield seq, set(changes.split("'")).union(query.split("'"))

    def _pieces_of(self, seqs: list[int]) -> Iterator[tuple[int, set[str]]]:
        """(seq, pieces) of the entries `seqs`, read in chunks."""
        for start in range(0, len(seqs), 500):
            chunk = seqs[start:start + 500]
            sql = f"SELECT seq, query, changes FROM tx WHERE seq IN ({','.join('?' * len(chunk))}) ORDER BY seq"
            for rows in self._query(sql, tuple(chunk), 500):
                for seq, query, changes in rows:
                    yield seq, set(changes.split("'")).union(query.split("'"))

    def close(self) -> None:
        with self._lock:
            self.store.close()
        with self._mentions_lock:
            if self._mentions is not None:
                self._mentions.close()


def _stored_leaf(value: Any) -> bytes | None:
    """A stored leaf hash as bytes (PostgreSQL may hand a memoryview), None when it is not one."""
    if isinstance(value, memoryview):
        value = value.tobytes()
    return value if isinstance(value, bytes) and len(value) == 32 else None
