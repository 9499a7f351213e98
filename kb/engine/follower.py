"""Following a journal another process writes: a read-only knowledge base kept up to date.

A read-only `KnowledgeBase` opens as recovery leaves it (the snapshot, then the journal's
entries after it).  `Follower.catch_up` then applies every entry committed since, in order,
with recovery's `replay`: each batch in one request, under the knowledge base's commit lock
and the bridge held, so an ask sees whole entries and never half a batch.  The writer is not
involved; it only has to commit (and, on PostgreSQL, NOTIFY: `tracekb.service.replica`).

What it applies, it checks first:

- each entry's stored leaf hash against its content (`canonical`), and that no seq is missing;
- that the entry at its position is still the one it applied (a journal rolled back under it,
  by a restore or a failover to a standby that lacked the newest commits, is not followed on);
- each checkpoint signed since its start, by the data directory's `audit.pub` (a copy of the
  primary's: a key read from the database would vouch for nothing), and its root against the
  tree of the entries it has followed.

Its tree starts at its first catch-up: at the newest checkpoint not ahead of the store whose
signature verifies and whose saved right edge has that root (else at the empty tree: SQLite
keeps the right edge of the newest checkpoint only), extended with the entries up to the
store's position, checked as above.  The entries
before that checkpoint are `tracekb verify`'s to check.  A writer signs a checkpoint before its
next commit, so once a batch is read every checkpoint below its last entry exists; the one at
exactly that entry may come later and is checked at the next catch-up against the root kept.

A mismatch raises `IntegrityError` naming the entry, applies nothing of its batch, and stops
following for good: each later `catch_up` raises it again.
"""

from __future__ import annotations

import logging
import sqlite3
import threading
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from tracekb.kb.errors import CheckpointError, IntegrityError, QueryError
from tracekb.kb.trail.checkpoints import load_frontier, open_note, public_key_of
from tracekb.kb.trail.journal import Journal, canonical
from tracekb.kb.trail.merkle import Frontier, leaf_hash

from . import recovery

if TYPE_CHECKING:
    from .knowledge_base import KnowledgeBase

log = logging.getLogger("tracekb.kb")

Batch = list[tuple[tuple[Any, ...], bytes | None]]


@dataclass(frozen=True)
class Lag:
    """How far a follower is behind: its position, the journal's newest entry (`head`), the
    entries between, and the seconds since the oldest of them was committed (0 when none)."""

    position: int
    head: int
    entries: int
    seconds: float


