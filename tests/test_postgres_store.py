"""The journal in PostgreSQL (`--store postgresql://...`), against a real server (tests/postgres.py).

- the same entries give the same canonical bytes, leaf hashes and Merkle root as on SQLite;
- a knowledge base on PostgreSQL recovers from it, and `verify --store` checks it offline;
- one writer per database;
- tampering with the tables (a changed, removed or added row, a changed checkpoint) fails
  verification;
- `migrate` moves a SQLite journal over with the same root, after which the directory no
  longer opens without `--store`; `backup` and `restore` work against it;
- `tracekb serve --store`: SIGKILL during concurrent tells loses no acknowledged tell; a
  PostgreSQL restart while serving makes tells fail with 503 and then succeed again;
- the URL's password is in no error, log line or reply.
"""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import psycopg
import pytest
from server import Server, free_port

from tracekb.kb import KnowledgeBase, QueryError
from tracekb.kb.trail import audit
from tracekb.kb.trail.journal import Entry, Journal, open_store
from tracekb.kb.trail.postgres import PostgresStore
from tracekb.kb.trail.store import redact

TRACEKB = Path(sys.executable).with_name("tracekb")
ADMIN = "pg-admin-secret"
AUTH = {"Authorization": f"Bearer {ADMIN}"}

ENTRIES = [
    Entry(1, 1_700_000_000.000001, "robot", "project", None, "triple(a, p, o)", "[add(...)]", "controller"),
    Entry(2, 1_700_000_000.123457, "Prüferin ✓", "unproject", "wrong \"vial\"", "triple('http://x/a', p, 'it''s')", "[]"),
    Entry(3, 1_700_000_001.5, "tracekb", "clock_step", "backwards clock step", "detail\nwith newline", "[]", "system"),
]


def tracekb(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(TRACEKB), *args], capture_output=True, text=True, timeout=300, env=env)


def sql(url: str, statement: str, params: tuple = ()) -> list[tuple]:
    with psycopg.connect(url, autocommit=True) as conn:
        cursor = conn.execute(statement, params)
        return cursor.fetchall() if cursor.description else []


def filled(data: Path, url: str | None, tells: int = 5) -> KnowledgeBase:
    """A knowledge base on `data` (journal in `url`) with `tells` tells, still open."""
    kb = KnowledgeBase(data_dir=data, store=url, checkpoint_every=3)
    for i in range(tells):
        kb.tell(f"triple(s{i}, p, o)")
    return kb


# -- the same tree -----------------------------------------------------------------------


def test_the_same_entries_give_the_same_bytes_leaves_and_root(tmp_path: Path, pg_url: str) -> None:
    sqlite = Journal(tmp_path / "journal.sqlite")
    pg = Journal(open_store(tmp_path, pg_url))
    try:
        for journal in (sqlite, pg):
            journal.append(ENTRIES[:2])
            journal.append(ENTRIES[2:])
        assert pg.tree_head() == sqlite.tree_head()
        assert [r for b in pg.rows() for r in b] == [r for b in sqlite.rows() for r in b]
        assert list(pg.leaves()) == list(sqlite.leaves())
        assert pg.inclusion_proofs([1, 2, 3], 3) == sqlite.inclusion_proofs([1, 2, 3], 3)
        assert pg.mentioning(["http://x/a"]) == sqlite.mentioning(["http://x/a"]) == [2]
        assert pg.last() == sqlite.last() == (3, 1_700_000_001.5)
    finally:
        sqlite.close()
        pg.close()


