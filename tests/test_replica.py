"""`tracekb serve --replica-of URL`: a read replica following its primary's journal in PostgreSQL.

Real components only: a real PostgreSQL (tests/postgres.py), a hot standby of it made with
PostgreSQL's own streaming replication, and real `tracekb serve` processes on 127.0.0.1
(tests/server.py).  Outcomes never depend on timing: each test waits for a condition, with
generous time limits for a loaded machine.
"""

from __future__ import annotations

import re
import shutil
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import httpx
import psycopg
import pytest
from server import Server

from tracekb.client import KBClient
from tracekb.kb.trail.journal import Entry, canonical
from tracekb.kb.trail.merkle import leaf_hash
from tracekb.kb.trail.store import redact

ADMIN = "tkb_replica-tests-admin-token-0123456789"
AUTH = {"Authorization": f"Bearer {ADMIN}"}
WITHIN = 120.0  # seconds a condition may take on a loaded machine


def eventually(check: Callable[[], Any], what: str) -> Any:
    """The first true value of `check()` within `WITHIN` seconds."""
    deadline = time.monotonic() + WITHIN
    while time.monotonic() < deadline:
        value = check()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"not within {WITHIN:.0f} s: {what}")


def post(server: Server, path: str, body: dict[str, Any], headers: dict[str, str] = AUTH) -> httpx.Response:
    return httpx.post(server.url + path, json=body, headers=headers, timeout=WITHIN)


def tell(server: Server, query: str) -> int:
    reply = post(server, "/tell", {"query": query})
    assert reply.status_code == 200, reply.text
    return reply.json()["tx"]


def truth(server: Server, query: str, **extra: Any) -> str:
    reply = post(server, "/ask", {"query": query, **extra})
    assert reply.status_code == 200, reply.text
    return reply.json()["truth"]


def health(server: Server) -> httpx.Response:
    return httpx.get(server.url + "/health", timeout=WITHIN)


def replica_dir(tmp_path: Path, primary_data: Path) -> Path:
    """A replica's data directory: the primary's public key, to check its checkpoints."""
    folder = tmp_path / "replica"
    folder.mkdir()
    shutil.copy(primary_data / "audit.pub", folder / "audit.pub")
    return folder