class Follower:
    """The follow state of the read-only knowledge base `kb` (see the module docstring)."""

    def __init__(self, kb: KnowledgeBase) -> None:
        self._kb = kb
        self._lock = threading.Lock()
        #: the tree of the entries 1..position, once the first catch-up built it
        self._frontier: Frontier | None = None
        self._public_key = b""
        #: every checkpoint of this size or smaller is checked, or older than the start
        self._checked = 0
        #: the leaf hash of the entry at the position, as applied (None at position 0)
        self._last_leaf: bytes | None = None
        #: the first integrity failure: following stopped there
        self.failure: IntegrityError | None = None

    def catch_up(self) -> int:
        """Applies, in order and checked, every entry after the position; the new position.

        `IntegrityError` when the journal does not verify (then always); `QueryError`
        `system_error` when the store cannot be read (the next call tries again)."""
        kb = self._kb
        with self._lock:
            if self.failure is not None:
                raise self.failure
            journal = kb._journal
            if journal is None:
                return kb.tx
            try:
                journal.store.latest()
                if self._frontier is None:
                    self._frontier = self._start(journal)
                else:
                    self._check_unchanged(journal)
                read = False
                for batch in journal.stored(after=kb.tx):
                    read = True
                    frontier = self._check(journal, self._frontier, batch)
                    self._apply(batch)
                    self._frontier = frontier
                    self._last_leaf = leaf_hash(canonical(batch[-1][0]))
                    kb._snapshot_followed()  # its own snapshot, when it keeps one and enough changed
                if not read:
                    self._check(journal, self._frontier, [])
            except IntegrityError as exc:
                self.failure = exc
                log.error("journal integrity: %s; following stopped", exc.message)
                raise
            except (OSError, sqlite3.Error) as exc:
                raise QueryError("system_error", f"cannot read the journal: {exc}") from None
            return kb.tx

    def applied_leaf(self) -> bytes | None:
        """The leaf hash of the entry at the position as it was applied, once the first catch-up
        ran (None before, or at position 0)."""
        return self._last_leaf if self._frontier is not None else None

    def lag(self) -> Lag:
        """How far the store is behind the journal now (two reads of the journal)."""
        kb = self._kb
        journal = kb._journal
        if journal is None:
            return Lag(kb.tx, kb.tx, 0, 0.0)
        try:
            head, _ = journal.last()
            position = kb.tx
            behind = journal.row(position + 1) if head > position else None
        except (OSError, sqlite3.Error) as exc:
            raise QueryError("system_error", f"cannot read the journal: {exc}") from None
        seconds = max(0.0, time.time() - behind[1]) if behind is not None else 0.0
        return Lag(position, max(head, position), max(0, head - position), seconds)

    # -- the tree ----------------------------------------------------------------

    def _start(self, journal: Journal) -> Frontier:
        """The tree at the position: from the newest verified checkpoint, or from the empty tree."""
        kb = self._kb
        assert kb.data_dir is not None
        try:
            self._public_key = public_key_of(kb.data_dir)
        except CheckpointError as exc:
            raise QueryError("existence_error", f"a follower checks the checkpoints with the primary's audit.pub, "
                                                f"copied into its data directory: {exc}") from None
        notes = journal.store.notes
        frontier = Frontier()
        saved = load_frontier(notes, upto=kb.tx)  # its root is the one its note records
        if saved is not None and saved.size <= kb.tx:
            try:
                open_note(notes.read(saved.size), self._public_key)
                frontier = saved
            except (CheckpointError, UnicodeDecodeError):
                pass  # checked from the empty tree on instead
        self._checked = frontier.size
        for batch in journal.stored(after=frontier.size, upto=kb.tx):
            frontier = self._check(journal, frontier, batch)
        if frontier.size != kb.tx:
            raise IntegrityError(kb.tx, f"the journal ends at {frontier.size}, below the {kb.tx} entries "
                                        f"this store holds")
        self._last_leaf = recovery.leaf_at(journal, kb.tx)
        return frontier

    def _check_unchanged(self, journal: Journal) -> None:
        """The entry at the position is still the one applied: a journal rolled back (a restore to
        an earlier time, a failover to a standby that lacked the newest commits) and written on
        would otherwise be followed from a seq whose predecessors differ from those applied."""
        position = self._kb.tx
        if position == 0 or recovery.leaf_at(journal, position) == self._last_leaf:
            return
        raise IntegrityError(position, f"entry {position} is no longer the one this store applied: the journal "
                                       f"was rolled back or rewritten (a restore, or a failover to a standby "
                                       f"that lacked it); start the replica afresh")

    def _check(self, journal: Journal, frontier: Frontier, batch: Batch) -> Frontier:
        """The tree extended by `batch`, each entry and each checkpoint in its range checked;
        `frontier` itself is left as it was."""
        notes = journal.store.notes
        # Listed after the batch was read; only those above what is checked, and only when there are.
        sizes = notes.sizes(after=self._checked) if notes.newest() > self._checked else []
        start = frontier.size
        tree = Frontier(frontier.size, list(frontier.subtrees))
        if start in sizes:
            self._check_note(notes, start, tree.root())
        end = start
        for row, stored in batch:
            seq = row[0]
            if seq != tree.size + 1:
                raise IntegrityError(tree.size + 1, f"entry {tree.size + 1} is missing: the journal goes on at {seq}")
            leaf = leaf_hash(canonical(row))
            if stored is not None and stored != leaf:
                raise IntegrityError(seq, f"entry {seq} does not match its stored leaf hash: its content was "
                                          f"changed after it was committed")
            tree.append(leaf)
            end = seq
            if seq in sizes:
                self._check_note(notes, seq, tree.root())
        # The checkpoint at `end` itself may not be written yet: the next call checks it.
        self._checked = end if end in sizes else max(self._checked, end - 1)
        return tree

    def _check_note(self, notes: Any, size: int, root: bytes) -> None:
        name = notes.name(size)
        try:
            checkpoint = open_note(notes.read(size), self._public_key)
        except (CheckpointError, UnicodeDecodeError) as exc:
            raise IntegrityError(size, f"checkpoint {name} does not verify: {exc}") from None
        if checkpoint.size != size or checkpoint.root != root:
            raise IntegrityError(size, f"checkpoint {name} signs another tree than the entries 1 to {size} "
                                       f"the follower read")
        self._checked = max(self._checked, size)

    # -- applying ----------------------------------------------------------------

    def _apply(self, batch: Batch) -> None:
        """Replays `batch` in one request, as recovery does, and moves the position past it."""
        kb = self._kb
        rows = [(row[0], row[1], row[8]) for row, _ in batch]
        with kb._commit_lock, kb._bridge.exclusive():
            replayed = recovery.replay(kb._bridge, rows)
            kb._writer.seq = batch[-1][0][0]
            kb._writer.changes_since_snapshot += replayed