@pytest.mark.parametrize("size", [1, 1000, 1001])
def test_a_commit_of_any_size_is_whole(tmp_path: Path, pg_url: str, size: int) -> None:
    """One INSERT statement up to ROWS_PER_STATEMENT rows, a transaction of several beyond."""
    entries = [Entry(seq, 1_700_000_000 + seq / 1000, "robot", "project", None, f"triple(s{seq}, p, o)", "[]")
               for seq in range(1, size + 1)]
    sqlite, pg = Journal(tmp_path / "journal.sqlite"), Journal(open_store(tmp_path, pg_url))
    try:
        sqlite.append(entries)
        pg.append(entries)
        assert pg.tree_head() == sqlite.tree_head() and pg.count() == size
        fresh = [Entry(size + seq, 1_800_000_000 + seq / 1000, "robot", "project", None, "x", "[]")
                 for seq in range(1, size + 1)]
        with pytest.raises(OSError, match="duplicate key"):
            pg.append([*fresh, entries[0]])  # the last row is refused: none of the others may stay
        assert pg.count() == size, "a refused commit adds nothing"
    finally:
        sqlite.close()
        pg.close()


def test_reads_in_progress_never_hold_up_a_commit(tmp_path: Path, pg_url: str) -> None:
    journal = Journal(open_store(tmp_path, pg_url))
    try:
        journal.append(ENTRIES[:1])
        readers = [journal.rows(batch=1) for _ in range(8)]  # the whole read pool, each mid-scan
        for reader in readers:
            assert next(reader)[0][0] == 1
        journal.append(ENTRIES[1:])  # a commit has a connection of its own
        assert journal.tree_head()[0] == 3
        for reader in readers:
            reader.close()
        assert journal.count() == 3
    finally:
        journal.close()


def test_a_knowledge_base_on_postgresql_recovers_and_verifies(tmp_path: Path, pg_url: str) -> None:
    data = tmp_path / "data"
    kb = filled(data, pg_url)
    root = kb.checkpoint()["root"]
    assert kb.integrity()["ok"]
    kb.close()
    assert not (data / "journal.sqlite").exists() and not (data / "checkpoints").exists()
    assert (data / "audit.key").is_file(), "the key stays in the data directory"
    assert sql(pg_url, "SELECT count(*) FROM tx")[0][0] == 5
    assert sql(pg_url, "SELECT count(*) FROM writer")[0][0] == 0, "closed cleanly"
    sizes = [s for (s,) in sql(pg_url, "SELECT size FROM checkpoint ORDER BY size")]
    assert sizes[-1] == 5

    again = KnowledgeBase(data_dir=data, store=pg_url)
    try:
        assert again.ask("triple(s4, p, o)")["truth"] == "true"
        assert again.tell("triple(s5, p, o)")["tx"] == 6
    finally:
        again.close()
    done = tracekb("verify", "--data", str(data), "--store", pg_url)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("ok: 6 entries, root ")
    assert root != done.stdout.split()[4], "a new entry, a new root"
    reader = KnowledgeBase(data_dir=data, store=pg_url, read_only=True)
    try:
        assert reader.ask("triple(s5, p, o)")["truth"] == "true"
        assert reader.inclusion_proof(2)["entries"][0]["seq"] == 2
        with pytest.raises(QueryError, match="read-only"):
            reader.tell("triple(x, p, o)")
    finally:
        reader.close()


def test_a_reason_no_journal_can_keep_is_refused_as_bad_input(tmp_path: Path, pg_url: str) -> None:
    kb = KnowledgeBase(data_dir=tmp_path / "data", store=pg_url)
    try:
        for reason, problem in (("a\x00b", "NUL character"), ("\ud800", "not Unicode")):
            with pytest.raises(QueryError) as refused:
                kb.tell("triple(a, p, o)", reason=reason)
            assert refused.value.type == "syntax_error" and problem in refused.value.message
        assert kb.tell("triple(a, p, o)", reason="fine")["tx"] == 1, "nothing was journaled before"
    finally:
        kb.close()


