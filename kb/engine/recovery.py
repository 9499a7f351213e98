"""Opening a data directory's journal and bringing the Prolog store up to its end."""

from __future__ import annotations

import json
import logging
import sqlite3
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from tracekb.kb.errors import QueryError
from tracekb.kb.trail.checkpoints import load_frontier
from tracekb.kb.trail.journal import Journal, canonical, open_store
from tracekb.kb.trail.merkle import leaf_hash

from . import protocol, snapshots
from .bridge import PrologBridge

log = logging.getLogger("tracekb.kb")


@dataclass(frozen=True)
class Recovered:
    """Where recovery left the store: the journal's last entry and time, the number of fact
    changes replayed from the journal (toward the next snapshot), the position of the snapshot
    it started from (0: none) and the number of journal entries it replayed after it."""

    seq: int
    last_time: float
    replayed: int
    snapshot: int = 0
    entries: int = 0


def open_journal(data_dir: Path, read_only: bool, store: str | None = None) -> Journal:
    """The journal of a data directory, in `store` (a PostgreSQL URL) or the embedded SQLite
    journal, checked against its saved frontier, its caches (tiles, IRI index) in the data
    directory; `existence_error` when it cannot be opened.  A writer's open reads only the
    entries after the newest checkpoint (and the last tile's)."""
    try:
        opened = open_store(data_dir, store, read_only)
    except (OSError, sqlite3.Error, ValueError) as exc:
        raise QueryError("existence_error", f"cannot open the journal in {data_dir}: {exc}") from None
    try:
        return Journal(opened, read_only=read_only, frontier=None if read_only else load_frontier(opened.notes),
                       cache_dir=data_dir)
    except (OSError, sqlite3.Error) as exc:
        opened.close()
        raise QueryError("existence_error", f"cannot open the journal in {data_dir}: {exc}") from None


def recover(bridge: PrologBridge, journal: Journal, snapshot_dirs: Sequence[Path],
            before_archive: Callable[[int, str], None] | None = None, trust_unrecorded: bool = True) -> Recovered:
    """Loads the newest usable snapshot of `snapshot_dirs`, then replays the entries after it.

    Usable: intact (its digest), not ahead of the journal, and made after the entry the journal
    has at its position (the leaf hash recorded with it): a journal rolled back, restored or
    forked under a snapshot would otherwise be followed from a past it does not have.  A
    snapshot written before leaf hashes were recorded is used only when `trust_unrecorded` (a
    writer's own); none usable, the whole journal is replayed into an empty store.

    The snapshot holds the working set only (archived episodes are not in it), and the replay
    starts after it, so a start reads what is in memory and the entries since the snapshot,
    not the archived history.  `before_archive(seq, episode)` is called before an archive
    entry is replayed (the facts table is derived from the journal: it may write it again).
    `snapshot_dirs=()` replays the whole journal."""
    last_seq, last_time = journal.last()
    position = 0
    for snapshot in sorted(_usable(journal, snapshot_dirs, last_seq, trust_unrecorded),
                           key=lambda s: s.position or 0, reverse=True):
        position = snapshots.load(bridge, snapshot)
        if position > last_seq:  # an older digest file says no position: the snapshot's own counts
            position = 0
        if position:
            break
    if not position:
        bridge.request(protocol.clear())
    started_from = position
    replayed = entries = 0
    # The position is the last entry replayed: a read-only open may see entries that another
    # process's writer commits meanwhile, which its `catch_up` must not apply again.
    seq = position
    for rows in journal.entries(after=position, batch=200):  # an entry can be a tell of 1000 facts
        start = 0
        for i, (entry_seq, _, changes) in enumerate(rows):
            if before_archive is not None and changes.startswith("[archive("):
                replayed += replay(bridge, rows[start:i])
                start = i
                entry = journal.row(entry_seq)
                before_archive(entry_seq, json.loads(entry[7])["episode"] if entry else "")
        replayed += replay(bridge, rows[start:])
        entries += len(rows)
        seq, last_time = rows[-1][0], max(last_time, rows[-1][1])
    return Recovered(seq, last_time, replayed, started_from, entries)


def leaf_at(journal: Journal, seq: int) -> bytes | None:
    """The leaf hash of entry `seq`'s content now (None for 0, or when the journal has no such entry)."""
    if seq <= 0:
        return None
    rows = [row for batch in journal.stored(after=seq - 1, upto=seq) for row, _ in batch]
    return leaf_hash(canonical(rows[0])) if rows else None


def _usable(journal: Journal, directories: Sequence[Path], last_seq: int,
            trust_unrecorded: bool) -> list[snapshots.Saved]:
    """The intact snapshots of `directories` that fit the journal (see `recover`)."""
    usable = []
    for directory in directories:
        snapshot = snapshots.saved(directory)
        if snapshot is None:
            continue
        if snapshot.position is None or (snapshot.leaf is None and snapshot.position > 0):
            if trust_unrecorded:
                usable.append(snapshot)
            continue
        if snapshot.position <= last_seq and leaf_at(journal, snapshot.position) == snapshot.leaf:
            usable.append(snapshot)
        else:
            log.warning("the snapshot in %s was made at entry %d, which the journal no longer has as it was: "
                        "not used", directory, snapshot.position)
    return usable


def replay(bridge: PrologBridge, rows: list[tuple[int, float, str]]) -> int:
    """Applies journal rows (seq, time, changes) in Prolog in one request; the number of
    changes.  A start's replay and a follower's (`follower.Follower`) are this one."""
    if not rows:
        return 0
    reply = bridge.request(protocol.replay(), protocol.replay_payload((t, changes) for _, t, changes in rows))
    if "error" in reply:
        raise QueryError(reply["error"]["type"], reply["error"]["message"])
    return int(reply["replayed"])
