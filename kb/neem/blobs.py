"""Sensor evidence, stored content-addressed: `<data>/blobs/<sha256 hex>`.

A blob's name is the SHA-256 of its bytes, so a stored blob cannot change without its name
changing, storing the same bytes twice stores them once, and a verification action refers
to its evidence as `"sha256:<hex>"` (`tracebot:hasEvidence`). A write goes to a temporary
file in the same directory, is fsynced, renamed into place and the directory fsynced: a
blob is either whole under its name or absent. Blobs are never deleted or replaced. The
media type given with the first upload is kept beside it (`<hex>.type`).
"""

from __future__ import annotations

import hashlib
import os
import re
from pathlib import Path

from tracekb.kb.errors import NotFound, QueryError
from tracekb.kb.files import write_durably

DEFAULT_MAX_BYTES = 64 << 20
DEFAULT_MEDIA_TYPE = "application/octet-stream"
_HEX = re.compile(r"[0-9a-f]{64}\Z")
_MEDIA_TYPE = re.compile(r"[A-Za-z0-9][A-Za-z0-9!#$&^_.+-]*/[A-Za-z0-9][A-Za-z0-9!#$&^_.+-]*\Z")


def digest(data: bytes) -> str:
    """The SHA-256 hex digest of `data`: a blob's name."""
    return hashlib.sha256(data).hexdigest()


def reference(sha256: str) -> str:
    """How evidence is linked from a verification action: `"sha256:<hex>"`."""
    return "sha256:" + sha256


class BlobStore:
    """Content-addressed files under `root`; blobs larger than `max_bytes` are refused."""

    def __init__(self, root: str | os.PathLike[str], max_bytes: int = DEFAULT_MAX_BYTES) -> None:
        self.root = Path(root)
        self.max_bytes = max_bytes

    def put(self, data: bytes, media_type: str = DEFAULT_MEDIA_TYPE) -> tuple[str, bool]:
        """Stores `data` durably; returns its SHA-256 hex name and whether it was new."""
        if len(data) > self.max_bytes:
            raise QueryError("resource_error", f"blob of {len(data)} bytes exceeds the limit of {self.max_bytes}")
        if not _MEDIA_TYPE.match(media_type) or len(media_type) > 255:
            raise QueryError("domain_error", f"not a media type: {media_type!r} (type/subtype)")
        name = digest(data)
        path = self.root / name
        if path.is_file():
            return name, False
        self.root.mkdir(parents=True, exist_ok=True)
        write_durably(self.root / (name + ".type"), media_type.encode())
        write_durably(path, data)
        return name, True

    def get(self, sha256: str) -> bytes:
        """The bytes named `sha256`; `NotFound` when absent, `domain_error` for a bad name.

        The content is checked against its name, so a damaged file is never served."""
        path = self._path(sha256)
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            raise NotFound(f"no blob {sha256}") from None
        if digest(data) != sha256:
            raise QueryError("integrity_error", f"blob {sha256} is damaged: its content no longer matches its name")
        return data

    def media_type(self, sha256: str) -> str:
        """The media type the blob was first stored with."""
        try:
            return (self._path(sha256).parent / (sha256 + ".type")).read_text()
        except FileNotFoundError:
            return DEFAULT_MEDIA_TYPE

    def exists(self, sha256: str) -> bool:
        """Whether a blob with this name is stored."""
        return self._path(sha256).is_file()

    def _path(self, sha256: str) -> Path:
        if not isinstance(sha256, str) or not _HEX.match(sha256):
            raise QueryError("domain_error", f"not a SHA-256 hex digest: {sha256!r} (64 lower-case hex digits)")
        return self.root / sha256