def test_a_commit_reported_failed_that_did_commit_is_applied_again(tmp_path: Path, pg_url: str) -> None:
    """The connection breaks after the server committed: the tell was refused, but the journal
    has it, so the next commit first applies it in memory too (memory never forks from the
    journal).  The break is injected after a real commit; it cannot be timed on a real socket."""
    from tracekb.kb.trail.postgres import StoreError

    data = tmp_path / "data"
    kb = KnowledgeBase(data_dir=data, store=pg_url)
    try:
        assert kb.tell("triple(a, p, o)")["tx"] == 1
        store = kb._journal.store
        commit = store.insert

        def reply_lost(rows: list) -> None:
            commit(rows)
            store.insert = commit
            raise StoreError("cannot commit to the journal: server closed the connection unexpectedly")

        store.insert = reply_lost
        with pytest.raises(QueryError) as failed:
            kb.tell("triple(b, p, o)")
        assert failed.value.type == "system_error"
        assert kb.ask("triple(b, p, o)")["truth"] != "true", "refused, so reverted in memory"
        assert sql(pg_url, "SELECT query FROM tx WHERE seq = 2")[0][0] == "triple(b, p, o)", "yet committed"
        assert kb.tell("triple(c, p, o)")["tx"] == 3, "entry 2 is b's: c follows it"
        assert kb.ask("triple(b, p, o)")["truth"] == "true", "the journal's entry 2 is applied again"
        assert kb.entry(4)["op"] == "journal_recovered"
    finally:
        kb.close()
    assert audit.verify_store(data, store=pg_url).ok
    again = KnowledgeBase(data_dir=data, store=pg_url)
    try:
        assert again.ask("triple(a, p, o), triple(b, p, o), triple(c, p, o)")["truth"] == "true"
    finally:
        again.close()


def test_one_writer_per_database(tmp_path: Path, pg_url: str) -> None:
    first = PostgresStore(pg_url)
    try:
        with pytest.raises(QueryError) as refused:
            PostgresStore(pg_url)
        assert refused.value.type == "permission_error" and "another writer" in refused.value.message
        PostgresStore(pg_url, read_only=True).close()  # readers are not writers
    finally:
        first.close()
    PostgresStore(pg_url).close()  # closing dropped the lock


def test_unreachable_or_refusing_servers_get_one_line_without_the_password(tmp_path: Path, pg_url: str,
                                                                           postgres_server) -> None:
    wrong = pg_url.replace(postgres_server.password, "not-the-password-4711")
    down = f"postgresql://tracekb:secret-4711@127.0.0.1:{free_port()}/x"
    for url, secret in ((wrong, "not-the-password-4711"), (down, "secret-4711")):
        done = tracekb("verify", "--data", str(tmp_path), "--store", url)
        assert done.returncode == 1
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("tracekb: verification failed: the journal cannot be opened")
        assert secret not in done.stderr + done.stdout and "***" in done.stderr
    with pytest.raises(QueryError) as refused:
        KnowledgeBase(data_dir=tmp_path / "d", store=wrong)
    assert refused.value.type == "existence_error" and "not-the-password-4711" not in refused.value.message
    assert "password authentication failed" in refused.value.message
    done = tracekb("verify", "--data", str(tmp_path), "--store", "mysql://x")
    assert done.returncode == 1 and "postgresql://" in done.stderr


def test_the_command_line_takes_the_store_from_tracekb_store(tmp_path: Path, pg_url: str, postgres_server) -> None:
    import os

    env = {**os.environ, "TRACEKB_STORE": pg_url}
    data = str(tmp_path / "data")
    told = tracekb("tell", "triple(cli, p, o)", "--data", data, env=env)
    assert told.returncode == 0, told.stderr
    assert sql(pg_url, "SELECT query FROM tx ORDER BY seq DESC LIMIT 1")[0][0] == "triple(cli, p, o)"
    asked = tracekb("ask", "triple(cli, p, o)", "--data", data, env=env)
    assert asked.returncode == 0 and '"truth": "true"' in asked.stdout, asked.stderr
    mixed = tracekb("ask", "true", "--memory", env=env)
    assert mixed.returncode == 2 and "--memory keeps none" in mixed.stderr
    with pytest.raises(QueryError, match="needs a data directory"):
        KnowledgeBase(store=pg_url)


