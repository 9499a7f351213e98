"""Sensor evidence for verifications: `Blob`, and the durable spool of blobs not yet uploaded.

```python
ep.verify("seal_intact", True, score=0.93, evidence=[Blob(png_bytes, "image/png")])
```

A blob is named by the SHA-256 of its bytes, computed here, so the verification's tell
(`triple(A, tracebot:hasEvidence, "sha256:<hex>")`) is self-contained like every traced tell
(`client.neem`) and can wait in the outbox while the KB is unreachable. The bytes must not
be lost either: `record_blob` first writes the blob to the spool, a directory beside the
outbox (`<outbox>.blobs/`, each file written to a temporary name, fsynced and renamed), and
every delivery of the outbox uploads the spooled blobs before the queued tells. So the KB
never holds a verification whose evidence was not uploaded first, and a blob leaves the
spool only once the KB acknowledged it (uploading is idempotent: the same bytes have the
same name). A blob the KB refuses for good (413: larger than its body limit) is moved to
`<outbox>.blobs/rejected/` and logged; the tell that references it is still delivered.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

DEFAULT_MEDIA_TYPE = "application/octet-stream"


@dataclass(frozen=True)
class Blob:
    """Evidence bytes and their media type (e.g. `"image/png"`, `"application/x-npy"`)."""

    data: bytes = field(repr=False)
    media_type: str = DEFAULT_MEDIA_TYPE
    sha256: str = field(init=False)

    def __post_init__(self) -> None:
        if not isinstance(self.data, (bytes, bytearray, memoryview)):
            raise TypeError("Blob data must be bytes")
        object.__setattr__(self, "data", bytes(self.data))
        object.__setattr__(self, "sha256", hashlib.sha256(self.data).hexdigest())

    @property
    def reference(self) -> str:
        """How a verification refers to it: `"sha256:<hex>"`."""
        return "sha256:" + self.sha256


class BlobSpool:
    """Blobs waiting for upload, one file each (`<hex>`, with `<hex>.type` for the media type)."""

    def __init__(self, root: str | os.PathLike[str]) -> None:
        self.root = Path(root)

    def add(self, blob: Blob) -> None:
        """Stores the blob durably (a blob already spooled is left as it is)."""
        path = self.root / blob.sha256
        if path.is_file():
            return
        self.root.mkdir(parents=True, exist_ok=True)
        self._write(self.root / (blob.sha256 + ".type"), blob.media_type.encode())
        self._write(path, blob.data)

    def pending(self) -> list[Blob]:
        """The spooled blobs, oldest first."""
        if not self.root.is_dir():
            return []
        files = [p for p in self.root.iterdir() if p.is_file() and len(p.name) == 64 and "." not in p.name]
        out = []
        for path in sorted(files, key=lambda p: p.stat().st_mtime):
            kind = path.with_name(path.name + ".type")
            out.append(Blob(path.read_bytes(), kind.read_text() if kind.is_file() else DEFAULT_MEDIA_TYPE))
        return out

    def remove(self, blob: Blob) -> None:
        """Forgets an uploaded blob."""
        (self.root / blob.sha256).unlink(missing_ok=True)
        (self.root / (blob.sha256 + ".type")).unlink(missing_ok=True)

    def reject(self, blob: Blob) -> None:
        """Moves a blob the KB refused for good to `rejected/`."""
        rejected = self.root / "rejected"
        rejected.mkdir(exist_ok=True)
        for name in (blob.sha256, blob.sha256 + ".type"):
            if (self.root / name).exists():
                os.replace(self.root / name, rejected / name)

    def _write(self, path: Path, data: bytes) -> None:
        fd, tmp = tempfile.mkstemp(dir=self.root, prefix=".incoming-")
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(data)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        dir_fd = os.open(self.root, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)


def spool_for(outbox_path: Path) -> BlobSpool:
    """The spool beside an outbox file: `<outbox path without suffix>.blobs/`."""
    return BlobSpool(outbox_path.with_name(outbox_path.stem + ".blobs"))
