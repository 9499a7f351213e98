"""Signed checkpoints of the journal's Merkle tree (C2SP tlog-checkpoint notes).

A checkpoint is a signed note (c2sp.org/signed-note, c2sp.org/tlog-checkpoint):

    <origin>\\n<tree size>\\n<base64 root hash>\\n\\n— <name> <base64(key hash || signature)>\\n

The signature is Ed25519 over the note text (the three lines with their
newlines); the key hash is the first 4 bytes of SHA-256(name || 0x0A || 0x01 ||
public key).  The key name is the origin, `tracekb/<16 hex digits of the
public key's SHA-256>`.  The key lives in the data directory: `audit.key`
(PKCS#8 PEM, mode 0600) and `audit.pub` (the note verifier key
`<name>+<key hash hex>+<base64(0x01 || public key)>`).  The checkpoints are kept by the
journal's store (`tracekb.kb.trail.store.Notes`): with the embedded journal as files
`checkpoints/<size, 12 digits>.note`, in PostgreSQL in the table `checkpoint`.  With each
the store keeps the tree's right edge at it, so a restart reads only the entries after the
newest, and it marks the journal open while a writer has it open.
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import json
import re
import time
from dataclasses import dataclass
from pathlib import Path

from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey, Ed25519PublicKey

from tracekb.kb.errors import CheckpointError
from tracekb.kb.files import write_durably

from .merkle import Frontier
from .sqlite_store import DIRECTORY, OPEN_MARKER, FileNotes, note_files  # noqa: F401 -- re-exported
from .store import Notes

KEY_NAME = "audit.key"
PUBLIC_KEY_NAME = "audit.pub"
_DASH = "\u2014"


@dataclass(frozen=True)
class Checkpoint:
    origin: str
    size: int
    root: bytes
    note: str

    def as_dict(self) -> dict[str, object]:
        return {"origin": self.origin, "size": self.size, "root": self.root.hex(), "note": self.note}


def key_hash(name: str, public_key: bytes) -> bytes:
    return hashlib.sha256(name.encode() + b"\n\x01" + public_key).digest()[:4]


def origin_of(public_key: bytes) -> str:
    return "tracekb/" + hashlib.sha256(public_key).hexdigest()[:16]


def verifier_key(public_key: bytes) -> str:
    name = origin_of(public_key)
    encoded = base64.b64encode(b"\x01" + public_key).decode()
    return f"{name}+{key_hash(name, public_key).hex()}+{encoded}"


def parse_verifier_key(text: str) -> bytes:
    """The raw Ed25519 public key of a verifier key line."""
    try:
        name, hash_hex, encoded = text.strip().split("+", 2)
        raw = base64.b64decode(encoded, validate=True)
    except (ValueError, binascii.Error):
        raise CheckpointError("the public key file is not a note verifier key") from None
    if len(raw) != 33 or raw[0] != 1 or key_hash(name, raw[1:]).hex() != hash_hex:
        raise CheckpointError("the public key file is not an Ed25519 note verifier key")
    return raw[1:]


class Signer:
    """The data directory's Ed25519 checkpoint key."""

    def __init__(self, private_key: Ed25519PrivateKey) -> None:
        self._key = private_key
        self.public_key = private_key.public_key().public_bytes(serialization.Encoding.Raw, serialization.PublicFormat.Raw)
        self.origin = origin_of(self.public_key)
        self._hash = key_hash(self.origin, self.public_key)

    @classmethod
    def load_or_create(cls, data_dir: Path) -> "Signer":
        path = data_dir / KEY_NAME
        if path.is_file():
            key = serialization.load_pem_private_key(path.read_bytes(), password=None)
            if not isinstance(key, Ed25519PrivateKey):
                raise CheckpointError(f"{path} is not an Ed25519 key")
            signer = cls(key)
        else:
            signer = cls(Ed25519PrivateKey.generate())
            pem = signer._key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                            serialization.NoEncryption())
            write_durably(path, pem, mode=0o600)
        public = data_dir / PUBLIC_KEY_NAME
        if not public.is_file() or public.read_text().strip() != verifier_key(signer.public_key):
            write_durably(public, (verifier_key(signer.public_key) + "\n").encode())
        return signer

    @classmethod
    def load(cls, data_dir: Path) -> "Signer":
        """The existing key of a data directory (a read-only opener never creates one)."""
        path = data_dir / KEY_NAME
        try:
            key = serialization.load_pem_private_key(path.read_bytes(), password=None)
        except (OSError, ValueError) as exc:
            raise CheckpointError(f"cannot read the signing key {path}: {exc}") from None
        if not isinstance(key, Ed25519PrivateKey):
            raise CheckpointError(f"{path} is not an Ed25519 key")
        return cls(key)

    def sign_bytes(self, message: bytes) -> bytes:
        """The raw Ed25519 signature of `message` (export statements, `tracekb.kb.neem.exports.binding`)."""
        return self._key.sign(message)

    def sign(self, size: int, root: bytes) -> Checkpoint:
        text = f"{self.origin}\n{size}\n{base64.b64encode(root).decode()}\n"
        signature = self._key.sign(text.encode())
        note = f"{text}\n{_DASH} {self.origin} {base64.b64encode(self._hash + signature).decode()}\n"
        return Checkpoint(self.origin, size, root, note)