def test_redact() -> None:
    assert redact("postgresql://u:p%40ss@h:5/db?sslmode=require") == "postgresql://u:***@h:5/db?sslmode=require"
    assert redact("postgresql://u@h/db?password=x&a=b") == "postgresql://u@h/db?password=***&a=b"
    assert redact("postgresql://h/db") == "postgresql://h/db"


# -- tampering ---------------------------------------------------------------------------


@pytest.mark.parametrize("tamper, problem", [
    ("UPDATE tx SET changes = '[]' WHERE seq = 2", "entry 2 was changed"),
    # an editor who also recomputes the leaf hash is caught by the signed root
    ("UPDATE tx SET actor = 'mallory', leaf = NULL WHERE seq = 2", "entry 2 has no leaf hash"),
    ("DELETE FROM tx WHERE seq = 3", "entry 3 is missing"),
    ("DELETE FROM tx WHERE seq > 4", "covers 6"),
    ("UPDATE checkpoint SET note = replace(note, E'\\n6\\n', E'\\n7\\n')", "bad signature"),
    ("INSERT INTO tx SELECT seq + 1, time + 1, utc, actor, op, reason, query, changes, role, leaf FROM tx "
     "WHERE seq = 6", "entry 7 was changed"),
])
def test_tampering_with_the_tables_fails_verification(tmp_path: Path, pg_url: str, tamper: str, problem: str) -> None:
    data = tmp_path / "data"
    filled(data, pg_url, tells=6).close()
    assert audit.verify_store(data, store=pg_url).ok
    sql(pg_url, "ALTER TABLE tx DISABLE TRIGGER USER")  # what the owner can do first
    sql(pg_url, tamper)
    report = audit.verify_store(data, store=pg_url)
    assert not report.ok and problem in " ".join(report.problems), report.problems
    done = tracekb("verify", "--data", str(data), "--store", pg_url)
    assert done.returncode == 1 and problem in done.stderr


def test_an_edited_row_with_a_recomputed_leaf_breaks_the_signed_root(tmp_path: Path, pg_url: str) -> None:
    from tracekb.kb.trail.journal import canonical
    from tracekb.kb.trail.merkle import leaf_hash

    data = tmp_path / "data"
    filled(data, pg_url, tells=6).close()
    row = sql(pg_url, "SELECT seq, time, utc, actor, role, op, reason, query, changes FROM tx WHERE seq = 2")[0]
    forged = (*row[:8], "[]")
    sql(pg_url, "ALTER TABLE tx DISABLE TRIGGER USER")
    sql(pg_url, "UPDATE tx SET changes = %s, leaf = %s WHERE seq = 2", ("[]", leaf_hash(canonical(forged))))
    report = audit.verify_store(data, store=pg_url)
    assert not report.ok and "does not match saved checkpoint" in " ".join(report.problems)


def test_a_row_appended_with_its_own_leaf_is_found(tmp_path: Path, pg_url: str) -> None:
    from tracekb.kb.trail.journal import canonical
    from tracekb.kb.trail.merkle import leaf_hash

    data = tmp_path / "data"
    filled(data, pg_url, tells=6).close()
    row = Entry(7, time.time(), "mallory", "project", None, "triple(x, p, o)", "[]").row()
    sql(pg_url, "INSERT INTO tx (seq, time, utc, actor, role, op, reason, query, changes, leaf) "
                "VALUES (%s, %s, %s, %s, %s, %s, %s, %s, %s, %s)", (*row, leaf_hash(canonical(row))))
    report = audit.verify_store(data, store=pg_url)
    assert not report.ok and "1 entries after the final checkpoint at 6: appended outside TraceKB" in report.problems
    kb = KnowledgeBase(data_dir=data, store=pg_url)  # the next writer journals what it found
    try:
        assert kb.entry(8)["op"] == "integrity_alert"
    finally:
        kb.close()


