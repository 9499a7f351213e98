"""Snapshots of the Prolog store, so that a start reads them instead of replaying the journal.

A snapshot is written by Prolog (`save_snapshot`), with the journal position it holds, and
a file beside it with its SHA-256 and, on a second line, that position and the leaf hash of
the journal entry at it (`Saved`).  A snapshot whose digest does not match is not loaded; one
whose entry is no longer the journal's (a journal rolled back, restored or forked under it) is
not either (`recovery.recover` checks).  A writer keeps its snapshot in its data directory; a
read-only store may keep its own in a cache directory (`KnowledgeBase(snapshot_cache=...)`),
since it writes nothing in a data directory it shares or copied.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from tracekb.kb.errors import QueryError
from tracekb.kb.files import fsync_path, make_private, sha256_file, write_durably

from . import protocol
from .bridge import PrologBridge

SNAPSHOT_NAME = "snapshot.kbs"
SNAPSHOT_DIGEST_NAME = "snapshot.kbs.sha256"


@dataclass(frozen=True)
class Saved:
    """An intact snapshot in `directory`: the journal position it holds and the leaf hash of the
    entry at that position when it was written (None: written before leaves were recorded)."""

    directory: Path
    position: int | None
    leaf: bytes | None


def save(bridge: PrologBridge, directory: Path, position: int, leaf: bytes | None) -> None:
    """Writes the store's snapshot at journal `position` (whose entry's leaf hash is `leaf`,
    None at 0) into `directory`, durably, with its digest file.

    The caller holds the commit lock, so no change lands between the store and `position`."""
    path = directory / SNAPSHOT_NAME
    # The snapshot holds what the journal holds: Prolog writes it to `<path>.tmp` and renames
    # that, so a temporary file made private first keeps its mode through both.
    make_private(path.with_name(path.name + ".tmp"))
    with bridge.exclusive():
        reply = bridge.request(protocol.save_snapshot(str(path), position))
    if "error" in reply:
        raise QueryError(reply["error"]["type"], reply["error"]["message"])
    fsync_path(path)
    at = f"{position} {leaf.hex() if leaf else '-'}"
    write_durably(directory / SNAPSHOT_DIGEST_NAME, f"{sha256_file(path)}\n{at}\n".encode())


def saved(directory: Path) -> Saved | None:
    """The snapshot in `directory` when it is intact (its SHA-256 matches the digest written with
    it), None otherwise (none, damaged, tampered with, unreadable)."""
    try:
        lines = (directory / SNAPSHOT_DIGEST_NAME).read_text().splitlines()
        if not lines or lines[0].strip() != sha256_file(directory / SNAPSHOT_NAME):
            return None
    except (OSError, UnicodeDecodeError):
        return None
    position, _, leaf = (lines[1] if len(lines) > 1 else "").partition(" ")
    try:
        return Saved(directory, int(position), None if leaf.strip() in ("", "-") else bytes.fromhex(leaf.strip()))
    except ValueError:
        return Saved(directory, None, None)  # an older digest file: the position is in the snapshot only


def load(bridge: PrologBridge, snapshot: Saved) -> int:
    """Loads `snapshot` into the store; the journal position it holds, 0 when it cannot be loaded
    or does not hold the position its digest file says (the store is then empty)."""
    reply = bridge.request(protocol.load_snapshot(str(snapshot.directory / SNAPSHOT_NAME)))
    if "error" in reply or snapshot.position not in (None, int(reply["position"])):
        bridge.request(protocol.clear())
        return 0
    return int(reply["position"])


def private_directory(path: Path) -> Path:
    """`path` created if missing and made readable by its owner only (mode 0700): a cache of
    snapshots holds what the journal holds."""
    path.mkdir(parents=True, exist_ok=True, mode=0o700)
    os.chmod(path, 0o700)
    return path
