"""The journal's incremental reads: the entries mentioning an IRI and the proofs of a bundle
come from structures extended with the entries committed since the last call, and must say
exactly what reading the whole journal says."""

from __future__ import annotations

import random
from pathlib import Path

from tracekb.kb.trail import merkle
from tracekb.kb.trail.journal import Entry, Journal

IRIS = [f"http://example.org/ns#thing_{i}" for i in range(12)]


def change(rng: random.Random) -> str:
    picked = rng.sample(IRIS, rng.randint(0, 3))
    return "[" + ",".join(f"add(pos,'{iri}','http://example.org/ns#p',\"it's\")" for iri in picked) + "]"


def scanned(journal: Journal, iris: set[str]) -> list[int]:
    return [row[0] for rows in journal.rows() for row in rows
            if not iris.isdisjoint(row[8].split("'")) or not iris.isdisjoint(row[7].split("'"))]


def test_mentioning_answers_as_a_full_read_does_across_commits(tmp_path: Path) -> None:
    rng = random.Random(7)
    journal = Journal(tmp_path / "journal.sqlite")
    seq = 0
    for _ in range(6):
        batch = []
        for _ in range(rng.randint(1, 40)):
            seq += 1
            batch.append(Entry(seq, float(seq), "robot", "tell", None, f"q('{rng.choice(IRIS)}')", change(rng)))
        journal.append(batch)
        for _ in range(5):
            wanted = set(rng.sample(IRIS, rng.randint(1, 3)))
            assert journal.mentioning(wanted) == scanned(journal, wanted)
    assert journal.mentioning({"http://example.org/ns#never"}) == []
    # an atom without a colon is not indexed: read the whole journal for it
    assert journal.mentioning({"robot"}) == [] and journal.mentioning({"it"}) == []
    journal.close()


def test_a_read_only_journal_indexes_what_was_committed(tmp_path: Path) -> None:
    writer = Journal(tmp_path / "journal.sqlite")
    writer.append([Entry(1, 1.0, "robot", "tell", None, "q", f"[add(pos,'{IRIS[0]}',p,o)]")])
    writer.close()
    reader = Journal(tmp_path / "journal.sqlite", read_only=True)
    assert reader.mentioning({IRIS[0]}) == [1] and reader.mentioning({IRIS[1]}) == []
    reader.close()


def test_bundle_proofs_from_the_kept_tree_match_a_tree_built_afresh(tmp_path: Path) -> None:
    journal = Journal(tmp_path / "journal.sqlite")
    seq = 0
    for size in (1, 5, 33, 34, 100):
        journal.append([Entry(s, float(s), "robot", "tell", None, "q", "[]") for s in range(seq + 1, size + 1)])
        seq = size
        fresh = merkle.Tree([leaf for batch in journal.leaves() for leaf in batch])
        for upto in {1, size // 2 or 1, size}:
            seqs = list(range(1, upto + 1, 3))
            assert journal.inclusion_proofs(seqs, upto) == [fresh.inclusion_proof(s - 1, upto) for s in seqs]
    journal.close()
