"""A read-only knowledge base follows the journal another process writes (`KnowledgeBase.catch_up`).

Two real processes: a writer (`WRITER`, a child process with its own KnowledgeBase, told what
to do line by line on stdin) and the follower, this test process.  Over the embedded SQLite
journal in WAL mode and over a real PostgreSQL (tests/postgres.py).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import psycopg
import pytest

from tracekb.kb import KnowledgeBase, QueryError
from tracekb.kb.errors import IntegrityError

#: The writer process: one line in (`tell QUERY`, `checkpoint`, `close`), one JSON line out.
WRITER = r"""
import json, sys
from tracekb.kb import KnowledgeBase
data, store = sys.argv[1], (sys.argv[2] or None)
kb = KnowledgeBase(data_dir=data, store=store, checkpoint_every=3, checkpoint_interval=3600)
print(json.dumps({"tx": kb.tx}), flush=True)
for line in sys.stdin:
    command, _, argument = line.strip().partition(" ")
    if command == "tell":
        print(json.dumps(kb.tell(argument)), flush=True)
    elif command == "checkpoint":
        print(json.dumps(kb.checkpoint()), flush=True)
    elif command == "close":
        kb.close()
        print(json.dumps({"closed": True}), flush=True)
        break
"""

WITHIN = 120.0  # seconds a child process may take to start on a loaded machine


class Writer:
    """The writer process on `data` (journal in `store` when given)."""

    def __init__(self, data: Path, store: str | None) -> None:
        self.process = subprocess.Popen([sys.executable, "-c", WRITER, str(data), store or ""],
                                        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        self.opened = self._reply()

    def _reply(self) -> dict:
        assert self.process.stdout is not None
        line = self.process.stdout.readline()
        assert line, f"the writer exited {self.process.wait(WITHIN)}"
        return json.loads(line)

    def send(self, line: str) -> dict:
        assert self.process.stdin is not None
        self.process.stdin.write(line + "\n")
        self.process.stdin.flush()
        return self._reply()

    def tell(self, query: str) -> int:
        return self.send(f"tell {query}")["tx"]

    def close(self) -> None:
        if self.process.poll() is None:
            self.send("close")
            self.process.wait(WITHIN)


@pytest.fixture(params=["sqlite", "postgresql"])
def store(request: pytest.FixtureRequest) -> str | None:
    return request.getfixturevalue("pg_url") if request.param == "postgresql" else None


def test_a_follower_applies_what_another_process_commits(tmp_path: Path, store: str | None) -> None:
    data = tmp_path / "data"
    writer = Writer(data, store)
    try:
        assert writer.tell("triple(a, p, o)") == 1
        follower = KnowledgeBase(data_dir=data, store=store, read_only=True)
        try:
            assert follower.tx == 1 and follower.ask("triple(a, p, o)")["truth"] == "true"
            assert follower.catch_up() == 1, "nothing new"
            last = [writer.tell(f"triple(s{i}, p, o)") for i in range(7)][-1]
            assert follower.tx == 1, "nothing is applied before catch_up"
            assert follower.ask("triple(s6, p, o)")["truth"] != "true"
            assert follower.lag().entries == last - 1
            assert follower.catch_up() == last == follower.tx
            assert follower.ask("triple(s0, p, o), triple(s6, p, o)")["truth"] == "true"
            assert follower.lag().entries == 0 and follower.lag().seconds == 0.0
            untold = writer.send("tell triple(a, p, o)")  # a second tell of the same: no change
            assert untold["ok"]
            writer.send("checkpoint")
            assert follower.catch_up() == untold["tx"]
            with pytest.raises(QueryError, match="read-only"):
                follower.tell("triple(x, p, o)")
        finally:
            follower.close()
    finally:
        writer.close()


def test_a_follower_opened_before_the_writer_sees_it_once_it_runs(tmp_path: Path, store: str | None) -> None:
    """SQLite: the reader opened the closed journal as it was (immutable); a writer's later
    commits are seen all the same.  PostgreSQL: each read sees every commit before it."""
    data = tmp_path / "data"
    first = Writer(data, store)
    first_tx = first.tell("triple(a, p, o)")
    first.close()
    follower = KnowledgeBase(data_dir=data, store=store, read_only=True)
    try:
        assert follower.tx == first_tx
        again = Writer(data, store)
        try:
            told = again.tell("triple(b, p, o)")
            assert follower.catch_up() == told
            assert follower.ask("triple(a, p, o), triple(b, p, o)")["truth"] == "true"
        finally:
            again.close()
        assert follower.catch_up() >= told, "the writer's closing entries too, if any"
    finally:
        follower.close()


def test_a_writer_has_nothing_to_follow(tmp_path: Path) -> None:
    kb = KnowledgeBase(data_dir=tmp_path / "data")
    try:
        with pytest.raises(QueryError) as refused:
            kb.catch_up()
        assert refused.value.type == "permission_error"
    finally:
        kb.close()


def test_an_entry_changed_before_it_is_followed_stops_following(tmp_path: Path, pg_url: str) -> None:
    data = tmp_path / "data"
    writer = Writer(data, pg_url)
    try:
        writer.tell("triple(a, p, o)")
        follower = KnowledgeBase(data_dir=data, store=pg_url, read_only=True)
        try:
            start = follower.tx
            told = writer.tell("triple(b, p, o)")
            with psycopg.connect(pg_url, autocommit=True) as conn:
                conn.execute("ALTER TABLE tx DISABLE TRIGGER USER")  # what the owner can do first
                conn.execute("UPDATE tx SET changes = '[]' WHERE seq = %s", (told,))
            with pytest.raises(IntegrityError) as stopped:
                follower.catch_up()
            assert stopped.value.seq == told and f"entry {told} does not match its stored leaf hash" in str(stopped.value)
            assert follower.tx == start, "nothing of the batch was applied"
            assert follower.follow_failure == stopped.value.message
            with pytest.raises(IntegrityError):
                follower.catch_up()  # stopped for good
        finally:
            follower.close()
    finally:
        writer.close()


def test_a_checkpoint_that_does_not_verify_stops_following(tmp_path: Path, pg_url: str) -> None:
    data = tmp_path / "data"
    writer = Writer(data, pg_url)
    try:
        writer.tell("triple(a, p, o)")
        follower = KnowledgeBase(data_dir=data, store=pg_url, read_only=True)
        try:
            follower.catch_up()
            size = writer.send("checkpoint")["size"]
            with psycopg.connect(pg_url, autocommit=True) as conn:  # a note re-signed by no one
                conn.execute("UPDATE checkpoint SET note = replace(note, 'tracekb/', 'tracekc/') WHERE size = %s",
                             (size,))
            with pytest.raises(IntegrityError) as stopped:
                follower.catch_up()
            assert stopped.value.seq == size and f"checkpoint {size:012d}.note does not verify" in str(stopped.value)
        finally:
            follower.close()
    finally:
        writer.close()


def test_a_follower_needs_the_primarys_public_key(tmp_path: Path, pg_url: str) -> None:
    primary, replica = tmp_path / "primary", tmp_path / "replica"
    writer = Writer(primary, pg_url)
    try:
        writer.tell("triple(a, p, o)")
        replica.mkdir()
        follower = KnowledgeBase(data_dir=replica, store=pg_url, read_only=True)
        try:
            assert follower.ask("triple(a, p, o)")["truth"] == "true"
            with pytest.raises(QueryError, match="audit.pub") as refused:
                follower.catch_up()
            assert refused.value.type == "existence_error"
            (replica / "audit.pub").write_bytes((primary / "audit.pub").read_bytes())
            told = writer.tell("triple(b, p, o)")
            assert follower.catch_up() == told, "a commit PostgreSQL acknowledged is seen"
            assert follower.ask("triple(b, p, o)")["truth"] == "true"
        finally:
            follower.close()
    finally:
        writer.close()


def test_an_entry_changed_in_a_sqlite_journal_stops_following(tmp_path: Path) -> None:
    data = tmp_path / "data"
    writer = Writer(data, None)
    try:
        writer.tell("triple(a, p, o)")
        follower = KnowledgeBase(data_dir=data, read_only=True)
        try:
            told = writer.tell("triple(b, p, o)")
            # An editor beside the writer, in a process of its own: in this one SQLite shares the
            # follower's read-only view of the WAL index with every connection to the file.
            edit = (f"import sqlite3; db = sqlite3.connect({str(data / 'journal.sqlite')!r}); "
                    f"db.execute(\"UPDATE tx SET actor = 'mallory' WHERE seq = {told}\"); db.commit()")
            subprocess.run([sys.executable, "-c", edit], check=True, timeout=WITHIN)
            with pytest.raises(IntegrityError, match=f"entry {told} does not match its stored leaf hash"):
                follower.catch_up()
            assert follower.ask("triple(b, p, o)")["truth"] != "true"
        finally:
            follower.close()
    finally:
        writer.close()


def test_a_journal_rolled_back_under_a_follower_stops_it(tmp_path: Path, pg_url: str) -> None:
    """The entry at the follower's position is replaced, its leaf hash recomputed (as after a
    failover to a standby that lacked it, where the new primary wrote its own entry there): the
    next catch-up refuses to go on from a journal that is no longer the one it applied."""
    from tracekb.kb.trail.journal import canonical
    from tracekb.kb.trail.merkle import leaf_hash

    data = tmp_path / "data"
    writer = Writer(data, pg_url)
    try:
        writer.tell("triple(a, p, o)")
        follower = KnowledgeBase(data_dir=data, store=pg_url, read_only=True)
        try:
            position = follower.catch_up()
            with psycopg.connect(pg_url, autocommit=True) as conn:
                row = conn.execute("SELECT seq, time, utc, actor, role, op, reason, query, changes FROM tx "
                                   "WHERE seq = %s", (position,)).fetchone()
                other = (*row[:8], "[]")
                conn.execute("ALTER TABLE tx DISABLE TRIGGER USER")
                conn.execute("UPDATE tx SET changes = '[]', leaf = %s WHERE seq = %s",
                             (leaf_hash(canonical(other)), position))
            with pytest.raises(IntegrityError, match=f"entry {position} is no longer the one this store applied"):
                follower.catch_up()
        finally:
            follower.close()
    finally:
        writer.close()


def test_a_follower_reads_the_newest_checkpoint_and_lists_only_those_after_it(tmp_path: Path,
                                                                              store: str | None) -> None:
    data = tmp_path / "data"
    writer = Writer(data, store)  # a checkpoint every 3 entries
    try:
        for i in range(30):
            writer.tell(f"triple(s{i}, p, o)")
        writer.send("checkpoint")
        follower = KnowledgeBase(data_dir=data, store=store, read_only=True)
        try:
            notes = follower._journal.store.notes
            assert notes.listed == 0  # its start opened the newest alone
            assert len(notes.sizes()) >= 10
            notes.listed = 0
            writer.tell("triple(t0, p, o)")
            last = writer.tell("triple(t1, p, o)")
            assert follower.catch_up() == last
            newer = writer.send("checkpoint")["size"]
            if store is not None:  # PostgreSQL lists the range; a directory is listed whole
                assert notes.listed <= 2, "only the checkpoints after the position are listed"
            for i in range(6):
                writer.tell(f"triple(u{i}, p, o)")
            assert follower.catch_up() >= newer
            if store is not None:
                assert notes.listed <= 5
            assert follower.ask("triple(u5, p, o)")["truth"] == "true"
        finally:
            follower.close()
    finally:
        writer.close()
