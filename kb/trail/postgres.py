"""The journal in PostgreSQL (`--store postgresql://...`), through psycopg 3 and its connection pool.

A commit also NOTIFYs `tracekb_tx` with its last seq, for replicas (`CHANNEL`).

Three tables in the database (in its current schema): `tx`, the journal's rows with the same
columns as the SQLite journal (`seq BIGINT`, `time DOUBLE PRECISION`, the texts, `leaf BYTEA`);
`checkpoint (size, note, frontier)`, each signed checkpoint with the tree's right edge at
its size; `writer (id, opened)`, one row while a writer has the journal open.  A commit returns
once PostgreSQL reports it committed, on a connection kept for commits (so reads never hold
one up), with `synchronous_commit=on` for TraceKB's sessions whatever the server's default:
it is on the server's disk (and on a synchronous standby's, where the server has one) before
a tell is acknowledged.

One writer per database: a writable store holds a session-level advisory lock on a
connection of its own; a second writer is refused.  After a failed commit the lock's session
is checked, and the lock taken again when a restarted server ended it.  Triggers refuse
UPDATE, DELETE and TRUNCATE on `tx` (defence in depth: `verify` finds an edit whether or not
they were bypassed).  Errors of the driver reach callers as `StoreError` (an OSError) with a
message that never holds the URL's password.
"""

from __future__ import annotations

import logging
import os
import socket
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from typing import Any

import psycopg
from psycopg_pool import ConnectionPool, PoolTimeout

from tracekb.kb.errors import QueryError

from .archive_table import POSTGRES_SCHEMA as ARCHIVE_SCHEMA
from .store import redact

log = logging.getLogger("tracekb.kb")

SCHEMA = (
    """CREATE TABLE IF NOT EXISTS tx (
        seq     BIGINT PRIMARY KEY,
        time    DOUBLE PRECISION NOT NULL,
        utc     TEXT NOT NULL,
        actor   TEXT NOT NULL,
        op      TEXT NOT NULL,
        reason  TEXT,
        query   TEXT NOT NULL,
        changes TEXT NOT NULL,
        role    TEXT,
        leaf    BYTEA)""",
    "CREATE TABLE IF NOT EXISTS checkpoint (size BIGINT PRIMARY KEY, note TEXT NOT NULL, frontier TEXT)",
    "CREATE TABLE IF NOT EXISTS writer (id INTEGER PRIMARY KEY CHECK (id = 1), opened TEXT NOT NULL)",
    # The journal is append-only in the database too: an UPDATE, DELETE or TRUNCATE of `tx` is
    # refused unless its triggers are disabled first (which takes the table's owner, and which
    # `verify` does not need: it detects the edit either way).
    """CREATE OR REPLACE FUNCTION tracekb_append_only() RETURNS trigger LANGUAGE plpgsql AS $$
    BEGIN
        RAISE EXCEPTION 'the TraceKB journal is append-only: % on tx refused', TG_OP
            USING ERRCODE = 'insufficient_privilege';
    END $$""",
    "DROP TRIGGER IF EXISTS tx_append_only ON tx",
    "DROP TRIGGER IF EXISTS tx_no_truncate ON tx",
    "CREATE TRIGGER tx_append_only BEFORE UPDATE OR DELETE ON tx FOR EACH ROW EXECUTE FUNCTION tracekb_append_only()",
    "CREATE TRIGGER tx_no_truncate BEFORE TRUNCATE ON tx FOR EACH STATEMENT EXECUTE FUNCTION tracekb_append_only()",
    *ARCHIVE_SCHEMA,
)
#: Whether SCHEMA is still to be run: a role that may only use the tables (not create them)
#: finds them all there and runs none of it.
INCOMPLETE = ("SELECT to_regclass('tx') IS NULL OR to_regclass('checkpoint') IS NULL OR to_regclass('writer') IS NULL "
              "OR to_regclass('facts') IS NULL OR to_regclass('archives') IS NULL "
              "OR NOT EXISTS (SELECT 1 FROM pg_trigger WHERE tgrelid = to_regclass('tx') AND tgname = 'tx_append_only')")
INSERT = ("INSERT INTO tx (seq, time, utc, actor, role, op, reason, query, changes, leaf) "
          "VALUES (%s, %s, %s, %s, %s, %s, %s, %s, %s, %s)")
_ROW = ", (%s, %s, %s, %s, %s, %s, %s, %s, %s, %s)"
#: The channel a commit NOTIFYs with its last seq, so replicas on this server wake at once
#: (`tracekb.service.replica`).  PostgreSQL delivers a notification only when its transaction
#: commits, so never for a failed commit.
CHANNEL = "tracekb_tx"
#: A commit of a few rows: one statement, its own transaction, which also notifies.
NOTIFYING = "WITH committed AS ({insert} RETURNING seq) SELECT pg_notify('" + CHANNEL + "', max(seq)::text) FROM committed"
#: Rows a commit sends as one INSERT statement (a statement is its own transaction: one round
#: trip); a larger group (a migration's batches) goes in a transaction of several.
ROWS_PER_STATEMENT = 1000
#: The advisory lock key of the one writer ("tracekb" in ASCII).
LOCK_KEY = 0x747261636B6562
#: Seconds a commit waits for a connection before it fails (then a tell gets 503).
TIMEOUT = 5.0


