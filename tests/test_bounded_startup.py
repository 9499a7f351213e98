"""A start reads the journal's tail, not its length (issue 20, bounded startup).

The tree for proofs is kept as tiles beside the journal (`tracekb.kb.trail.tiles`) and the
IRIs' entries in an index (`tracekb.kb.trail.mentions`), so a writer's open reads only the
entries after the newest checkpoint and the last tile's, and the first export after a start
reads only what its bundle holds.  The rows read are counted by the journal itself
(`Journal.rows_read`); the proofs and bundles must be exactly those of a tree built afresh.
"""

from __future__ import annotations

import json
import random
import subprocess
import sys
from pathlib import Path

import pytest

from tracekb.kb import KnowledgeBase
from tracekb.kb.neem import exports
from tracekb.kb.trail import merkle
from tracekb.kb.trail.checkpoints import Checkpoints, load_frontier
from tracekb.kb.trail.journal import Entry, Journal, open_store
from tracekb.kb.trail.mentions import MENTIONS_NAME
from tracekb.kb.trail.tiles import TILE, TILES_NAME

IRIS = [f"http://example.org/ns#thing_{i}" for i in range(40)]


def entries(first: int, count: int, rng: random.Random) -> list[Entry]:
    out = []
    for seq in range(first, first + count):
        iri = rng.choice(IRIS)
        out.append(Entry(seq, float(seq), "robot", "tell", None, f"q('{iri}')", f"[add(pos,'{iri}',p,o,{seq},inf)]"))
    return out


def fresh_proofs(journal: Journal, seqs: list[int], size: int) -> list[list[bytes]]:
    tree = merkle.Tree([leaf for batch in journal.leaves(upto=size) for leaf in batch])
    return [tree.inclusion_proof(s - 1, size) for s in seqs]


def checkpointed(data: Path, journal: Journal) -> None:
    """Signs the journal's tree head, as a knowledge base does, so that a reopen finds the frontier."""
    size, root, subtrees = journal.tree_head()
    Checkpoints(data, notes=journal.store.notes).write(size, root, subtrees)


