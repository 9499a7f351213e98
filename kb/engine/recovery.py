"""Opening a data directory's journal and bringing the Prolog store up to its end."""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from tracekb.kb.errors import QueryError
from tracekb.kb.trail.checkpoints import load_frontier
from tracekb.kb.trail.journal import Journal, open_store

from . import protocol, snapshots
from .bridge import PrologBridge


@dataclass(frozen=True)
class Recovered:
    """Where recovery left the store: the journal's last entry and time, and the number of
    fact changes replayed from the journal (toward the next snapshot)."""

    seq: int
    last_time: float
    replayed: int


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


def recover(bridge: PrologBridge, journal: Journal, data_dir: Path,
            before_archive: Callable[[int, str], None] | None = None, snapshot: bool = True) -> Recovered:
    """Loads the snapshot, if intact and not ahead of the journal, then replays the entries after it.

    The snapshot holds the working set only (archived episodes are not in it), and the replay
    starts after it, so a start reads what is in memory and the entries since the snapshot,
    not the archived history.  `before_archive(seq, episode)` is called before an archive
    entry is replayed (the facts table is derived from the journal: it may write it again).
    `snapshot=False` replays the whole journal into an empty store."""
    if snapshot:
        position = snapshots.load(bridge, data_dir)
    else:
        bridge.request(protocol.clear())
        position = 0
    last_seq, last_time = journal.last()
    if position > last_seq:
        # A snapshot ahead of the journal cannot be trusted: rebuild.
        bridge.request(protocol.clear())
        position = 0
    replayed = 0
    # The position is the last entry replayed: a read-only open may see entries that another
    # process's writer commits meanwhile, which its `catch_up` must not apply again.
    seq = position
    for rows in journal.entries(after=position, batch=200):  # an entry can be a tell of 1000 facts
        start = 0
        for i, (entry_seq, _, changes) in enumerate(rows):
            if before_archive is not None and changes.startswith("[archive("):
                replayed += _replay(bridge, rows[start:i])
                start = i
                entry = journal.row(entry_seq)
                before_archive(entry_seq, json.loads(entry[7])["episode"] if entry else "")
        replayed += _replay(bridge, rows[start:])
        seq, last_time = rows[-1][0], max(last_time, rows[-1][1])
    return Recovered(seq, last_time, replayed)


def _replay(bridge: PrologBridge, rows: list[tuple[int, float, str]]) -> int:
    """Applies journal rows (seq, time, changes) in Prolog; the number of changes."""
    if not rows:
        return 0
    reply = bridge.request(protocol.replay(), protocol.replay_payload((t, changes) for _, t, changes in rows))
    if "error" in reply:
        raise QueryError(reply["error"]["type"], reply["error"]["message"])
    return int(reply["replayed"])
