"""The RFC 6962 / 9162 Merkle tree of `tracekb.kb.trail.merkle`: published test vectors and pymerkle as a reference.

The vectors are the certificate-transparency reference test data
(merkle_tree_test.cc / RFC 9162's examples): eight leaves, the root of every
prefix, audit paths and consistency proofs.
"""

from __future__ import annotations

import os
import random

import pymerkle
import pytest

from tracekb.kb.trail import merkle

LEAVES = [b"", b"\x00", b"\x10", b"\x20\x21", b"\x30\x31", b"\x40\x41\x42\x43",
          b"\x50\x51\x52\x53\x54\x55\x56\x57", bytes(range(0x60, 0x70))]

EMPTY_ROOT = "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
ROOTS = [
    "6e340b9cffb37a989ca544e6bb780a2c78901d3fb33738768511a30617afa01d",
    "fac54203e7cc696cf0dfcb42c92a1d9dbaf70ad9e621f4bd8d98662f00e3c125",
    "aeb6bcfe274b70a14fb067a5e5578264db0fa9b51af5e0ba159158f329e06e77",
    "d37ee418976dd95753c1c73862b9398fa2a2cf9b4ff0fdfe8b30cd95209614b7",
    "4e3bbb1f7b478dcfe71fb631631519a3bca12c9aefca1612bfce4c13a86264d4",
    "76e67dadbcdf1e10e1b74ddc608abd2f98dfb16fbce75277b5232a127f2087ef",
    "ddb89be403809e325750d3d263cd78929c2942b7942a34b77e122c9594a74c8c",
    "5dc9da79a70659a9ad559cb701ded9a2ab9d823aad2f4960cfe370eff4604328",
]

# (leaf index, tree size, audit path)
INCLUSION = [
    (0, 1, []),
    (0, 8, ["96a296d224f285c67bee93c30f8a309157f0daa35dc5b87e410b78630a09cfc7",
            "5f083f0a1a33ca076a95279832580db3e0ef4584bdff1f54c8a360f50de3031e",
            "6b47aaf29ee3c2af9af889bc1fb9254dabd31177f16232dd6aab035ca39bf6e4"]),
    (5, 8, ["bc1a0643b12e4d2d7c77918f44e0f4f79a838b6cf9ec5b5c283e1f4d88599e6b",
            "ca854ea128ed050b41b35ffc1b87b8eb2bde461e9e3b5596ece6b9d5975a0ae0",
            "d37ee418976dd95753c1c73862b9398fa2a2cf9b4ff0fdfe8b30cd95209614b7"]),
    (2, 3, ["fac54203e7cc696cf0dfcb42c92a1d9dbaf70ad9e621f4bd8d98662f00e3c125"]),
    (1, 5, ["6e340b9cffb37a989ca544e6bb780a2c78901d3fb33738768511a30617afa01d",
            "5f083f0a1a33ca076a95279832580db3e0ef4584bdff1f54c8a360f50de3031e",
            "bc1a0643b12e4d2d7c77918f44e0f4f79a838b6cf9ec5b5c283e1f4d88599e6b"]),
]

# (old size, new size, consistency proof)
CONSISTENCY = [
    (1, 1, []),
    (1, 8, ["96a296d224f285c67bee93c30f8a309157f0daa35dc5b87e410b78630a09cfc7",
            "5f083f0a1a33ca076a95279832580db3e0ef4584bdff1f54c8a360f50de3031e",
            "6b47aaf29ee3c2af9af889bc1fb9254dabd31177f16232dd6aab035ca39bf6e4"]),
    (6, 8, ["0ebc5d3437fbe2db158b9f126a1d118e308181031d0a949f8dededebc558ef6a",
            "ca854ea128ed050b41b35ffc1b87b8eb2bde461e9e3b5596ece6b9d5975a0ae0",
            "d37ee418976dd95753c1c73862b9398fa2a2cf9b4ff0fdfe8b30cd95209614b7"]),
    (2, 5, ["5f083f0a1a33ca076a95279832580db3e0ef4584bdff1f54c8a360f50de3031e",
            "bc1a0643b12e4d2d7c77918f44e0f4f79a838b6cf9ec5b5c283e1f4d88599e6b"]),
]

HASHES = [merkle.leaf_hash(leaf) for leaf in LEAVES]


def hexes(hashes: list[bytes]) -> list[str]:
    return [h.hex() for h in hashes]


def test_empty_tree_root_is_sha256_of_nothing():
    assert merkle.root([]).hex() == EMPTY_ROOT
    assert merkle.Frontier().root().hex() == EMPTY_ROOT


@pytest.mark.parametrize("size", range(1, 9))
def test_roots_of_the_reference_vectors(size):
    assert merkle.root(HASHES[:size]).hex() == ROOTS[size - 1]
    assert merkle.Tree(HASHES[:size]).root().hex() == ROOTS[size - 1]


def test_frontier_gives_every_prefix_root_while_appending():
    frontier = merkle.Frontier()
    for size, leaf in enumerate(HASHES, start=1):
        frontier.append(leaf)
        assert frontier.size == size
        assert frontier.root().hex() == ROOTS[size - 1]
        assert len(frontier.subtrees) == bin(size).count("1")


def test_frontier_restored_from_its_subtrees_continues_the_same_tree():
    grown = merkle.Frontier()
    for leaf in HASHES[:5]:
        grown.append(leaf)
    restored = merkle.Frontier(grown.size, grown.subtrees)
    for leaf in HASHES[5:]:
        restored.append(leaf)
    assert restored.root().hex() == ROOTS[7]
    with pytest.raises(ValueError):
        merkle.Frontier(5, grown.subtrees[:1])


