"""Where the journal lives: the SQL-specific parts behind `Journal`, `Checkpoints` and `verify`.

A `Store` keeps the journal's rows (`tx`, the columns of `tracekb.kb.trail.journal.SCHEMA`)
and the checkpoint records (`Notes`).  Two exist: `SqliteStore`, the embedded default
(`<data_dir>/journal.sqlite` and the files in `<data_dir>/checkpoints/`), and `PostgresStore`
(`--store postgresql://...`: the tables `tx`, `checkpoint` and `writer` of one database).
Everything above them (canonical bytes, leaf hashes, the Merkle tree, signing, verification,
recovery) is the same code for both, so the two give the same tree for the same entries.

SQL text passed to a store is written by this package only, with `?` placeholders.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Iterator
from typing import Any, Protocol

#: The one file a migrated data directory keeps in place of its journal (`tracekb migrate`).
MIGRATED_NAME = "journal.migrated"

_PASSWORD = re.compile(r"(://[^:/@?#]*:)[^@/?#]*(@)")


def redact(url: str) -> str:
    """`url` with its password (`user:secret@`, `password=...`) replaced by `***`, for logs and errors."""
    url = _PASSWORD.sub(r"\1***\2", url)
    return re.sub(r"(password=)[^&\s]*", r"\1***", url)


def is_url(store: str | None) -> bool:
    """Whether `store` names a PostgreSQL database (`postgresql://` or `postgres://`)."""
    return store is not None and store.startswith(("postgresql://", "postgres://"))


class Notes(Protocol):
    """The checkpoint records of a journal and its writer's open mark.

    A record is a signed note and the tree's right edge at its size (JSON text, see
    `tracekb.kb.trail.checkpoints.load_frontier`), keyed by its tree size."""

    def name(self, size: int) -> str:
        """How messages call the record of `size` (`000000000012.note`)."""

    #: how many record sizes listing them has read so far (what the tests of bounded start-up count)
    listed: int

    def sizes(self, after: int = 0) -> list[int]:
        """The sizes of the records above `after`, ascending (every one by default: `verify`)."""

    def newest(self) -> int:
        """The size of the newest record, 0 when there is none, without listing the others."""

    def read(self, size: int) -> str:
        """The note of `size`; OSError (or UnicodeDecodeError) when it cannot be read."""

    def write(self, size: int, note: str, frontier: str | None) -> None:
        """Saves a record durably (replacing one of the same size); `frontier` None only for
        one older than the newest (a copied journal's)."""

    def frontier(self, upto: int | None = None) -> tuple[int, str] | None:
        """(size, frontier JSON) saved with the newest record (of at most `upto` entries), when
        there is one.  Only the newest record keeps one on SQLite, every record on PostgreSQL."""

    def left_open(self) -> bool:
        """Whether a writer has the journal open, or stopped without closing it."""

    def mark_open(self) -> None: ...

    def mark_closed(self) -> None: ...


class Store(Protocol):
    """The rows of one journal.  Reads yield batches of tuples; `insert` returns once durable."""

    #: how messages call it: a path, or a URL without its password
    name: str
    notes: Notes

    def columns(self) -> set[str]:
        """The columns table `tx` has (older SQLite journals lack `role` and `leaf`)."""

    def one(self, sql: str, params: tuple[Any, ...] = ()) -> tuple[Any, ...] | None:
        """The first row of a query."""

    def query(self, sql: str, params: tuple[Any, ...] = (), batch: int = 2000) -> Iterator[list[tuple[Any, ...]]]:
        """The rows of a query, in batches (a large result is not held in memory at once)."""

    def latest(self) -> None:
        """Makes the next reads see every entry committed so far, also by a writer that started
        after this store was opened (a follower calls it before each catch-up)."""

    def insert(self, rows: list[tuple[Any, ...]]) -> None:
        """Commits rows (`seq, time, utc, actor, role, op, reason, query, changes, leaf`) in one
        transaction; returns only once they are durable."""

    def write(self, statements: list[tuple[str, list[tuple[Any, ...]]]]) -> None:
        """Runs each statement once per parameter tuple, all in one transaction; returns once it is
        durable.  For the derived tables (`tracekb.kb.trail.archive_table`), never for `tx`."""

    def load(self, batches: Iterable[list[tuple[Any, ...]]], notes: list[tuple[int, str, str | None]]) -> None:
        """Fills an empty store in one transaction: rows as `insert` takes them, and checkpoint
        records (size, note, frontier JSON).  A failure leaves it empty."""

    def close(self) -> None: ...
