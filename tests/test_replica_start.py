"""Issue 20: a replica's and a `--workers` reader's start is bounded by the working set.

A read-only store writes nothing in its data directory.  A `--replica-of` replica keeps its own
snapshot in `--cache`; a `--workers` reader starts from the writer's snapshot.  Either is used
only when it is intact and the journal's entry at its position is still the one it was made
after, and the start then replays only the entries after it (`replayed_at_start`, in /health).

Real components: a real PostgreSQL (tests/postgres.py), real `tracekb serve` processes
(tests/server.py), and over SQLite a writer process (tests/test_follow.py's) beside a follower
in this process.  Counts of entries replayed are asserted, never times.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import httpx
import psycopg
import pytest
from server import Server
from test_follow import Writer
from test_workers import call, journal_ops, pids, started, worker

from tracekb.kb import KnowledgeBase
from tracekb.kb.engine import snapshots
from tracekb.kb.trail.journal import canonical
from tracekb.kb.trail.merkle import leaf_hash

ADMIN = "tkb_replica-start-tests-admin-token-0123"
AUTH = {"Authorization": f"Bearer {ADMIN}"}
WITHIN = 120.0


def tell(server: Server, query: str) -> int:
    reply = httpx.post(server.url + "/tell", json={"query": query}, headers=AUTH, timeout=WITHIN)
    assert reply.status_code == 200, reply.text
    return reply.json()["tx"]


def truth(server: Server, query: str, **extra: object) -> str:
    reply = httpx.post(server.url + "/ask", json={"query": query, **extra}, headers=AUTH, timeout=WITHIN)
    assert reply.status_code == 200, reply.text
    return reply.json()["truth"]


def health(server: Server) -> dict:
    reply = httpx.get(server.url + "/health", timeout=WITHIN)
    assert reply.status_code == 200, reply.text
    return reply.json()


def cached_position(cache: Path) -> int:
    saved = snapshots.saved(cache)
    assert saved is not None and saved.position is not None, "an intact snapshot in the cache"
    return saved.position


@pytest.fixture
def primary(tmp_path: Path, pg_url: str):
    # No checkpoint signed after the start's: the rollback below rewrites an entry no signed tree covers.
    with Server("--data", str(tmp_path / "primary"), "--store", pg_url, "--checkpoint-every", "1000",
                "--checkpoint-interval", "3600", admin=ADMIN) as server:
        yield server


def replica(tmp_path: Path, pg_url: str, cache: Path) -> Server:
    folder = tmp_path / "replica"
    if not folder.exists():
        folder.mkdir()
        shutil.copy(tmp_path / "primary" / "audit.pub", folder / "audit.pub")
    return Server("--data", str(folder), "--replica-of", pg_url, "--cache", str(cache), admin=ADMIN)


def test_a_restarted_replica_replays_only_the_entries_after_its_snapshot(tmp_path: Path, pg_url: str,
                                                                         primary: Server) -> None:
    first = [tell(primary, f"triple(s{i}, p, o)") for i in range(6)]
    cache = tmp_path / "cache"
    server = replica(tmp_path, pg_url, cache).start()
    try:
        assert truth(server, "triple(s5, p, o)", min_tx=first[-1]) == "true"
        assert health(server)["replayed_at_start"] >= len(first), "no snapshot yet: the whole journal"
    finally:
        server.stop()  # a clean stop writes the cache
    position = cached_position(cache)
    assert position >= first[-1]
    assert cache.stat().st_mode & 0o777 == 0o700
    assert (cache / snapshots.SNAPSHOT_NAME).stat().st_mode & 0o777 == 0o600
    later = [tell(primary, f"triple(t{i}, p, o)") for i in range(7)]
    server.start()
    try:
        assert health(server)["replayed_at_start"] == later[-1] - position == len(later)
        for query in ("triple(s0, p, o)", "triple(s5, p, o)", "triple(t6, p, o)"):
            assert truth(server, query, min_tx=later[-1]) == "true", query
        assert truth(server, "triple(t7, p, o)") != "true"
    finally:
        server.stop()
    assert cached_position(cache) == later[-1], "written again at the stop: the next start replays nothing"


def test_a_cache_made_before_the_journal_was_rolled_back_is_not_used(tmp_path: Path, pg_url: str,
                                                                     primary: Server) -> None:
    """The entry at the cache's position is replaced (its leaf hash recomputed, as after a failover
    to a standby that lacked it, where the new primary wrote its own entry there): the cache
    holds a past the journal no longer has, so the replica rebuilds from the journal."""
    tell(primary, "triple(a, p, o)")
    last = tell(primary, "triple(c, p, o)")
    cache = tmp_path / "cache"
    server = replica(tmp_path, pg_url, cache).start()
    try:
        assert truth(server, "triple(c, p, o)", min_tx=last) == "true"
    finally:
        server.stop()
    assert cached_position(cache) == last
    with psycopg.connect(pg_url, autocommit=True) as conn:
        row = conn.execute("SELECT seq, time, utc, actor, role, op, reason, query, changes FROM tx WHERE seq = %s",
                           (last,)).fetchone()
        conn.execute("ALTER TABLE tx DISABLE TRIGGER USER")
        conn.execute("UPDATE tx SET changes = '[]', leaf = %s WHERE seq = %s",
                     (leaf_hash(canonical((*row[:8], "[]"))), last))
    server.start()
    try:
        assert health(server)["replayed_at_start"] == last, "the whole journal, not the cache"
        assert truth(server, "triple(a, p, o)") == "true"
        assert truth(server, "triple(c, p, o)") != "true", "the journal's entry, not the cache's"
    finally:
        server.stop()


def test_a_follower_writes_its_cache_as_it_follows_and_ignores_a_tampered_one(tmp_path: Path) -> None:
    """Over SQLite: after `snapshot_every` changes followed the cache is written; a cache whose
    digest does not match is not loaded; an intact one is, and only the entries after it are replayed."""
    data, cache = tmp_path / "data", tmp_path / "cache"
    writer = Writer(data, None)
    try:
        for i in range(5):
            writer.send(f"tell triple(s{i}, p, o)")
        follower = KnowledgeBase(data_dir=data, read_only=True, snapshot_cache=cache, snapshot_every=3)
        try:
            assert follower.replayed_at_start == follower.tx >= 5
            for i in range(5, 9):
                last = writer.send(f"tell triple(s{i}, p, o)")["tx"]
            assert follower.catch_up() == last
            assert cached_position(cache) == last, "written after catching up past snapshot_every changes"
        finally:
            follower.close()
        snapshot = cache / snapshots.SNAPSHOT_NAME
        content = bytearray(snapshot.read_bytes())
        content[len(content) // 2] ^= 0xFF
        snapshot.write_bytes(bytes(content))
        follower = KnowledgeBase(data_dir=data, read_only=True, snapshot_cache=cache)
        try:
            assert follower.replayed_at_start == last, "the tampered cache is not loaded"
            assert follower.ask("triple(s8, p, o)")["truth"] == "true"
        finally:
            follower.close()  # its changes replayed: the cache is written again, intact
        assert cached_position(cache) == last
        more = [writer.send(f"tell triple(t{i}, p, o)")["tx"] for i in range(2)]
        follower = KnowledgeBase(data_dir=data, read_only=True, snapshot_cache=cache)
        try:
            assert follower.replayed_at_start == 2 == more[-1] - last
            assert follower.ask("triple(s0, p, o)")["truth"] == follower.ask("triple(t1, p, o)")["truth"] == "true"
        finally:
            follower.close()
        assert not (data / snapshots.SNAPSHOT_NAME).exists(), "a follower writes nothing in the data directory"
    finally:
        writer.send("close")


def test_a_workers_reader_starts_from_the_writers_snapshot(tmp_path: Path) -> None:
    data = tmp_path / "data"
    srv = started(data)
    try:
        told = [call(srv, "POST", "/tell", {"query": f"triple(w{i}, p, o)"}).json()["tx"] for i in range(20)]
    finally:
        srv.stop()  # the writer's clean stop writes its snapshot
    position = cached_position(data)
    assert position >= told[-1]
    before = sorted(p.name for p in data.iterdir())
    srv = started(data)
    try:
        reader = pids(srv.log.read_text(), "reader")[-1]
        metrics = call(srv, "GET", "/metrics").text
        found = re.search(rf'^tracekb_replayed_at_start{{pid="{reader}"}} (\d+)', metrics, re.M)
        assert found, metrics
        entries = len(journal_ops(data))
        assert int(found.group(1)) <= entries - position < len(told), \
            "the reader replayed the entries after the writer's snapshot, not the journal"
        on_reader = [r for r in (call(srv, "POST", "/ask", {"query": "triple(w19, p, o)"}) for _ in range(200))
                     if worker(r) == "1"]
        assert on_reader and on_reader[0].json()["truth"] == "true"
    finally:
        srv.stop()
    assert position <= cached_position(data)
    assert {"snapshot.kbs", "snapshot.kbs.sha256"} <= set(before)