@pytest.fixture(autouse=True)
def user_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The per-user cache directory a replica keeps its snapshot in by default (not the runner's)."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "user-cache"))
    return tmp_path / "user-cache"


@pytest.fixture
def primary(tmp_path: Path, pg_url: str) -> Iterator[Server]:
    with serve_primary(tmp_path, pg_url) as server:
        yield server


def serve_primary(tmp_path: Path, pg_url: str) -> Server:
    """The writer on pg_url, its data directory under tmp_path (replica_dir copies its key)."""
    return Server("--data", str(tmp_path / "primary"), "--store", pg_url, "--checkpoint-every", "5", admin=ADMIN)


def test_a_replica_started_late_catches_up_then_follows(tmp_path: Path, pg_url: str, primary: Server) -> None:
    told = [tell(primary, f"triple(s{i}, p, o)") for i in range(12)]
    replica = Server("--data", str(replica_dir(tmp_path, tmp_path / "primary")), "--replica-of", pg_url,
                     "--time-limit", str(WITHIN), admin=ADMIN)
    with replica:
        state = health(replica).json()
        assert state["position"] >= told[-1], "caught up before it serves"
        assert state["replica_of"] == redact(pg_url) and pg_url.split(":")[2].split("@")[0] not in str(state)
        assert truth(replica, "triple(s0, p, o), triple(s11, p, o)") == "true"
        assert state["listening"] is True, "on the primary, its notifications wake the replica"
        # Read your writes: the ask waits until the replica has applied the tell.
        later = tell(primary, "triple(later, p, o)")
        assert truth(replica, "triple(later, p, o)", min_tx=later) == "true"
        with KBClient(primary.url, ADMIN) as writes, KBClient(replica.url, ADMIN) as reads:
            again = writes.tell("triple(again, p, o)").tx
            assert reads.ask("triple(again, p, o)", min_tx=again).is_true, "the client's read-your-writes"
        assert health(replica).json()["position"] >= later
        eventually(lambda: health(replica).json()["lag_entries"] == 0, "the replica has every entry")
        metrics = httpx.get(replica.url + "/metrics", headers=AUTH, timeout=WITHIN).text
        assert "tracekb_replica_lag_entries 0.0" in metrics and "tracekb_replica_following 1.0" in metrics


def test_changes_sent_to_a_replica_are_refused_naming_the_primary(tmp_path: Path, pg_url: str,
                                                                   primary: Server) -> None:
    tell(primary, "triple(a, p, o)")
    password = pg_url.split(":")[2].split("@")[0]
    with Server("--data", str(replica_dir(tmp_path, tmp_path / "primary")), "--replica-of", pg_url,
                "--primary", primary.url, admin=ADMIN) as replica:
        for method, path, body in (("POST", "/tell", {"query": "triple(x, p, o)"}),
                                   ("POST", "/untell", {"query": "triple(a, p, o)"}),
                                   ("POST", "/tokens", {"name": "robot", "role": "controller"}),
                                   ("DELETE", "/tokens/robot", {"reason": "gone"}),
                                   ("POST", "/neems", {"name": "episode"}),
                                   ("POST", "/signers", {"id": "ana", "name": "Ana", "password": "x" * 12})):
            refused = httpx.request(method, replica.url + path, json=body, headers=AUTH, timeout=WITHIN)
            assert refused.status_code == 403, (path, refused.text)
            error = refused.json()["error"]
            assert error["type"] == "permission_error"
            assert redact(pg_url) in error["message"] and primary.url in error["message"]
            assert password not in refused.text
        anonymous = post(replica, "/tell", {"query": "triple(x, p, o)"}, headers={})
        assert anonymous.status_code == 401, "the refusal names the primary to its callers only"
        assert truth(primary, "triple(x, p, o)") != "true", "nothing reached the primary"
        assert truth(replica, "triple(a, p, o)") == "true", "asks are answered"
        assert post(primary, "/ask", {"query": "true", "min_tx": 10**6}).json()["error"]["type"] == "domain_error"
    log = replica.stop()
    assert password not in log


def test_a_replica_uses_the_primarys_tokens_and_writes_no_file(tmp_path: Path, pg_url: str,
                                                               primary: Server) -> None:
    """Its tokens.json is a copy of the primary's (or the primary's own, when the two share a
    host): when tokens were last used is not written back, which would undo the primary's changes,
    and a new copy is in effect within a catch-up."""
    made = post(primary, "/tokens", {"name": "dashboard", "role": "auditor"})
    assert made.status_code == 200, made.text
    folder = replica_dir(tmp_path, tmp_path / "primary")
    shutil.copy(tmp_path / "primary" / "tokens.json", folder / "tokens.json")
    replica = Server("--data", str(folder), "--replica-of", pg_url).start()  # no TRACEKB_ADMIN_TOKEN
    try:
        dashboard = {"Authorization": f"Bearer {made.json()['token']}"}
        assert post(replica, "/ask", {"query": "true"}, headers=dashboard).json()["truth"] == "true"
        assert post(replica, "/ask", {"query": "true"}, headers={"Authorization": "Bearer tkb_wrong"}).status_code == 401
        # Revoked on the primary, its file copied again: the replica refuses the token from then on.
        revoked = httpx.request("DELETE", primary.url + "/tokens/dashboard", json={"reason": "retired"},
                                headers=AUTH, timeout=WITHIN)
        assert revoked.status_code == 200, revoked.text
        shutil.copy(tmp_path / "primary" / "tokens.json", folder / "tokens.json.new")
        (folder / "tokens.json.new").replace(folder / "tokens.json")
        before = sorted((p.name, p.read_bytes()) for p in folder.iterdir())
        refused = eventually(lambda: (lambda r: r if r.status_code == 401 else None)(
            post(replica, "/ask", {"query": "true"}, headers=dashboard)), "the replica read the new copy")
        assert refused.json()["error"]["type"] == "token_revoked"
    finally:
        log = replica.stop()
    assert sorted((p.name, p.read_bytes()) for p in folder.iterdir()) == before, "nothing written in --data"
    cached = list((tmp_path / "user-cache" / "tracekb").glob("replica-*/snapshot.kbs"))
    assert len(cached) == 1, "its snapshot went to the per-user cache instead"
    assert cached[0].parent.stat().st_mode & 0o777 == 0o700
    assert "auth_failure" in log and "not journaled" in log, "a replica logs what a primary journals"


def test_a_replica_on_a_hot_standby_polls_and_reports_its_lag(tmp_path: Path, own_postgres) -> None:
    """PostgreSQL's streaming replication carries the journal to a hot standby, which delivers no
    notifications: the replica there polls.  With an hour between polls its lag stays until the
    next one, so it can be read off /health and /metrics, and an ask for a later transaction
    gets 503 replica_behind within its time limit.  The replica reads as a role that may only
    read the journal.

    On a server of its own: the base backup copies the whole cluster, and checkpoints it."""
    from postgres import PostgresServer

    pg_url = own_postgres.new_database()
    with serve_primary(tmp_path, pg_url) as primary:
        tell(primary, "triple(a, p, o)")
        reader = f"reader_{pg_url.rsplit('_', 1)[1]}"  # a role that may only read the journal
        with psycopg.connect(pg_url, autocommit=True) as conn:
            conn.execute(f"CREATE ROLE {reader} LOGIN PASSWORD 'reader-secret'")
            conn.execute(f"GRANT SELECT ON tx, checkpoint, writer TO {reader}")
        standby = PostgresServer(standby_of=own_postgres).start()
        try:
            standby_url = f"postgresql://{reader}:reader-secret@127.0.0.1:{standby.port}/{pg_url.rsplit('/', 1)[1]}"
            with Server("--data", str(replica_dir(tmp_path, tmp_path / "primary")), "--replica-of", standby_url,
                        "--follow-interval", "3600", "--time-limit", "1", admin=ADMIN) as replica:
                start = health(replica).json()
                assert start["listening"] is False, "a hot standby delivers no notifications"
                assert start["lag_entries"] == 0 and truth(replica, "triple(a, p, o)") == "true"
                last = [tell(primary, f"triple(b{i}, p, o)") for i in range(3)][-1]
                behind = eventually(lambda: (lambda h: h if h["lag_entries"] == last - start["position"]
                                             and h["lag_seconds"] > 0 else None)(health(replica).json()),
                                    "the standby streamed the tells and the replica sees its lag")
                assert behind["position"] == start["position"]
                metrics = httpx.get(replica.url + "/metrics", headers=AUTH, timeout=WITHIN).text
                assert f"tracekb_replica_lag_entries {float(last - start['position'])}" in metrics
                lag_seconds = re.search(r"^tracekb_replica_lag_seconds (\S+)$", metrics, re.MULTILINE)
                assert lag_seconds is not None and float(lag_seconds.group(1)) > 0, metrics
                late = post(replica, "/ask", {"query": "triple(b0, p, o)", "min_tx": last})
                assert late.status_code == 503 and late.json()["error"]["type"] == "replica_behind"
                assert f"up to transaction {start['position']}, not yet {last}" in late.json()["error"]["message"]
                assert truth(replica, "triple(b0, p, o)") != "true", "without min_tx: the replica's state, as it is"
        finally:
            standby.remove()


def test_a_tampered_primary_stops_the_replica(tmp_path: Path, pg_url: str, primary: Server) -> None:
    """Someone with the database's owner rights appends an entry the writer never made: the
    replica checks its leaf hash, refuses it, stops following and says so on /health."""
    told = tell(primary, "triple(a, p, o)")
    with Server("--data", str(replica_dir(tmp_path, tmp_path / "primary")), "--replica-of", pg_url,
                "--follow-interval", "0.2", admin=ADMIN) as replica:
        assert health(replica).json()["position"] == told
        forged = Entry(told + 1, time.time(), "mallory", "project", None, "triple(x, p, o)", "[]").row()
        genuine = leaf_hash(canonical(Entry(told + 1, time.time(), "robot", "project", None, "true", "[]").row()))
        with psycopg.connect(pg_url, autocommit=True) as conn:  # the forger cannot sign; the leaf is another's
            conn.execute("INSERT INTO tx (seq, time, utc, actor, role, op, reason, query, changes, leaf) "
                         "VALUES (%s, %s, %s, %s, %s, %s, %s, %s, %s, %s)", (*forged, genuine))
            conn.execute("NOTIFY tracekb_tx")
        stopped = eventually(lambda: (lambda r: r if r.status_code == 503 else None)(health(replica)),
                             "the replica noticed the forged entry")
        error = stopped.json()["error"]
        assert error["type"] == "integrity_error"
        assert f"entry {told + 1} does not match its stored leaf hash" in error["message"]
        assert truth(replica, "triple(a, p, o)") == "true", "what it verified stays answerable"
        assert truth(replica, "triple(x, p, o)") != "true", "the forged entry was not applied"
        behind = post(replica, "/ask", {"query": "true", "min_tx": told + 1})
        assert behind.status_code == 503 and "following stopped" in behind.json()["error"]["message"]
        metrics = httpx.get(replica.url + "/metrics", headers=AUTH, timeout=WITHIN).text
        assert "tracekb_replica_following 0.0" in metrics


@pytest.mark.parametrize("args, problem", [
    (["--replica-of", "/some/dir"], "postgresql:// URL"),
    (["--replica-of", "postgresql://u@127.0.0.1/db", "--memory"], "needs --data"),
    (["--replica-of", "postgresql://u@127.0.0.1/db", "--ontology", "x.ttl"], "loads no --ontology"),
    (["--follow-interval", "2"], "belong to --replica-of"),
    (["--cache", "/tmp/somewhere"], "belong to --replica-of"),
    (["--replica-of", "postgresql://u@127.0.0.1/db", "--data", "d", "--cache", "d/cache"], "outside --data"),
])
def test_replica_options_that_do_not_go_together(args: list[str], problem: str) -> None:
    import subprocess

    from server import TRACEKB

    done = subprocess.run([str(TRACEKB), "serve", *args], capture_output=True, text=True, timeout=WITHIN)
    assert done.returncode == 2 and problem in done.stderr and "Traceback" not in done.stderr


def test_a_replica_without_the_primarys_key_or_tokens_does_not_start(tmp_path: Path, pg_url: str,
                                                                      primary: Server) -> None:
    tell(primary, "triple(a, p, o)")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(RuntimeError, match="audit.pub"):
        Server("--data", str(empty), "--replica-of", pg_url, admin=ADMIN).start()
    keyed = replica_dir(tmp_path, tmp_path / "primary")
    with pytest.raises(RuntimeError, match="makes no token"):
        Server("--data", str(keyed), "--replica-of", pg_url).start()