def test_the_database_refuses_edits_of_the_journal(tmp_path: Path, pg_url: str) -> None:
    filled(tmp_path / "data", pg_url, tells=2).close()
    for edit in ("UPDATE tx SET changes = '[]' WHERE seq = 1", "DELETE FROM tx WHERE seq = 2", "TRUNCATE tx"):
        with pytest.raises(psycopg.errors.InsufficientPrivilege, match="append-only"):
            sql(pg_url, edit)
    assert sql(pg_url, "SELECT count(*) FROM tx")[0][0] == 2
    assert audit.verify_store(tmp_path / "data", store=pg_url).ok


def test_a_role_that_may_only_insert_into_the_journal_serves(tmp_path: Path, pg_url: str, postgres_server) -> None:
    data = tmp_path / "data"
    filled(data, pg_url, tells=1).close()  # the owner's first start creates the tables
    database = pg_url.rsplit("/", 1)[1]
    role = f"robot_{database}"
    for statement in (f"CREATE ROLE {role} LOGIN PASSWORD 'robot-pw'", f"GRANT USAGE ON SCHEMA public TO {role}",
                      f"GRANT SELECT, INSERT ON tx TO {role}",
                      f"GRANT SELECT, INSERT, UPDATE, DELETE ON checkpoint, writer TO {role}"):
        sql(pg_url, statement)
    robot = f"postgresql://{role}:robot-pw@127.0.0.1:{postgres_server.port}/{database}"
    kb = KnowledgeBase(data_dir=data, store=robot)
    try:
        assert kb.tell("triple(r, p, o)")["tx"] == 2
    finally:
        kb.close()
    assert audit.verify_store(data, store=robot).ok
    for statement in ("ALTER TABLE tx DISABLE TRIGGER USER", "DELETE FROM tx"):
        with pytest.raises(psycopg.errors.InsufficientPrivilege):
            sql(robot, statement)


# -- migrate, backup, restore --------------------------------------------------------------


def test_migrate_moves_the_journal_with_the_same_root(tmp_path: Path, pg_url: str, postgres_server) -> None:
    data = tmp_path / "data"
    filled(data, None, tells=7).close()
    before = audit.verify_store(data)
    done = tracekb("migrate", "--from", str(data), "--to", pg_url)
    assert done.returncode == 0, done.stderr
    assert f"root {before.root.hex()} before and after" in done.stdout
    assert postgres_server.password not in done.stdout
    after = audit.verify_store(data, store=pg_url)
    assert after.ok and (after.size, after.root) == (before.size, before.root) and after.checkpoints == before.checkpoints
    with pytest.raises(QueryError, match="was migrated to postgresql://tracekb:\\*\\*\\*@"):
        KnowledgeBase(data_dir=data)
    assert postgres_server.password not in (data / "journal.migrated").read_text()
    kb = KnowledgeBase(data_dir=data, store=pg_url)
    try:
        assert kb.ask("triple(s6, p, o)")["truth"] == "true"
        assert kb.tell("triple(s7, p, o)")["tx"] == 8
    finally:
        kb.close()
    assert audit.verify_store(data, store=pg_url).ok
    # one way, into an empty database only
    other = tmp_path / "other"
    filled(other, None, tells=1).close()
    again = tracekb("migrate", "--from", str(other), "--to", pg_url)
    assert again.returncode == 1 and "already holds a journal" in again.stderr
    assert not (other / "journal.migrated").exists()
    assert KnowledgeBase(data_dir=other).close() is None, "a refused migration leaves the directory as it was"