class StoreError(OSError):
    """PostgreSQL could not be reached or refused a statement (message without a password)."""


def _sql(text: str) -> str:
    """This package's SQL (`?` placeholders) in psycopg's paramstyle."""
    return text.replace("?", "%s")


class PostgresStore:
    """The journal in the PostgreSQL database `url` (see the module docstring)."""

    def __init__(self, url: str, read_only: bool = False) -> None:
        self.url = url
        self.name = redact(url)
        self.read_only = read_only
        options = "-c synchronous_commit=on" + (" -c default_transaction_read_only=on" if read_only else "")
        self._kwargs = {"autocommit": True, "options": options, "application_name": "tracekb",
                        "connect_timeout": int(TIMEOUT)}
        self._lock_conn: psycopg.Connection[Any] | None = None
        self._relock = False
        with self._errors("cannot open the journal"):
            if read_only:
                with psycopg.connect(url, **self._kwargs) as conn:  # fails fast, with the server's reason
                    if not conn.execute("SELECT to_regclass('tx') IS NOT NULL AND to_regclass('checkpoint') "
                                        "IS NOT NULL").fetchone()[0]:
                        raise FileNotFoundError(f"no journal in {self.name}")
            try:
                if not read_only:
                    self._take_lock()  # first: only the one writer creates the tables
                    assert self._lock_conn is not None
                    if self._lock_conn.execute(INCOMPLETE).fetchone()[0]:
                        with self._lock_conn.transaction():
                            for statement in SCHEMA:
                                self._lock_conn.execute(statement)
                # Reads (proofs, bundles, a scan for mentions) never hold up a commit: commits have
                # a connection of their own.
                self._pool = ConnectionPool(url, min_size=1, max_size=8, timeout=TIMEOUT, kwargs=self._kwargs,
                                            check=ConnectionPool.check_connection, name="tracekb-reads", open=True)
                self._commits = None if read_only else ConnectionPool(
                    url, min_size=1, max_size=1, timeout=TIMEOUT, kwargs=self._kwargs,
                    check=ConnectionPool.check_connection, name="tracekb-commits", open=True)
            except BaseException:
                if self._lock_conn is not None:  # a writer that did not open holds nothing
                    self._lock_conn.close()
                raise
        self.notes = TableNotes(self)

    @contextmanager
    def _errors(self, doing: str = "cannot read the journal in") -> Iterator[None]:
        """Driver errors as `StoreError`, worded without the URL's password."""
        try:
            yield
        except (psycopg.Error, PoolTimeout) as exc:
            text = str(exc).strip().replace("\n", " ")
            password = psycopg.conninfo.conninfo_to_dict(self.url).get("password") if "://" in self.url else None
            if password:
                text = text.replace(str(password), "***")
            raise StoreError(f"{doing} {self.name}: {text or type(exc).__name__}") from None

    def _ensure_lock(self) -> None:
        """After a failed commit: the lock is still held when its session still answers; else it is
        taken again (a restarted server ended the session), and a writer that took it meanwhile
        makes this a `StoreError`."""
        try:
            assert self._lock_conn is not None
            self._lock_conn.execute("SELECT 1")
            return
        except psycopg.Error:
            pass
        try:
            self._take_lock()
        except QueryError as exc:
            raise StoreError(f"cannot commit to {self.name}: {exc.message}") from None

    def _take_lock(self) -> None:
        """Holds the advisory lock of the one writer on a session of its own."""
        if self._lock_conn is not None:
            self._lock_conn.close()
            self._lock_conn = None
        conn = psycopg.connect(self.url, **self._kwargs)
        if not conn.execute("SELECT pg_try_advisory_lock(%s)", (LOCK_KEY,)).fetchone()[0]:
            conn.close()
            raise QueryError("permission_error", f"{self.name} is in use by another writer; stop it first, "
                                                 f"or use a read-only command (ask, report, verify, repl)")
        self._lock_conn = conn

    def columns(self) -> set[str]:
        return {row[0] for rows in self.query("SELECT column_name FROM information_schema.columns "
                                              "WHERE table_schema = current_schema() AND table_name = 'tx'")
                for row in rows}

    def latest(self) -> None:
        """Nothing to do: each read is a transaction of its own, which sees every commit before it."""

    def one(self, sql: str, params: tuple[Any, ...] = ()) -> tuple[Any, ...] | None:
        with self._errors(), self._pool.connection() as conn:
            return conn.execute(_sql(sql), params).fetchone()

    def query(self, sql: str, params: tuple[Any, ...] = (), batch: int = 2000) -> Iterator[list[tuple[Any, ...]]]:
        # A server-side cursor, so a scan of a million entries is not held in memory at once.
        with self._errors(), self._pool.connection() as conn, conn.transaction():
            with conn.cursor(name="tracekb_scan") as cursor:
                cursor.itersize = batch
                cursor.execute(_sql(sql), params)
                while rows := cursor.fetchmany(batch):
                    yield rows

    def execute(self, sql: str, params: tuple[Any, ...] = ()) -> None:
        """One statement of this package, committed."""
        with self._errors(), self._pool.connection() as conn:
            conn.execute(_sql(sql), params)

    def insert(self, rows: list[tuple[Any, ...]]) -> None:
        try:
            with self._errors("cannot commit to"):
                if self._relock:
                    self._ensure_lock()
                    self._relock = False
                assert self._commits is not None, "a read-only store commits nothing"
                with self._commits.connection() as conn:
                    if len(rows) <= ROWS_PER_STATEMENT:
                        conn.execute(NOTIFYING.format(insert=INSERT + _ROW * (len(rows) - 1)),
                                     [value for row in rows for value in row])
                    else:
                        with conn.transaction(), conn.cursor() as cursor:
                            cursor.executemany(INSERT, rows)
                            cursor.execute(f"SELECT pg_notify('{CHANNEL}', %s)", (str(rows[-1][0]),))
        except StoreError:
            self._relock = True  # the server may have restarted, and dropped the lock with the session
            raise

    def write(self, statements: list[tuple[str, list[tuple[Any, ...]]]]) -> None:
        assert self._commits is not None, "a read-only store writes nothing"
        with self._errors("cannot write to"), self._commits.connection() as conn, conn.transaction(), \
                conn.cursor() as cursor:
            for sql, params in statements:
                cursor.executemany(_sql(sql), params)

    def load(self, batches: Iterable[list[tuple[Any, ...]]], notes: list[tuple[int, str, str | None]]) -> None:
        with self._errors("cannot fill"), self._pool.connection() as conn, conn.transaction(), conn.cursor() as cursor:
            for rows in batches:
                cursor.executemany(INSERT, rows)
            cursor.executemany("INSERT INTO checkpoint (size, note, frontier) VALUES (%s, %s, %s)", notes)

    def discard(self) -> None:
        """Drops the tables (and the trigger function) of the journal a migration or restore just
        copied into an empty database and could not verify.  Only those call it; a failure to
        drop them (a role that may not) is logged, the copy then stays for the DBA."""
        assert self._lock_conn is not None, "a read-only store discards nothing"
        try:
            with self._errors("cannot drop the copy in"), self._lock_conn.transaction():
                self._lock_conn.execute("DROP TABLE IF EXISTS tx, checkpoint, writer, facts, archives")
                self._lock_conn.execute("DROP FUNCTION IF EXISTS tracekb_append_only()")
        except StoreError as exc:
            log.error("%s", exc)

    def close(self) -> None:
        self._pool.close()
        if self._commits is not None:
            self._commits.close()
        if self._lock_conn is not None:
            self._lock_conn.close()  # ends the session, which drops the advisory lock
            self._lock_conn = None


