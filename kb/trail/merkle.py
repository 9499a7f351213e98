"""The RFC 6962 / RFC 9162 Merkle tree over journal entries.

A leaf hash is SHA-256(0x00 || entry bytes), an interior node
SHA-256(0x01 || left || right); the tree over n leaves splits at the largest
power of two below n (RFC 9162 section 2.1.1), the empty tree's hash is
SHA-256 of nothing.  `Frontier` keeps only the right edge of the tree, so
appending and taking the root cost O(log n).  Proofs are generated from a
sequence of leaf hashes and verified with the RFC's algorithms (sections
2.1.3.2 and 2.1.4.2).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from hashlib import sha256

EMPTY_ROOT = sha256(b"").digest()


def leaf_hash(data: bytes) -> bytes:
    return sha256(b"\x00" + data).digest()


def node_hash(left: bytes, right: bytes) -> bytes:
    return sha256(b"\x01" + left + right).digest()


def split(n: int) -> int:
    """The largest power of two smaller than n (n >= 2)."""
    return 1 << ((n - 1).bit_length() - 1)


class Frontier:
    """The roots of the maximal perfect subtrees of a growing tree, left to right."""

    def __init__(self, size: int = 0, subtrees: Sequence[bytes] = ()) -> None:
        if len(subtrees) != bin(size).count("1"):
            raise ValueError(f"a tree of {size} leaves has {bin(size).count('1')} perfect subtrees, not {len(subtrees)}")
        self.size = size
        self.subtrees = list(subtrees)

    def append(self, leaf: bytes) -> None:
        """Adds a leaf hash; merges equal-height subtrees (one per trailing 1 bit of size)."""
        node = leaf
        size = self.size
        while size & 1:
            node = node_hash(self.subtrees.pop(), node)
            size >>= 1
        self.subtrees.append(node)
        self.size += 1

    def root(self) -> bytes:
        if not self.subtrees:
            return EMPTY_ROOT
        node = self.subtrees[-1]
        for left in reversed(self.subtrees[:-1]):
            node = node_hash(left, node)
        return node


def root(leaves: Sequence[bytes]) -> bytes:
    """MTH(D[n]) of leaf hashes."""
    frontier = Frontier()
    for leaf in leaves:
        frontier.append(leaf)
    return frontier.root()


class Tree:
    """A whole tree over leaf hashes, for generating proofs.

    Level h holds the hashes of leaves [j * 2**h, (j + 1) * 2**h) cut at the
    size, which are exactly the RFC's subtrees: a last node without a sibling
    moves up a level unchanged.  Levels are kept as concatenated 32-byte
    hashes, so a million leaves take 64 MB.  It grows with `extend`, and proves
    inclusion and consistency for any size up to its own."""

    def __init__(self, leaves: Sequence[bytes] | bytes | bytearray = b"") -> None:
        """`leaves` are leaf hashes, or them packed (32 bytes each) in one buffer."""
        self.size = 0
        self.levels: list[bytearray] = [bytearray()]
        self.extend(leaves)

    def extend(self, leaves: Sequence[bytes] | bytes | bytearray) -> None:
        """Appends leaf hashes.  Complete subtrees never change, so each level is rehashed only
        from the parent of its first changed node on: k leaves onto n cost O(k + log n)."""
        added = bytes(leaves) if isinstance(leaves, (bytes, bytearray)) else b"".join(leaves)
        if not added:
            return
        dirty = self.size  # the first node of the level below that changed
        self.levels[0] += added
        self.size = len(self.levels[0]) // 32
        height = 0
        while len(self.levels[height]) > 32:
            below = self.levels[height]
            count = len(below) // 32
            first = dirty // 2
            if height + 1 == len(self.levels):
                self.levels.append(bytearray())
            above = self.levels[height + 1]
            del above[32 * first:]
            for i in range(2 * first, count - 1, 2):
                above += node_hash(below[32 * i:32 * i + 32], below[32 * i + 32:32 * i + 64])
            if count & 1:
                above += below[-32:]
            dirty = first
            height += 1

    def node(self, height: int, index: int) -> bytes:
        return bytes(self.levels[height][32 * index:32 * index + 32])

    def root(self) -> bytes:
        return self.node(len(self.levels) - 1, 0) if self.size else EMPTY_ROOT

    def subtree(self, start: int, end: int) -> bytes:
        """MTH(D[start:end]) for the ranges the RFC's recursion visits."""
        n = end - start
        height = (n - 1).bit_length()
        if start % (1 << height) == 0 and (n == 1 << height or end == self.size):
            return self.node(height, start >> height)
        k = split(n)
        return node_hash(self.subtree(start, start + k), self.subtree(start + k, end))

    def inclusion_proof(self, index: int, size: int | None = None) -> list[bytes]:
        """PATH(index, D[:size]): the audit path of leaf `index` (0-based)."""
        size = self.size if size is None else size
        if not 0 <= index < size <= self.size:
            raise ValueError(f"no leaf {index} in a tree of {size}")
        return audit_path(index, size, self.subtree)

    def consistency_proof(self, old_size: int, size: int | None = None) -> list[bytes]:
        """PROOF(old_size, D[:size]) of RFC 9162 section 2.1.4.1."""
        size = self.size if size is None else size
        if not 0 < old_size <= size <= self.size:
            raise ValueError(f"no consistency proof from {old_size} to {size}")

        def subproof(m: int, start: int, end: int, complete: bool) -> list[bytes]:
            if m == end - start:
                return [] if complete else [self.subtree(start, end)]
            k = split(end - start)
            if m <= k:
                return subproof(m, start, start + k, complete) + [self.subtree(start + k, end)]
            return subproof(m - k, start + k, end, False) + [self.subtree(start, start + k)]

        return subproof(old_size, 0, size, True)