def test_migrate_a_crashed_writers_journal_signs_its_tail(tmp_path: Path, pg_url: str) -> None:
    data = tmp_path / "data"
    crash = ("import os, sys\nfrom tracekb.kb import KnowledgeBase\nkb = KnowledgeBase(data_dir=sys.argv[1])\n"
             "for i in range(4):\n    kb.tell(f'triple(c{i}, p, o)')\nos._exit(0)\n")
    subprocess.run([sys.executable, "-c", crash, str(data)], check=True, timeout=300)
    before = audit.verify_store(data)
    assert before.ok and before.newest < before.size, "the tail is not checkpointed"
    done = tracekb("migrate", "--from", str(data), "--to", pg_url)
    assert done.returncode == 0, done.stderr
    after = audit.verify_store(data, store=pg_url)
    assert after.ok and (after.size, after.root) == (before.size, before.root) and after.newest == after.size
    kb = KnowledgeBase(data_dir=data, store=pg_url)
    try:
        assert kb.ask("triple(c3, p, o)")["truth"] == "true"
    finally:
        kb.close()


def test_a_migration_that_fails_midway_leaves_the_database_empty(tmp_path: Path, pg_url: str) -> None:
    from tracekb.kb.trail.checkpoints import Checkpoints

    data = tmp_path / "data"
    data.mkdir()
    journal = Journal(data / "journal.sqlite")  # an older journal that took a NUL, which PostgreSQL's text cannot
    try:
        journal.append([ENTRIES[0], Entry(2, 1_700_000_002.0, "robot", "project", "a\x00b", "q", "[]")])
        Checkpoints(data).write(*journal.tree_head())
    finally:
        journal.close()
    assert audit.verify_store(data).ok
    done = tracekb("migrate", "--from", str(data), "--to", pg_url)
    assert done.returncode == 1 and "cannot fill" in done.stderr, done.stderr
    assert sql(pg_url, "SELECT to_regclass('tx'), to_regclass('checkpoint')")[0] == (None, None)
    assert not (data / "journal.migrated").exists()


def test_migrate_refuses_a_journal_that_does_not_verify(tmp_path: Path, pg_url: str) -> None:
    import sqlite3

    data = tmp_path / "data"
    filled(data, None, tells=4).close()
    with sqlite3.connect(data / "journal.sqlite") as db:
        db.execute("UPDATE tx SET changes = '[]' WHERE seq = 2")
    done = tracekb("migrate", "--from", str(data), "--to", pg_url)
    assert done.returncode == 1 and "does not verify, nothing migrated" in done.stderr
    assert sql(pg_url, "SELECT to_regclass('tx')")[0][0] is None, "nothing was created"


def test_backup_of_a_postgresql_journal_and_its_restore(tmp_path: Path, pg_url: str, postgres_server) -> None:
    data = tmp_path / "data"
    kb = filled(data, pg_url, tells=5)  # still open: 5 entries, the newest checkpoint covers 3
    try:
        done = tracekb("backup", str(tmp_path / "backup"), "--data", str(data), "--store", pg_url)
        assert done.returncode == 0, done.stderr
    finally:
        kb.close()
    assert (tmp_path / "backup" / "journal.sqlite").is_file(), "a backup verifies without the server"
    plain = tracekb("verify", "--data", str(tmp_path / "backup"))
    assert plain.returncode == 0 and plain.stdout.startswith("ok: 5 entries"), plain.stderr
    assert postgres_server.password not in (tmp_path / "backup" / "backup.json").read_text()
    target = postgres_server.new_database()
    done = tracekb("restore", str(tmp_path / "backup"), "--data", str(tmp_path / "restored"), "--store", target)
    assert done.returncode == 0, done.stderr
    backup_root = plain.stdout.split()[4].rstrip(",")
    assert backup_root in done.stdout
    kb = KnowledgeBase(data_dir=tmp_path / "restored", store=target)
    try:
        assert kb.ask("triple(s4, p, o)")["truth"] == "true"
    finally:
        kb.close()
    again = tracekb("restore", str(tmp_path / "backup"), "--data", str(tmp_path / "again"), "--store", target)
    assert again.returncode == 1 and "already holds a journal" in again.stderr


# -- the service ---------------------------------------------------------------------------