class TableNotes:
    """Checkpoint records in the `checkpoint` table, the open mark in `writer`."""

    def __init__(self, store: PostgresStore) -> None:
        self._store = store
        self.listed = 0

    def name(self, size: int) -> str:
        return f"{size:012d}.note"

    def sizes(self, after: int = 0) -> list[int]:
        sizes = [row[0] for rows in self._store.query("SELECT size FROM checkpoint WHERE size > ? ORDER BY size",
                                                      (after,)) for row in rows]
        self.listed += len(sizes)
        return sizes

    def newest(self) -> int:
        row = self._store.one("SELECT max(size) FROM checkpoint")  # the primary key's last entry
        return int(row[0]) if row and row[0] is not None else 0

    def read(self, size: int) -> str:
        row = self._store.one("SELECT note FROM checkpoint WHERE size = ?", (size,))
        if row is None:
            raise FileNotFoundError(f"no checkpoint of {size} entries in {self._store.name}")
        return row[0]

    def write(self, size: int, note: str, frontier: str | None) -> None:
        self._store.execute("INSERT INTO checkpoint (size, note, frontier) VALUES (?, ?, ?) ON CONFLICT (size) "
                            "DO UPDATE SET note = EXCLUDED.note, frontier = EXCLUDED.frontier", (size, note, frontier))

    def frontier(self, upto: int | None = None) -> tuple[int, str] | None:
        if upto is not None:
            row = self._store.one("SELECT size, frontier FROM checkpoint WHERE size <= ? AND frontier IS NOT NULL "
                                  "ORDER BY size DESC LIMIT 1", (upto,))
        else:
            row = self._store.one("SELECT size, frontier FROM checkpoint ORDER BY size DESC LIMIT 1")
        return (row[0], row[1]) if row and row[1] is not None else None

    def left_open(self) -> bool:
        return self._store.one("SELECT 1 FROM writer WHERE id = 1") is not None

    def mark_open(self) -> None:
        self._store.execute("INSERT INTO writer (id, opened) VALUES (1, ?) ON CONFLICT (id) DO UPDATE SET "
                            "opened = EXCLUDED.opened", (f"pid {os.getpid()} on {socket.gethostname()}",))

    def mark_closed(self) -> None:
        self._store.execute("DELETE FROM writer WHERE id = 1")
