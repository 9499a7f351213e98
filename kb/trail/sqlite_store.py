"""The embedded journal store: `<data_dir>/journal.sqlite` and the note files of `<data_dir>/checkpoints/`.

The database runs in WAL mode with `synchronous=FULL`, so a committed row survives a crash;
it and its `-wal` and `-shm` files have mode 0600.  A checkpoint record is two files, written
durably: `checkpoints/<size, 12 digits>.note`, and `checkpoints/frontier.json`, the tree's
right edge at the newest one; `checkpoints/writer.open` exists while a writer has the journal open.
"""

from __future__ import annotations

import json
import os
import re
import sqlite3
import threading
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from tracekb.kb.errors import QueryError
from tracekb.kb.files import make_private, write_durably

from .archive_table import SQLITE_SCHEMA as ARCHIVE_SCHEMA
from .store import MIGRATED_NAME

JOURNAL_NAME = "journal.sqlite"
DIRECTORY = "checkpoints"
FRONTIER_NAME = "frontier.json"
OPEN_MARKER = "writer.open"
NOTE_FILE = re.compile(r"^(\d{12})\.note$")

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

INSERT = ("INSERT INTO tx (seq, time, utc, actor, role, op, reason, query, changes, leaf) "
          "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)")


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


def refuse_migrated(data_dir: Path) -> None:
    """`existence_error` when `data_dir`'s journal was migrated (`tracekb migrate`): a journal
    started afresh beside it would fork the audit trail."""
    marker = data_dir / MIGRATED_NAME
    if marker.is_file():
        raise QueryError("existence_error", f"the journal of {data_dir} was migrated to "
                                            f"{marker.read_text().strip()}; give --store with that database")


class FileNotes:
    """Checkpoint records as files in a directory (the module docstring)."""

    def __init__(self, directory: Path, read_only: bool = False) -> None:
        self.directory = directory
        self.listed = 0
        if not read_only:
            directory.mkdir(exist_ok=True)

    def name(self, size: int) -> str:
        return f"{size:012d}.note"

    def sizes(self, after: int = 0) -> list[int]:
        # A directory is listed whole: callers that need only the newest ask `newest` first.
        files = note_files(self.directory)
        self.listed += len(files)
        return [size for size in (int(p.name[:12]) for p in files) if size > after]

    def newest(self) -> int:
        # The frontier file is written with the newest record, after it (a crash between the two
        # leaves the one before named: the next checkpoint replaces it).
        saved = self.frontier()
        if saved is not None and (self.directory / self.name(saved[0])).is_file():
            return saved[0]
        sizes = self.sizes()  # a directory from before the frontier file, or one damaged
        return sizes[-1] if sizes else 0

    def read(self, size: int) -> str:
        return (self.directory / self.name(size)).read_text(encoding="utf-8")

    def write(self, size: int, note: str, frontier: str | None) -> None:
        write_durably(self.directory / self.name(size), note.encode())
        if frontier is not None:
            write_durably(self.directory / FRONTIER_NAME, frontier.encode())

    def frontier(self, upto: int | None = None) -> tuple[int, str] | None:
        try:
            text = (self.directory / FRONTIER_NAME).read_text()
            size = int(json.loads(text)["size"])
        except (OSError, ValueError, KeyError, TypeError):
            return None
        return (size, text) if upto is None or size <= upto else None

    def left_open(self) -> bool:
        return (self.directory / OPEN_MARKER).exists()

    def mark_open(self) -> None:
        write_durably(self.directory / OPEN_MARKER, f"{os.getpid()}\n".encode())

    def mark_closed(self) -> None:
        (self.directory / OPEN_MARKER).unlink(missing_ok=True)


def note_files(directory: Path) -> list[Path]:
    """Checkpoint files in a directory, oldest (smallest tree) first."""
    if not directory.is_dir():
        return []
    return sorted(p for p in directory.iterdir() if NOTE_FILE.match(p.name))