def public_key_of(data_dir: Path) -> bytes:
    """The raw public key in `audit.pub`."""
    path = data_dir / PUBLIC_KEY_NAME
    try:
        return parse_verifier_key(path.read_text())
    except OSError as exc:
        raise CheckpointError(f"cannot read the public key {path}: {exc.strerror}") from None


def verify_bytes(public_key: bytes, message: bytes, signature: bytes) -> bool:
    """Whether `signature` is `public_key`'s Ed25519 signature of `message`."""
    try:
        Ed25519PublicKey.from_public_bytes(public_key).verify(signature, message)
    except (InvalidSignature, ValueError):
        return False
    return True


def open_note(note: str, public_key: bytes) -> Checkpoint:
    """The checkpoint in a note, once its signature by `public_key` is verified."""
    text, sep, signatures = note.partition("\n\n")
    if not sep or not text:
        raise CheckpointError("not a signed note (no blank line before the signatures)")
    lines = text.split("\n")
    if len(lines) < 3:
        raise CheckpointError("not a checkpoint (needs origin, size and root lines)")
    origin, size_text, root_text = lines[0], lines[1], lines[2]
    if not re.fullmatch(r"0|[1-9]\d*", size_text):
        raise CheckpointError(f"checkpoint size {size_text!r} is not a number")
    try:
        root = base64.b64decode(root_text, validate=True)
    except binascii.Error:
        root = b""
    if len(root) != 32:
        raise CheckpointError("checkpoint root is not a base64 SHA-256 hash")
    body = (text + "\n").encode()
    expected = key_hash(origin, public_key)
    verifier = Ed25519PublicKey.from_public_bytes(public_key)
    for line in signatures.split("\n"):
        parts = line.split(" ")
        if len(parts) != 3 or parts[0] != _DASH or parts[1] != origin:
            continue
        try:
            blob = base64.b64decode(parts[2], validate=True)
        except binascii.Error:
            continue
        if blob[:4] != expected:
            continue
        try:
            verifier.verify(blob[4:], body)
        except InvalidSignature:
            raise CheckpointError(f"bad signature on checkpoint {origin} {size_text}") from None
        return Checkpoint(origin, int(size_text), root, note)
    raise CheckpointError(f"checkpoint {origin} {size_text} has no signature by this data directory's key")