def _teller(url: str, prefix: str, acked: list[int], stop: threading.Event) -> None:
    """Tells until `stop`, recording the number of each acknowledged tell."""
    with httpx.Client(base_url=url, headers=AUTH, timeout=60) as client:
        i = 0
        while not stop.is_set():
            try:
                reply = client.post("/tell", json={"query": f"triple({prefix}_{i}, p, o)"})
            except httpx.TransportError:
                return
            if reply.status_code == 200:
                acked.append(i)
            i += 1


def test_sigkill_during_tells_loses_no_acknowledged_tell(tmp_path: Path, pg_url: str) -> None:
    data = tmp_path / "data"
    srv = Server("--data", str(data), "--store", pg_url, admin=ADMIN).start()
    acked: dict[str, list[int]] = {f"w{k}": [] for k in range(4)}
    stop = threading.Event()
    threads = [threading.Thread(target=_teller, args=(srv.url, p, a, stop)) for p, a in acked.items()]
    try:
        for t in threads:
            t.start()
        deadline = time.monotonic() + 120
        while sum(map(len, acked.values())) < 60 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert srv.process is not None
        srv.process.kill()  # SIGKILL, with tells in flight
        srv.process.wait(60)
    finally:
        stop.set()
        for t in threads:
            t.join(60)
        srv.stop()
    assert sum(map(len, acked.values())) >= 60
    assert sql(pg_url, "SELECT count(*) FROM writer")[0][0] == 1, "it died with the journal open"
    report = audit.verify_store(data, store=pg_url)
    assert report.ok, report.problems
    kb = KnowledgeBase(data_dir=data, store=pg_url)
    try:
        for prefix, numbers in acked.items():
            query = ", ".join(f"triple({prefix}_{i}, p, o)" for i in numbers)
            assert kb.ask(query, limit=1)["truth"] == "true", f"an acknowledged tell of {prefix} was lost"
    finally:
        kb.close()
    assert audit.verify_store(data, store=pg_url).ok


def test_a_postgresql_restart_while_serving(tmp_path: Path, own_postgres) -> None:
    postgres_server, pg_url = own_postgres, own_postgres.new_database()
    data = tmp_path / "data"
    srv = Server("--data", str(data), "--store", pg_url, admin=ADMIN).start()
    acked = []
    try:
        with httpx.Client(base_url=srv.url, headers=AUTH, timeout=60) as client:
            assert client.post("/tell", json={"query": "triple(before, p, o)"}).status_code == 200
            acked.append("before")
            postgres_server.stop()
            try:
                refused = client.post("/tell", json={"query": "triple(during, p, o)"})
                assert refused.status_code == 503, refused.text
                assert refused.json()["error"]["type"] == "system_error"
                assert "journal commit failed" in refused.json()["error"]["message"]
                health = client.get("/health")
                assert health.status_code == 503 and health.json()["error"]["message"].startswith(
                    "the journal cannot commit")
                assert postgres_server.password not in refused.text + health.text
                assert postgres_server.password not in client.get("/metrics").text
                assert client.post("/ask", json={"query": "triple(before, p, o)"}).json()["truth"] == "true", \
                    "asks go on from memory"
            finally:
                postgres_server.start()
            deadline = time.monotonic() + 60
            while (reply := client.post("/tell", json={"query": "triple(after, p, o)"})).status_code != 200:
                assert reply.status_code == 503 and time.monotonic() < deadline, reply.text
                time.sleep(0.2)
            acked.append("after")
            assert client.get("/health").status_code == 200
            assert client.post("/ask", json={"query": "triple(during, p, o)"}).json()["truth"] != "true"
    finally:
        log = srv.stop()
    assert postgres_server.password not in log
    ops = [op for (op,) in sql(pg_url, "SELECT op FROM tx ORDER BY seq")]
    assert "journal_recovered" in ops
    kb = KnowledgeBase(data_dir=data, store=pg_url)
    try:
        assert all(kb.ask(f"triple({name}, p, o)")["truth"] == "true" for name in acked)
        assert kb.ask("triple(during, p, o)")["truth"] != "true"
    finally:
        kb.close()
    assert audit.verify_store(data, store=pg_url).ok