@pytest.mark.parametrize("sizes", [(1, 1023, 1024, 1025), (2 * TILE + 7, 3 * TILE), (5 * TILE - 1, 5 * TILE + 300)])
def test_proofs_from_the_tiles_match_a_tree_built_afresh(tmp_path: Path, sizes: tuple[int, ...]) -> None:
    rng = random.Random(sum(sizes))
    store = open_store(tmp_path)
    journal = Journal(store, cache_dir=tmp_path)
    seq = 0
    for size in sizes:
        journal.append(entries(seq + 1, size - seq, rng))
        seq = size
        for upto in sorted({1, size // 2 or 1, size - 1 or 1, size, TILE} & set(range(1, size + 1))):
            seqs = sorted({1, upto, *rng.sample(range(1, upto + 1), min(upto, 12))})
            assert journal.inclusion_proofs(seqs, upto) == fresh_proofs(journal, seqs, upto)
    checkpointed(tmp_path, journal)
    journal.close()
    assert (tmp_path / TILES_NAME).stat().st_size == 32 * (seq // TILE)
    # a reader (its tiles checked against the newest checkpoint) proves the same
    reader = Journal(open_store(tmp_path, read_only=True), read_only=True, cache_dir=tmp_path)
    seqs = sorted(rng.sample(range(1, seq + 1), 20))
    assert reader.inclusion_proofs(seqs, seq) == fresh_proofs(reader, seqs, seq)
    reader.close()


def test_a_writer_opens_reading_only_the_tail_and_a_damaged_tile_file_is_rebuilt(tmp_path: Path) -> None:
    rng = random.Random(3)
    journal = Journal(open_store(tmp_path), cache_dir=tmp_path)
    total = 6 * TILE + 100
    for first in range(1, total + 1, 1000):
        journal.append(entries(first, min(1000, total - first + 1), rng))
    checkpointed(tmp_path, journal)
    journal.append(entries(total + 1, 50, rng))  # after the newest checkpoint
    journal.close()

    store = open_store(tmp_path)
    reopened = Journal(store, frontier=load_frontier(store.notes), cache_dir=tmp_path)
    # the 50 entries after the checkpoint and the last tile's leaves, not the 6,000 before
    assert reopened.rows_read == 50 + (total + 50) % TILE
    seqs = [1, TILE, TILE + 1, total, total + 50]
    assert reopened.inclusion_proofs(seqs, total + 50) == fresh_proofs(reopened, seqs, total + 50)
    reopened.close()

    tiles = tmp_path / TILES_NAME
    damaged = bytearray(tiles.read_bytes())
    damaged[40] ^= 1  # the second tile's root
    tiles.write_bytes(bytes(damaged))
    store = open_store(tmp_path)
    rebuilt = Journal(store, frontier=load_frontier(store.notes), cache_dir=tmp_path)
    assert rebuilt.rows_read > total  # it does not fit the frontier: read again, whole
    assert tiles.read_bytes() != bytes(damaged)
    assert rebuilt.inclusion_proofs(seqs, total + 50) == fresh_proofs(rebuilt, seqs, total + 50)
    rebuilt.close()


def scanned(journal: Journal, iris: set[str]) -> list[int]:
    return [row[0] for rows in journal.rows() for row in rows
            if not iris.isdisjoint(row[8].split("'")) or not iris.isdisjoint(row[7].split("'"))]


def test_the_index_of_iris_is_kept_across_opens_and_answers_as_a_full_read(tmp_path: Path) -> None:
    rng = random.Random(11)
    journal = Journal(open_store(tmp_path), cache_dir=tmp_path)
    journal.append(entries(1, 3000, rng))
    wanted = {IRIS[3], IRIS[17]}
    assert journal.mentioning(wanted) == scanned(journal, wanted)
    assert journal.index_mentions() == 0  # it covers every committed entry already
    journal.append(entries(3001, 40, rng))
    journal.close()
    assert (tmp_path / MENTIONS_NAME).is_file()

    reopened = Journal(open_store(tmp_path), cache_dir=tmp_path)
    before = reopened.rows_read
    found = reopened.mentioning(wanted)
    # the 40 entries the index lacked, and the candidates it names (read to confirm them)
    assert reopened.rows_read - before <= 40 + len(found) + 2
    assert found == scanned(reopened, wanted)
    assert reopened.mentioning({"http://example.org/ns#never"}) == []
    reopened.close()

    # an index of another journal (its covered entry's leaf differs) is started again
    other = tmp_path / "other"
    other.mkdir()
    (other / MENTIONS_NAME).write_bytes((tmp_path / MENTIONS_NAME).read_bytes())
    foreign = Journal(open_store(other), cache_dir=other)
    foreign.append([Entry(1, 1.0, "robot", "tell", None, "q", f"[add(pos,'{IRIS[3]}',p,o)]")])
    assert foreign.mentioning(wanted) == [1]
    foreign.close()


def record_episodes(kb: KnowledgeBase, count: int) -> list[str]:
    """Episodes told the way the client tells them, with enough entries to fill tiles."""
    from tracekb.client import neem
    from tracekb.client.values import IRI

    names = []
    for e in range(count):
        episode = IRI(f"http://www.ease-crc.org/ont/SOMA.owl#Episode_startup{e}")
        kb.tell(neem.episode_start(episode, f"run-{e}", 1000.0 * e))
        for a in range(3):
            action = IRI(f"http://www.ease-crc.org/ont/SOMA.owl#Action_startup{e}_{a}")
            task = IRI(f"http://www.ease-crc.org/ont/SOMA.owl#Task_startup{e}_{a}")
            param = IRI(f"http://www.ease-crc.org/ont/SOMA.owl#Parameter_startup{e}_{a}")
            kb.tell(neem.action_start(action, task, "soma:Grasping", episode, "grasp", ["tracebot:canister_1"],
                                      [(param, "force", 2.5)], 1000.0 * e + a))
            kb.tell(neem.action_end(action, [], 1000.0 * e + a + 0.5))
        kb.tell(neem.episode_end(episode, 1000.0 * e + 10))
        names.append(episode.local_name)
    return names


def test_a_restart_reads_the_tail_and_the_first_export_has_the_same_bundle(tmp_path: Path) -> None:
    data = tmp_path / "data"
    kb = KnowledgeBase(data_dir=data, checkpoint_every=100_000, checkpoint_interval=3600)
    episodes = record_episodes(kb, 150)  # 1,200 entries: a tile and more
    for _ in range(300):
        kb.tell("kb_project(triple(tracebot:filler, tracebot:p, tracebot:q))", reason="filler")
    first = exports.export(kb, episodes[7], "prov-json").content
    assert kb.tx > TILE
    kb.close()

    kb = KnowledgeBase(data_dir=data, checkpoint_every=100_000, checkpoint_interval=3600)
    try:
        journal = kb._journal
        assert journal is not None
        # the snapshot holds the store; the tree's tail is the last tile's leaves
        assert journal.rows_read <= kb.tx % TILE < kb.tx // 2
        # one checkpoint an episode end: the newest is read, the 150 others are not even listed
        assert journal.store.notes.listed == 0 and len(journal.store.notes.sizes()) >= 150
        journal.store.notes.listed = 0
        before = journal.rows_read
        again = exports.export(kb, episodes[7], "prov-json").content
        assert again == first  # byte for byte
        bundle = json.loads(again)["entity"]["tracekb:audit_bundle"]["prov:value"]
        entries_in_bundle = len(json.loads(bundle)["entries"])
        # the bundle's entries twice (confirmed, then read for the bundle) and the tiles they sit in
        assert journal.rows_read - before <= 2 * entries_in_bundle + 2 * TILE
        assert journal.store.notes.listed == 0
        other = exports.export(kb, episodes[120], "prov-json").content
        assert other != first
    finally:
        kb.close()


@pytest.mark.parametrize("tail", [0, 30])
def test_a_knowledge_base_on_postgresql_starts_from_the_tail(tmp_path: Path, pg_url: str, tail: int) -> None:
    data = tmp_path / "data"
    kb = KnowledgeBase(data_dir=data, store=pg_url, checkpoint_every=100_000, checkpoint_interval=3600)
    episodes = record_episodes(kb, 140)
    first = exports.export(kb, episodes[3], "turtle").content
    kb.close()
    if tail:  # a writer that dies: neither a checkpoint nor a snapshot at its close
        code = (f"import os; from tracekb.kb import KnowledgeBase; kb = KnowledgeBase(data_dir={str(data)!r}, "
                f"store={pg_url!r}, checkpoint_every=100_000, checkpoint_interval=3600)\n"
                f"for _ in range({tail}): kb.tell('kb_project(triple(tracebot:later, tracebot:p, tracebot:q))')\n"
                f"os._exit(0)")
        subprocess.run([sys.executable, "-c", code], check=True, timeout=300)
    kb = KnowledgeBase(data_dir=data, store=pg_url, checkpoint_every=100_000, checkpoint_interval=3600)
    try:
        journal = kb._journal
        assert journal is not None
        # the crash's entries are replayed and added to the frontier (twice), and the last tile's read
        assert journal.rows_read <= 2 * tail + (kb.tx % TILE) + 1
        # one checkpoint an episode end, 140 and more: none listed, the newest read
        assert journal.store.notes.listed == 0 and len(journal.store.notes.sizes()) >= 140
        if not tail:
            assert exports.export(kb, episodes[3], "turtle").content == first
        assert kb.audit_bundle([1, kb.tx])["entries"][1]["seq"] == kb.tx
    finally:
        kb.close()


def test_a_reader_uses_the_index_and_creates_no_file(tmp_path: Path) -> None:
    rng = random.Random(5)
    writer = Journal(open_store(tmp_path), cache_dir=tmp_path)
    writer.append(entries(1, 2500, rng))
    assert writer.index_mentions() == 2500
    writer.append(entries(2501, 30, rng))
    checkpointed(tmp_path, writer)
    writer.close()
    files = sorted(p.name for p in tmp_path.rglob("*"))
    reader = Journal(open_store(tmp_path, read_only=True), read_only=True, cache_dir=tmp_path)
    wanted = {IRIS[5]}
    found = reader.mentioning(wanted)
    assert reader.rows_read <= 30 + len(found) + 2  # the index's, then the 30 entries after it
    assert found == scanned(reader, wanted)
    seqs = [1, 2048, 2530]
    assert reader.inclusion_proofs(seqs, 2530) == fresh_proofs(reader, seqs, 2530)
    reader.close()
    assert sorted(p.name for p in tmp_path.rglob("*")) == files
    # without an index file a reader keeps one in memory: a second call reads nothing more
    (tmp_path / MENTIONS_NAME).unlink()
    reader = Journal(open_store(tmp_path, read_only=True), read_only=True, cache_dir=tmp_path)
    assert reader.mentioning(wanted) == found
    before = reader.rows_read
    assert reader.mentioning(wanted) == found and reader.rows_read - before <= len(found) + 2
    reader.close()
    assert not (tmp_path / MENTIONS_NAME).exists()


def test_iris_that_share_a_key_are_told_apart(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A key is 8 bytes of a digest: two IRIs may share one.  Made to share it always here, the
    index names every entry as a candidate and the journal keeps only those quoting the IRI."""
    from tracekb.kb.trail import journal as journal_module

    monkeypatch.setattr(journal_module, "key", lambda iri: 7)
    rng = random.Random(9)
    journal = Journal(open_store(tmp_path), cache_dir=tmp_path)
    journal.append(entries(1, 300, rng))
    for wanted in ({IRIS[0]}, {IRIS[1], IRIS[2]}, {"http://example.org/ns#never"}):
        assert journal.mentioning(wanted) == scanned(journal, wanted)
    journal.close()


class Recording:
    """A store that records the SQL of each query it is given (and otherwise is the store)."""

    def __init__(self, store) -> None:
        self._store = store
        self.queries: list[str] = []

    def __getattr__(self, name: str):
        return getattr(self._store, name)

    def query(self, sql: str, params: tuple = (), batch: int = 2000):
        self.queries.append(sql)
        return self._store.query(sql, params, batch)


def test_a_start_reads_leaves_not_the_entries_content(tmp_path: Path) -> None:
    """The entries after the checkpoint and the last tile's are read for their leaf hashes only:
    an entry can hold a tell of a thousand facts, which a start must not pull into memory."""
    rng = random.Random(2)
    journal = Journal(open_store(tmp_path), cache_dir=tmp_path)
    journal.append(entries(1, TILE + 500, rng))
    checkpointed(tmp_path, journal)
    journal.append(entries(TILE + 501, 20, rng))
    journal.close()
    store = Recording(open_store(tmp_path))
    reopened = Journal(store, frontier=load_frontier(store.notes), cache_dir=tmp_path)
    assert reopened.rows_read == 20 + 520 and store.queries  # after the checkpoint; the last tile
    assert not [sql for sql in store.queries if "changes" in sql or "query" in sql], store.queries
    reopened.close()


def test_a_follower_reads_the_entries_it_checks_a_few_hundred_at_a_time(tmp_path: Path) -> None:
    """A long catch-up reads whole rows (their leaf is checked against them): in batches of a few
    hundred, as recovery's replay does, since an entry can hold a tell of a thousand facts."""
    rng = random.Random(4)
    journal = Journal(open_store(tmp_path), cache_dir=tmp_path)
    journal.append(entries(1, 1500, rng))
    batches = [len(batch) for batch in journal.stored(after=10)]
    assert sum(batches) == 1490 and max(batches) <= 200
    journal.close()


def test_the_newest_checkpoint_of_a_directory_is_found_without_listing_it(tmp_path: Path) -> None:
    from tracekb.kb.trail.sqlite_store import FRONTIER_NAME

    rng = random.Random(6)
    journal = Journal(open_store(tmp_path), cache_dir=tmp_path)
    for first in range(1, 51, 10):
        journal.append(entries(first, 10, rng))
        checkpointed(tmp_path, journal)
    journal.close()
    store = open_store(tmp_path)
    try:
        notes = store.notes
        assert notes.newest() == 50 and notes.listed == 0  # the frontier file names it
        assert notes.sizes(after=30) == [40, 50]
        assert notes.sizes() == [10, 20, 30, 40, 50]  # verify's: every one
        notes.listed = 0
        next(tmp_path.rglob(FRONTIER_NAME)).unlink()  # a directory from before that file
        assert notes.newest() == 50 and notes.listed == 5
    finally:
        store.close()