class Checkpoints:
    """The checkpoints of a journal, kept by its store's `notes` (by default the files of
    `<data_dir>/checkpoints/`), and the policy for writing them.

    A new checkpoint is due every `every` entries, or once `interval` seconds
    have passed with entries not yet covered.  Each checkpoint is also written
    to `witness` when given, create-only, so a witness copy is never rewritten.
    """

    def __init__(self, data_dir: Path, every: int = 1000, interval: float = 60.0,
                 witness: Path | None = None, notes: Notes | None = None) -> None:
        self.notes = notes if notes is not None else FileNotes(data_dir / DIRECTORY)
        self.every = every
        self.interval = interval
        self.witness = witness
        self.signer = Signer.load_or_create(data_dir)
        if witness is not None:
            witness.mkdir(parents=True, exist_ok=True)
            pub = witness / PUBLIC_KEY_NAME
            if not pub.exists():
                write_durably(pub, (verifier_key(self.signer.public_key) + "\n").encode(), exclusive=True)
        self.size = self.notes.newest()
        self.newest: Checkpoint | None = None
        if self.size:
            try:
                self.newest = open_note(self.notes.read(self.size), self.signer.public_key)
            except (OSError, UnicodeDecodeError, CheckpointError):
                pass  # verify reports it; the next write replaces it as the newest
        self._written_at = time.monotonic()

    def due(self, size: int) -> bool:
        return size - self.size >= self.every or (size > self.size and time.monotonic() - self._written_at >= self.interval)

    def write(self, size: int, root: bytes, subtrees: list[bytes]) -> Checkpoint:
        checkpoint = self.signer.sign(size, root)
        self.notes.write(size, checkpoint.note, json.dumps({"size": size, "subtrees": [h.hex() for h in subtrees]}))
        name = self.notes.name(size)
        if self.witness is not None and not (self.witness / name).exists():
            write_durably(self.witness / name, checkpoint.note.encode(), exclusive=True)
        if size >= self.size:
            self.size, self.newest = size, checkpoint
        self._written_at = time.monotonic()
        return checkpoint

    def left_open(self) -> bool:
        """Whether the last writer did not close the journal (crashed, or is still running)."""
        return self.notes.left_open()

    def mark_open(self) -> None:
        self.notes.mark_open()

    def mark_closed(self) -> None:
        self.notes.mark_closed()


def load_frontier(notes: Notes, upto: int | None = None) -> Frontier | None:
    """The tree's right edge saved with the newest checkpoint (of at most `upto` entries), if
    it is readable and has that checkpoint's root."""
    try:
        saved = notes.frontier(upto)
        if saved is None:
            return None
        data = json.loads(saved[1])
        frontier = Frontier(data["size"], [bytes.fromhex(h) for h in data["subtrees"]])
        note = notes.read(frontier.size)
        if base64.b64decode(note.split("\n")[2]) != frontier.root():
            return None
        return frontier
    except (OSError, ValueError, KeyError, TypeError, AttributeError, IndexError, binascii.Error):
        return None


def newest_file(directory: Path) -> Path | None:
    files = note_files(directory)
    return files[-1] if files else None


def export_witness(data_dir: Path, target: Path, notes: Notes | None = None) -> int:
    """Copies the public key and every checkpoint not yet there into `target`; the count copied.

    The checkpoints are `notes` (by default the files of `<data_dir>/checkpoints/`).  Files
    already in `target` are never rewritten, so a witness directory the service may only
    add to keeps every checkpoint it was given."""
    target.mkdir(parents=True, exist_ok=True)
    notes = notes if notes is not None else FileNotes(data_dir / DIRECTORY, read_only=True)
    copied = 0
    public = data_dir / PUBLIC_KEY_NAME
    if public.is_file() and not (target / public.name).exists():
        write_durably(target / public.name, public.read_bytes(), exclusive=True)
        copied += 1
    for size in notes.sizes():
        if not (target / notes.name(size)).exists():
            write_durably(target / notes.name(size), notes.read(size).encode(), exclusive=True)
            copied += 1
    return copied