class SqliteStore:
    """The journal in the SQLite file `path` (`<data_dir>/journal.sqlite`), its checkpoint
    records in `checkpoints/` beside it."""

    def __init__(self, path: Path, read_only: bool = False) -> None:
        self.path = path
        self.name = str(path)
        refuse_migrated(path.parent)
        self.notes = FileNotes(path.parent / DIRECTORY, read_only)
        self._lock = threading.Lock()
        if read_only:
            if not path.is_file():
                raise FileNotFoundError(f"no journal at {path}")
            # Read before the open: files that appear meanwhile only make `latest` open it again.
            self._immutable = not (Path(f"{path}-wal").exists() and Path(f"{path}-shm").exists())
            self._db = connect_read_only(path, check_same_thread=False)
            return
        self._immutable = False
        # The trail is as private as the key and the tokens.  SQLite creates the -wal and -shm
        # files with the database file's mode; older ones are tightened here too.
        make_private(path)
        for side in (path.with_name(path.name + "-wal"), path.with_name(path.name + "-shm")):
            if side.exists():
                make_private(side)
        self._db = sqlite3.connect(path, isolation_level=None, check_same_thread=False)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=FULL")
        self._db.executescript(SCHEMA + ARCHIVE_SCHEMA)

    def columns(self) -> set[str]:
        return {row[1] for row in self._db.execute("PRAGMA table_info(tx)")}

    def latest(self) -> None:
        """A reader opened while no writer ran read the file as it was (`immutable`); once a
        writer has it open (its `-wal` and `-shm` exist) the reader is opened again, and sees
        every entry that writer commits (`tracekb.kb.engine.follower`)."""
        if not self._immutable or not (Path(f"{self.path}-wal").exists() and Path(f"{self.path}-shm").exists()):
            return
        # The old connection is not closed here: a reader on another thread may still be in a
        # query on it; it closes when the last reference to it goes.
        self._db = connect_read_only(self.path, check_same_thread=False)
        self._immutable = False

    def add_columns(self, leaves: Any) -> None:
        """Adds the columns of older journals; `leaves(rows)` gives their rows' leaf hashes, once."""
        columns = self.columns()
        if "role" in columns and "leaf" in columns:
            return
        self._db.execute("BEGIN IMMEDIATE")
        try:
            if "role" not in columns:
                self._db.execute("ALTER TABLE tx ADD COLUMN role TEXT")
            if "leaf" not in columns:
                self._db.execute("ALTER TABLE tx ADD COLUMN leaf BLOB")
                rows = self._db.execute("SELECT seq, time, utc, actor, role, op, reason, query, changes "
                                        "FROM tx").fetchall()
                self._db.executemany("UPDATE tx SET leaf = ? WHERE seq = ?",
                                     [(leaf, r[0]) for leaf, r in zip(leaves(rows), rows)])
        except BaseException:
            self._db.execute("ROLLBACK")
            raise
        self._db.execute("COMMIT")

    def one(self, sql: str, params: tuple[Any, ...] = ()) -> tuple[Any, ...] | None:
        return self._db.execute(sql, params).fetchone()

    def query(self, sql: str, params: tuple[Any, ...] = (), batch: int = 2000) -> Iterator[list[tuple[Any, ...]]]:
        cursor = self._db.execute(sql, params)
        while rows := cursor.fetchmany(batch):
            yield rows

    def insert(self, rows: list[tuple[Any, ...]]) -> None:
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                self._db.executemany(INSERT, rows)
                self._db.execute("COMMIT")
            except BaseException:
                if self._db.in_transaction:
                    self._db.execute("ROLLBACK")
                raise

    def write(self, statements: list[tuple[str, list[tuple[Any, ...]]]]) -> None:
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                for sql, params in statements:
                    self._db.executemany(sql, params)
                self._db.execute("COMMIT")
            except BaseException:
                if self._db.in_transaction:
                    self._db.execute("ROLLBACK")
                raise

    def load(self, batches: Iterable[list[tuple[Any, ...]]], notes: list[tuple[int, str, str | None]]) -> None:
        """Rows in one transaction; the notes as files, before the rows (see `Notes`)."""
        for size, note, frontier in notes:
            self.notes.write(size, note, frontier)
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                for rows in batches:
                    self._db.executemany(INSERT, rows)
                self._db.execute("COMMIT")
            except BaseException:
                if self._db.in_transaction:
                    self._db.execute("ROLLBACK")
                raise

    def close(self) -> None:
        with self._lock:
            self._db.close()