@pytest.mark.parametrize("index, size, path", INCLUSION)
def test_inclusion_paths_of_the_reference_vectors(index, size, path):
    tree = merkle.Tree(HASHES[:size])
    assert hexes(tree.inclusion_proof(index)) == path
    root = bytes.fromhex(ROOTS[size - 1])
    proof = [bytes.fromhex(h) for h in path]
    assert merkle.verify_inclusion(HASHES[index], index, size, proof, root)


@pytest.mark.parametrize("index, size, path", [v for v in INCLUSION if v[2]])
def test_inclusion_verification_rejects_tampering(index, size, path):
    root = bytes.fromhex(ROOTS[size - 1])
    proof = [bytes.fromhex(h) for h in path]
    other = HASHES[(index + 1) % size]
    assert not merkle.verify_inclusion(other, index, size, proof, root)            # another leaf
    assert not merkle.verify_inclusion(HASHES[index], index, size, proof[:-1], root)  # path cut short
    assert not merkle.verify_inclusion(HASHES[index], index, size, proof + [root], root)  # too long
    assert not merkle.verify_inclusion(HASHES[index], size, size, proof, root)      # index out of range
    flipped = [bytes([proof[0][0] ^ 1]) + proof[0][1:], *proof[1:]]
    assert not merkle.verify_inclusion(HASHES[index], index, size, flipped, root)


@pytest.mark.parametrize("old, size, proof", CONSISTENCY)
def test_consistency_proofs_of_the_reference_vectors(old, size, proof):
    tree = merkle.Tree(HASHES[:size])
    assert hexes(tree.consistency_proof(old)) == proof
    old_root, new_root = bytes.fromhex(ROOTS[old - 1]), bytes.fromhex(ROOTS[size - 1])
    hashes = [bytes.fromhex(h) for h in proof]
    assert merkle.verify_consistency(old, size, old_root, new_root, hashes)


@pytest.mark.parametrize("old, size, proof", [v for v in CONSISTENCY if v[2]])
def test_consistency_verification_rejects_tampering(old, size, proof):
    old_root, new_root = bytes.fromhex(ROOTS[old - 1]), bytes.fromhex(ROOTS[size - 1])
    hashes = [bytes.fromhex(h) for h in proof]
    assert not merkle.verify_consistency(old, size, new_root, new_root, hashes)
    assert not merkle.verify_consistency(old, size, old_root, old_root, hashes)
    assert not merkle.verify_consistency(old, size, old_root, new_root, hashes[:-1])
    assert not merkle.verify_consistency(old, size, old_root, new_root, [hashes[0][::-1], *hashes[1:]])
    assert not merkle.verify_consistency(size, old, new_root, old_root, hashes)


def reference(data: list[bytes]) -> pymerkle.InmemoryTree:
    tree = pymerkle.InmemoryTree(algorithm="sha256")
    for item in data:
        tree.append_entry(item)
    return tree


@pytest.mark.parametrize("seed", range(6))
def test_agrees_with_pymerkle_on_random_trees(seed):
    rng = random.Random(seed)
    size = rng.randint(1, 300)
    data = [rng.randbytes(rng.randint(0, 40)) for _ in range(size)]
    ref = reference(data)
    hashes = [merkle.leaf_hash(d) for d in data]
    assert hashes == [ref.get_leaf(i + 1) for i in range(size)]
    tree = merkle.Tree(hashes)
    assert tree.root() == merkle.root(hashes) == ref.get_root()
    for _ in range(20):
        index = rng.randrange(size)
        smaller = rng.randint(index + 1, size)
        ours = merkle.Tree(hashes[:smaller]).inclusion_proof(index)
        theirs = ref.prove_inclusion(index + 1, smaller)
        assert theirs.path == [hashes[index], *ours]  # pymerkle's path starts with the leaf itself
        assert merkle.verify_inclusion(hashes[index], index, smaller, ours, ref.get_root(smaller))
        old = rng.randint(1, size)
        proof = tree.consistency_proof(old)
        pymerkle.verify_consistency(ref.get_root(old), ref.get_root(size), ref.prove_consistency(old, size))
        assert merkle.verify_consistency(old, size, ref.get_root(old), ref.get_root(size), proof)


def test_tree_proofs_against_a_smaller_size_match_the_smaller_tree():
    hashes = [merkle.leaf_hash(os.urandom(8)) for _ in range(77)]
    big = merkle.Tree(hashes)
    for size in (1, 2, 31, 32, 33, 64, 76):
        small = merkle.Tree(hashes[:size])
        for index in range(0, size, 7):
            assert big.inclusion_proof(index, size) == small.inclusion_proof(index)
        for old in range(1, size + 1, 5):
            assert big.consistency_proof(old, size) == small.consistency_proof(old)


@pytest.mark.parametrize("seed", range(20))
def test_a_tree_grown_piece_by_piece_is_the_tree_built_at_once(seed):
    """`extend` rehashes only each level's tail; the result must be the same tree, whose root
    is the frontier's and whose proofs pymerkle accepts."""
    rng = random.Random(seed)
    size = rng.randint(1, 300)
    data = [rng.randbytes(rng.randint(0, 40)) for _ in range(size)]
    hashes = [merkle.leaf_hash(d) for d in data]
    grown, done = merkle.Tree(), 0
    while done < size:
        step = rng.randint(1, 40)
        grown.extend(hashes[done:done + step])
        done = min(size, done + step)
        assert grown.size == done and grown.root() == merkle.root(hashes[:done])
    assert [bytes(level) for level in grown.levels] == [bytes(level) for level in merkle.Tree(hashes).levels]
    ref = reference(data)
    for _ in range(10):
        index = rng.randrange(size)
        smaller = rng.randint(index + 1, size)
        assert ref.prove_inclusion(index + 1, smaller).path == [hashes[index], *grown.inclusion_proof(index, smaller)]
