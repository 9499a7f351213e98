"""The Merkle tree kept for inclusion proofs, at a cost that does not grow with the journal.

The tree over n leaves is cut into tiles of `TILE` (1024) leaves.  Only the root of each
complete tile is kept, in memory and in a file beside the journal (`tree.tiles`, 32 bytes a
tile, appended as tiles complete); the leaves themselves are read from the store, one tile
at a time, when a proof needs them.  A proof of one entry reads at most two tiles (its own
and the incomplete last one) and hashes O(TILE + log n).

The file is a cache, never trusted: at open its tiles must give the subtrees of the tree's
right edge (`Frontier`, saved with the newest signed checkpoint) at the heights of a tile and
above.  When they do not (a damaged or foreign file), it is rebuilt from the store's leaves,
which is the only case that reads the whole journal.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from pathlib import Path

from .merkle import Frontier, Tree, audit_path, node_hash, split

TILE_HEIGHT = 10
TILE = 1 << TILE_HEIGHT
TILES_NAME = "tree.tiles"

#: reads the packed leaf hashes of the entries in (after, upto]
LeavesOf = Callable[[int, int], bytes]


def tile_roots(leaves: bytes) -> list[bytes]:
    """The roots of the complete tiles of packed leaf hashes (a trailing partial tile is left out)."""
    return [Tree(leaves[32 * start:32 * (start + TILE)]).root() for start in range(0, len(leaves) // 32 - TILE + 1, TILE)]


class ProofTree:
    """Inclusion proofs over the first `size` entries, from the tile roots and the store's leaves.

    Not thread-safe: the journal calls it under its tree lock, and `grow` under its commit lock."""

    def __init__(self, leaves_of: LeavesOf, path: Path | None = None) -> None:
        """`path` is the tile file (None: the tiles are kept in memory only)."""
        self._leaves_of = leaves_of
        self._path = path
        self._writable = False  # the writer's tree: it grows with each commit and writes the file
        self._tiles = Tree()  # level 0 holds the tile roots: its nodes are the tree's at TILE_HEIGHT and above
        self._tail = bytearray()  # the leaves after the last complete tile, when the writer keeps them
        self._size = 0  # leaves covered by tiles and tail

    @property
    def tiles(self) -> int:
        return self._tiles.size

    def open(self, frontier: Frontier | None, writer: bool) -> None:
        """Loads the tile file and checks it against `frontier` (the tree's right edge), reading
        from the store only the tiles the file lacks; rebuilds it when it does not fit.  A
        `writer`'s frontier is the journal's own, which `grow` then follows.  With `frontier`
        None (a reader whose checkpoint is unreadable) nothing is loaded: the tiles are read
        from the store as proofs need them."""
        self._writable = writer
        if frontier is None:
            return
        complete = frontier.size >> TILE_HEIGHT
        data = self._read()
        kept = min(len(data) // 32, complete)
        roots = data[:32 * kept] + self._roots(kept, complete)
        if not _fits(roots, frontier):
            roots = self._roots(0, complete)
            kept = 0
        self._tiles = Tree(roots)
        if len(data) != len(roots) or kept < complete:
            self._write(roots[32 * kept:], kept)
        self._size = complete * TILE
        if self._writable:
            self._tail = bytearray(self._leaves_of(self._size, frontier.size))
            self._size = frontier.size

    def grow(self, leaves: Iterable[bytes]) -> None:
        """Adds the leaves of newly committed entries (a writer's journal only)."""
        if not self._writable:
            return
        start = self._tiles.size
        for leaf in leaves:
            self._tail += leaf
            self._size += 1
            if len(self._tail) == 32 * TILE:
                self._tiles.extend([Tree(bytes(self._tail)).root()])
                self._tail.clear()
        if self._tiles.size > start:
            self._write(b"".join(self._tiles.node(0, i) for i in range(start, self._tiles.size)), start)

    def inclusion_proofs(self, indexes: list[int], size: int) -> list[list[bytes]]:
        """PATH(index, D[:size]) of each 0-based leaf index (RFC 9162 section 2.1.3.1)."""
        self._cover(size)
        tiles: dict[int, Tree] = {}

        def tile(number: int) -> Tree:
            """The tree of tile `number`, cut at `size`."""
            if number not in tiles:
                start = number * TILE
                tiles[number] = Tree(self._leaves(start, min(start + TILE, size)))
            return tiles[number]

        def subtree(start: int, end: int) -> bytes:
            n = end - start
            height = (n - 1).bit_length()
            if start % (1 << height) == 0 and n == 1 << height:  # a perfect, aligned subtree
                if height >= TILE_HEIGHT:
                    return self._tiles.node(height - TILE_HEIGHT, start >> height)
                base = start & ~(TILE - 1)
                return tile(start >> TILE_HEIGHT).subtree(start - base, end - base)
            if start >> TILE_HEIGHT == (end - 1) >> TILE_HEIGHT:  # inside one tile (the last, cut)
                base = start & ~(TILE - 1)
                return tile(start >> TILE_HEIGHT).subtree(start - base, end - base)
            k = split(n)
            return node_hash(subtree(start, start + k), subtree(start + k, end))

        proofs = []
        for index in indexes:
            if not 0 <= index < size:
                raise ValueError(f"no leaf {index} in a tree of {size}")
            proofs.append(audit_path(index, size, subtree))
        return proofs

    def _cover(self, size: int) -> None:
        """Makes sure every tile complete within `size` is known (a read-only journal reads
        the ones it lacks from the store; a writer's has them all)."""
        complete = size >> TILE_HEIGHT
        if complete > self._tiles.size:
            self._tiles.extend(self._roots(self._tiles.size, complete))

    def _roots(self, first: int, end: int, chunk: int = 64) -> bytes:
        """The packed roots of tiles [first, end), from the store's leaves, `chunk` tiles at a time
        (so a rebuild holds 2 MB of leaves, not the whole journal's)."""
        return b"".join(b"".join(tile_roots(self._leaves_of(start * TILE, min(start + chunk, end) * TILE)))
                        for start in range(first, end, chunk))

    def _leaves(self, after: int, upto: int) -> bytes:
        """Packed leaves (after, upto]: from the kept tail when it holds them, else from the store."""
        tail_start = self._size - len(self._tail) // 32
        if self._tail and after >= tail_start and upto <= self._size:
            return bytes(self._tail[32 * (after - tail_start):32 * (upto - tail_start)])
        return self._leaves_of(after, upto)

    def _read(self) -> bytes:
        if self._path is None:
            return b""
        try:
            data = self._path.read_bytes()
        except OSError:
            return b""
        return data[:len(data) - len(data) % 32]  # a torn last write is dropped (and then rewritten)

    def _write(self, roots: bytes, start: int) -> None:
        """Writes tile roots at tile `start`, dropping any after them.  Not synced: the file is
        checked at each open, and rebuilt when it does not fit."""
        if not self._writable or self._path is None:
            return
        try:
            fd = os.open(self._path, os.O_RDWR | os.O_CREAT, 0o600)
            with os.fdopen(fd, "r+b") as out:
                out.seek(32 * start)
                out.write(roots)
                out.truncate()
        except OSError:
            pass  # a cache that cannot be written is rebuilt from the store at the next open


def _fits(roots: bytes, frontier: Frontier) -> bool:
    """Whether tile roots give the frontier's subtrees at tile height and above."""
    count = len(roots) // 32
    if count != frontier.size >> TILE_HEIGHT:
        return False
    upper = Frontier()
    for i in range(count):
        upper.append(roots[32 * i:32 * i + 32])
    return upper.subtrees == frontier.subtrees[:len(upper.subtrees)]
