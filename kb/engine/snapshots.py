"""Snapshots of the Prolog store, so that a start reads them instead of replaying the journal.

A snapshot is written by Prolog (`save_snapshot`), with the journal position it holds, and
a file of its SHA-256 beside it; a snapshot whose digest does not match is not loaded.
"""

from __future__ import annotations

from pathlib import Path

from tracekb.kb.errors import QueryError
from tracekb.kb.files import fsync_path, make_private, sha256_file, write_durably

from . import protocol
from .bridge import PrologBridge

SNAPSHOT_NAME = "snapshot.kbs"
SNAPSHOT_DIGEST_NAME = "snapshot.kbs.sha256"


def save(bridge: PrologBridge, data_dir: Path, position: int) -> None:
    """Writes the store's snapshot at journal `position`, durably, with its digest file.

    The caller holds the commit lock, so no change lands between the store and `position`."""
    path = data_dir / SNAPSHOT_NAME
    # The snapshot holds what the journal holds: Prolog writes it to `<path>.tmp` and renames
    # that, so a temporary file made private first keeps its mode through both.
    make_private(path.with_name(path.name + ".tmp"))
    with bridge.exclusive():
        reply = bridge.request(protocol.save_snapshot(str(path), position))
    if "error" in reply:
        raise QueryError(reply["error"]["type"], reply["error"]["message"])
    fsync_path(path)
    write_durably(data_dir / SNAPSHOT_DIGEST_NAME, (sha256_file(path) + "\n").encode())


def load(bridge: PrologBridge, data_dir: Path) -> int:
    """Loads the data directory's intact snapshot; the journal position it holds, 0 when
    there is none or it cannot be loaded (the store is then empty)."""
    snapshot = data_dir / SNAPSHOT_NAME
    if not (snapshot.is_file() and intact(data_dir)):
        return 0
    reply = bridge.request(protocol.load_snapshot(str(snapshot)))
    if "error" in reply:
        bridge.request(protocol.clear())
        return 0
    return int(reply["position"])


def intact(data_dir: Path) -> bool:
    """True when the snapshot's SHA-256 matches the digest written with it."""
    try:
        expected = (data_dir / SNAPSHOT_DIGEST_NAME).read_text().strip()
    except OSError:
        return False
    return expected == sha256_file(data_dir / SNAPSHOT_NAME)