def audit_path(index: int, size: int, subtree: Callable[[int, int], bytes]) -> list[bytes]:
    """PATH(index, D[:size]) of RFC 9162 section 2.1.3.1, with MTH(D[start:end]) from `subtree`
    (a whole tree's, or one read from persisted tiles); `index` is within `size`."""
    path: list[bytes] = []
    start, end = 0, size
    while end - start > 1:
        k = split(end - start)
        if index < start + k:
            path.append(subtree(start + k, end))
            end = start + k
        else:
            path.append(subtree(start, start + k))
            start += k
    path.reverse()
    return path


def verify_inclusion(leaf: bytes, index: int, size: int, path: Sequence[bytes], root_hash: bytes) -> bool:
    """RFC 9162 section 2.1.3.2."""
    if not 0 <= index < size:
        return False
    fn, sn, r = index, size - 1, leaf
    for p in path:
        if sn == 0:
            return False
        if fn & 1 or fn == sn:
            r = node_hash(p, r)
            if not fn & 1:
                while fn and not fn & 1:
                    fn >>= 1
                    sn >>= 1
        else:
            r = node_hash(r, p)
        fn >>= 1
        sn >>= 1
    return sn == 0 and r == root_hash


def verify_consistency(old_size: int, size: int, old_root: bytes, root_hash: bytes, proof: Sequence[bytes]) -> bool:
    """RFC 9162 section 2.1.4.2 (old_size == size needs an empty proof and equal roots)."""
    if not 0 < old_size <= size:
        return False
    if old_size == size:
        return not proof and old_root == root_hash
    path = list(proof)
    if old_size & (old_size - 1) == 0:
        path.insert(0, old_root)
    if not path:
        return False
    fn, sn = old_size - 1, size - 1
    while fn & 1:
        fn >>= 1
        sn >>= 1
    fr = sr = path[0]
    for c in path[1:]:
        if sn == 0:
            return False
        if fn & 1 or fn == sn:
            fr = node_hash(c, fr)
            sr = node_hash(c, sr)
            if not fn & 1:
                while fn and not fn & 1:
                    fn >>= 1
                    sn >>= 1
        else:
            sr = node_hash(sr, c)
        fn >>= 1
        sn >>= 1
    return sn == 0 and fr == old_root and sr == root_hash
