"""Offline verification of the audit trail, audit bundles, backup and restore.

`verify_store(data_dir)` needs no running service and no Prolog: it reads the
journal read-only, recomputes every entry's canonical bytes (`tracekb.kb.trail.journal`) and
the RFC 9162 tree (`tracekb.kb.trail.merkle`), checks every checkpoint's Ed25519 signature
(`tracekb.kb.trail.checkpoints`) and that the recomputed root at each checkpoint's size is
that checkpoint's root, proves consistency (RFC 9162 consistency proof) from
the newest saved checkpoint and from any extra checkpoint (a witness copy) to
the current tree, and checks every review signature.  It reports a problem
when any byte of an entry changed, an entry is missing, entries are out of
order, a row was added outside TraceKB, or the journal is shorter than a
checkpoint.

An *audit bundle* proves that some entries are in the signed tree, without
the journal.  It is a JSON object:

    {"origin":     the log's origin (checkpoint key name),
     "checkpoint": the signed checkpoint note (text), covering every entry below,
     "public_key": base64 of the raw 32-byte Ed25519 public key,
     "entries":    [{"seq":   the entry's sequence number,
                     "entry": its canonical bytes as text (UTF-8 JSON),
                     "index": its leaf index, seq - 1,
                     "path":  [hex of each hash of its RFC 9162 inclusion path]}, ...]}

A bundle carried by an export (`tracekb.kb.neem.exports`) also has `"export": {"format",
"content", "signature"}`: `content` is `sha256:<hex>` of the export's
canonical content without the bundle (`tracekb.kb.neem.exports.bundle` defines it per
format), `signature` the base64 Ed25519 signature, by the checkpoint key, of
the *export statement*, six lines each ending in a newline:

    tracekb export v1
    <origin>
    <format>
    sha256:<hex of the content>
    <checkpoint size> <base64 checkpoint root>
    sha256:<hex of the SHA-256 of the entries' leaf hashes, in bundle order>

So the content is bound to the entries it carries and to the checkpoint that
proves them: a changed fact changes the content digest, other entries change
the last line.

A review signature is a journal entry with op `signature` whose query is the
JSON object `{"digest", "episode", "iris", "meaning", "name", "role",
"seqs"}`; `digest` is the hex SHA-256 of the leaf hashes of the entries
`seqs` (ascending), `iris` starts with the episode; since issue 18 it also has `"signer"`
and `"printed_name"`, the person who re-authenticated to sign (`name` is the API token's).  It is valid when the
digest matches and the covered entries are older than it, each mentions one
of `iris`, and one mentions the episode itself.

An archive entry (op `archive`, `tracekb.kb.trail.archive_table`) names the row count and
digest of the facts it moved to the store's facts table; verify reads the table's rows of
each archived episode and reports a row edited, added or removed.
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import json
import os
import shutil
import sqlite3
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tracekb.kb.errors import AuditError, CheckpointError, QueryError
from tracekb.kb.files import fsync_path

from . import archive_table, merkle
from .checkpoints import (
    DIRECTORY,
    OPEN_MARKER,
    Checkpoint,
    Checkpoints,
    Signer,
    note_files,
    open_note,
    origin_of,
    public_key_of,
    verify_bytes,
)
from .journal import FIELDS, Journal, canonical, connect_read_only, open_store
from .lock import LOCK_NAME, WriterLock
from .sqlite_store import JOURNAL_NAME, SqliteStore
from .store import MIGRATED_NAME, Notes, Store, is_url, redact

MANIFEST_NAME = "backup.json"
MAX_PROBLEMS = 20


@dataclass
class Report:
    """What `verify_store` found."""

    size: int = 0
    root: bytes = merkle.EMPTY_ROOT
    checkpoints: int = 0
    newest: int = 0
    signatures: int = 0
    problems: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    #: the entries that fail verification, as inclusive ranges of seqs
    failed: list[tuple[int, int]] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems

    def fail(self, first: int, last: int | None = None) -> None:
        """Entries `first` to `last` (default `first`) fail verification."""
        span = (first, first if last is None else last)
        if not self.failed or self.failed[-1] != span:
            self.failed.append(span)

    def unexplained(self, size: int) -> None:
        """The first `size` entries do not give a signed root: when no entry among them was
        found changed, which one is unknown, so they all fail."""
        if not any(first <= size for first, _ in self.failed):
            self.fail(1, size)

    def problem(self, text: str) -> None:
        if len(self.problems) < MAX_PROBLEMS:
            self.problems.append(text)

    def summary(self) -> str:
        """One line: the first problem, or what was verified."""
        if self.problems:
            more = f" (and {len(self.problems) - 1} more problems)" if len(self.problems) > 1 else ""
            return f"verification failed: {self.problems[0]}{more}"
        notes = f"; {len(self.warnings)} warnings: {self.warnings[0]}" if self.warnings else ""
        return (f"ok: {self.size} entries, root {self.root.hex()}, {self.checkpoints} checkpoints "
                f"(newest covers {self.newest}), {self.signatures} signatures{notes}")

    def as_dict(self) -> dict[str, Any]:
        return {"ok": self.ok, "size": self.size, "root": self.root.hex(), "checkpoints": self.checkpoints,
                "newest_checkpoint": self.newest, "signatures": self.signatures,
                "problems": list(self.problems), "warnings": list(self.warnings),
                "failed": [list(r) for r in self.failed]}


class _Leaves(Sequence[bytes]):
    """Leaf hashes packed in one bytearray (32 bytes each)."""

    def __init__(self) -> None:
        self.data = bytearray()

    def append(self, leaf: bytes) -> None:
        self.data += leaf

    def __len__(self) -> int:
        return len(self.data) // 32

    def __getitem__(self, index):  # type: ignore[override]
        if isinstance(index, slice):
            return [self[i] for i in range(*index.indices(len(self)))]
        if not 0 <= index < len(self):
            raise IndexError(index)
        return bytes(self.data[32 * index:32 * index + 32])


def _read_checkpoints(notes: Iterable[tuple[str, Callable[[], str]]], public_key: bytes | None, report: Report,
                      what: str) -> list[tuple[str, Checkpoint]]:
    """The checkpoints whose signature verifies among `notes`, (name, reader of the note text)."""
    found = []
    for name, read in notes:
        try:
            note = read()
        except (OSError, UnicodeDecodeError) as exc:
            report.problem(f"cannot read {what} checkpoint {name}: {exc}")
            continue
        if public_key is None:
            report.problem(f"{what} checkpoint {name} cannot be checked: no public key (audit.pub)")
            continue
        try:
            found.append((f"{what} checkpoint {name}", open_note(note, public_key)))
        except CheckpointError as exc:
            report.problem(f"{what} checkpoint {name}: {exc}")
    return found


def _files(paths: Iterable[Path]) -> list[tuple[str, Callable[[], str]]]:
    return [(p.name, lambda p=p: p.read_text(encoding="utf-8")) for p in paths]


def _records(notes: Notes) -> list[tuple[str, Callable[[], str]]]:
    return [(notes.name(size), lambda size=size: notes.read(size)) for size in notes.sizes()]


def _note_paths(path: Path) -> list[Path]:
    return note_files(path) if path.is_dir() else [path]


def verify_store(data_dir: str | os.PathLike[str], extra_checkpoints: Iterable[str | os.PathLike[str]] = (),
                 store: str | None = None) -> Report:
    """Verifies a data directory offline (see the module docstring); its journal is in `store`
    (a PostgreSQL URL) when given, else `journal.sqlite`."""
    data = Path(data_dir)
    report = Report()
    try:
        opened = open_store(data, store, read_only=True)
    except FileNotFoundError as exc:
        report.problem(str(exc))
        return report
    except (OSError, sqlite3.Error, ValueError, QueryError) as exc:
        report.problem(f"the journal cannot be opened: {exc.message if isinstance(exc, QueryError) else exc}")
        return report
    try:
        return _verify(data, opened, extra_checkpoints, report)
    except (OSError, sqlite3.DatabaseError) as exc:
        report.problem(f"the journal cannot be read: {exc}")
        return report
    finally:
        opened.close()


def _verify(data: Path, store: Store, extra_checkpoints: Iterable[str | os.PathLike[str]], report: Report) -> Report:
    try:
        public_key: bytes | None = public_key_of(data)
    except CheckpointError as exc:
        public_key = None
        if store.notes.newest():
            report.problem(str(exc))
    # Checkpoints first: a running writer only adds entries after them.
    writer_open = store.notes.left_open()
    saved = _read_checkpoints(_records(store.notes), public_key, report, "saved")
    extra = _read_checkpoints(_files(p for e in extra_checkpoints for p in _note_paths(Path(e))), public_key,
                              report, "given")
    for name, cp in saved + extra:
        if public_key is not None and cp.origin != origin_of(public_key):
            report.problem(f"{name} is for log {cp.origin}, not this one")
    by_size: dict[int, list[tuple[str, Checkpoint]]] = {}
    for name, cp in saved + extra:
        by_size.setdefault(cp.size, []).append((name, cp))
    report.checkpoints = len(saved)
    report.newest = max((cp.size for _, cp in saved), default=0)

    leaves = _Leaves()
    signatures: list[tuple[int, str]] = []
    archives: list[tuple[int, str]] = []
    try:
        _scan(store, report, leaves, by_size, signatures, archives)
    except (sqlite3.DatabaseError, OSError) as exc:
        report.problem(f"the journal cannot be read: {exc}")
        return report
    report.size = len(leaves)
    if by_size.get(0):
        for name, cp in by_size[0]:
            if cp.root != merkle.EMPTY_ROOT:
                report.problem(f"{name} of the empty tree has the wrong root")

    for name, cp in saved + extra:
        if cp.size > report.size:
            report.problem(f"the journal has {report.size} entries but {name} covers {cp.size}: "
                           f"entries were removed or the journal truncated")
    if report.size > report.newest and not writer_open:
        report.fail(report.newest + 1, report.size)  # no saved checkpoint proves them
    if report.problems:
        return report
    tree: merkle.Tree | None = None
    proven = {cp.size: (name, cp) for name, cp in extra}
    if saved:
        proven.setdefault(report.newest, max(saved, key=lambda s: s[1].size))
    for size, (name, cp) in sorted(proven.items()):
        if 0 < size < report.size:
            tree = tree or merkle.Tree(leaves.data)
            proof = tree.consistency_proof(size)
            if not merkle.verify_consistency(size, report.size, cp.root, report.root, proof):
                report.problem(f"the journal is not an extension of {name}")
                report.unexplained(size)
    if report.size > report.newest:
        tail = report.size - report.newest
        if not saved and not writer_open:
            report.problem(f"no signed checkpoint covers the {tail} entries (a journal from before checkpoints "
                           f"gets its first one when TraceKB next opens and closes it)")
        elif writer_open:
            report.warnings.append(f"{tail} entries after the newest checkpoint (a writer has the journal "
                                   f"open, or stopped without closing it)")
        else:
            report.problem(f"{tail} entries after the final checkpoint at {report.newest}: "
                           f"appended outside TraceKB")
    for seq, detail in signatures:
        report.signatures += 1
        problem = check_signature(seq, detail, lambda s: leaves[s - 1] if 0 < s <= len(leaves) else None,
                                  lambda s: _texts(store, s))
        if problem:
            report.problem(f"signature entry {seq}: {problem}")
    # The facts table of archived episodes is derived from the journal: each archive entry
    # names the count and digest of the rows it moved there.
    for problem in archive_table.problems(store, archives):
        report.problem(problem)
    return report


def _texts(store: Store, seq: int) -> tuple[str, str] | None:
    row = store.one("SELECT query, changes FROM tx WHERE seq = ?", (seq,))
    return (row[0], row[1]) if row and isinstance(row[0], str) and isinstance(row[1], str) else None


def _columns(store: Store) -> str:
    """The select list of a whole row with its leaf, NULL for the columns an older journal lacks."""
    columns = store.columns()
    role = "role" if "role" in columns else "NULL"
    leaf = "leaf" if "leaf" in columns else "NULL"
    return f"seq, time, utc, actor, {role}, op, reason, query, changes, {leaf}"


def _scan(store: Store, report: Report, leaves: _Leaves, by_size: dict[int, list[tuple[str, Checkpoint]]],
          signatures: list[tuple[int, str]], archives: list[tuple[int, str]]) -> None:
    """Recomputes every leaf and the root at every checkpoint's size."""
    frontier = merkle.Frontier()
    previous = float("-inf")
    leaf_hash, append, frontier_append = merkle.leaf_hash, leaves.append, frontier.append
    expected = 1
    for rows in store.query(f"SELECT {_columns(store)} FROM tx ORDER BY seq", (), 5000):
        for row in rows:
            seq, time = row[0], row[1]
            if seq != expected:
                report.problem(f"entry {expected} is missing (the next one is {seq})" if seq > expected
                               else f"entry {seq} is out of place")
                report.fail(seq)
                expected = seq
            if not isinstance(time, float) or not time > previous:
                report.problem(f"entry {seq}: its time is not after the entry before it (reordered or edited)")
                report.fail(seq)
            else:
                previous = time
            content = leaf_hash(canonical(row[:9]))
            stored = bytes(row[9]) if isinstance(row[9], memoryview) else row[9]
            if stored is None:
                report.problem(f"entry {seq} has no leaf hash: written outside TraceKB")
                report.fail(seq)
            elif stored != content:
                report.problem(f"entry {seq} was changed: its content does not match its leaf hash")
                report.fail(seq)
            append(content)
            frontier_append(content)
            expected += 1
            if row[5] == "clock_step":
                report.warnings.append(f"entry {seq}: the wall clock stepped back ({row[7]})")
            elif row[5] == "integrity_alert":
                report.warnings.append(f"entry {seq}: integrity alert: {row[7]}")
            elif row[5] == "signature":
                signatures.append((seq, row[7]))
            elif row[5] == archive_table.OP:
                archives.append((seq, row[7]))
            if frontier.size in by_size:
                root = frontier.root()
                for name, cp in by_size[frontier.size]:
                    if cp.root != root:
                        report.problem(f"the journal does not match {name}: an entry at or below "
                                       f"{cp.size} was changed, removed or reordered")
                        report.unexplained(cp.size)
    report.root = frontier.root()


def mentions(texts: tuple[str, str], atoms: Iterable[str]) -> set[str]:
    """The atoms (IRIs) an entry's (query, changes) name as quoted atoms (as `Journal.mentioning` finds them)."""
    pieces = set(texts[0].split("'")) | set(texts[1].split("'"))
    return {a for a in atoms if a in pieces or a.replace("\\", "\\\\").replace("'", "\\'") in pieces}


def check_signature(seq: int, detail: str, leaf_of: Callable[[int], bytes | None],
                    texts_of: Callable[[int], tuple[str, str] | None]) -> str | None:
    """The problem with signature entry `seq`, or None when it is valid."""
    try:
        sig = json.loads(detail)
        episode, iris, covered, digest = sig["episode"], sig["iris"], sig["seqs"], sig["digest"]
    except (ValueError, KeyError, TypeError):
        return "not a signature record"
    if not isinstance(iris, list) or not iris or iris[0] != episode:
        return "its IRIs do not start with the signed episode"
    if not isinstance(covered, list) or not covered or covered != sorted(set(covered)):
        return "its covered entries are not an ascending list"
    h = hashlib.sha256()
    for s in covered:
        if not isinstance(s, int) or not 0 < s < seq:
            return f"it covers entry {s!r}, which is not older than the signature"
        leaf = leaf_of(s)
        if leaf is None:
            return f"covered entry {s} is missing"
        h.update(leaf)
    if h.hexdigest() != digest:
        return "its digest does not match the covered entries (they changed)"
    names_episode = False
    for s in covered:
        texts = texts_of(s)
        named = mentions(texts, iris) if texts else set()
        if not named:
            return f"covered entry {s} does not concern episode {episode}"
        names_episode = names_episode or episode in named
    if not names_episode:
        return f"no covered entry names episode {episode}: the signature belongs to another episode"
    return None


def signatures(journal: Journal) -> list[dict[str, Any]]:
    """Every review signature in the journal, oldest first, with `valid` and `problem`."""
    def leaf_of(s: int) -> bytes | None:
        row = journal.row(s)
        return merkle.leaf_hash(canonical(row)) if row else None

    def texts_of(s: int) -> tuple[str, str] | None:
        row = journal.row(s)
        return (row[7], row[8]) if row else None

    found = []
    for rows in journal.rows(where="op = 'signature'"):
        for row in rows:
            entry = dict(zip(FIELDS, row))
            try:
                sig = json.loads(entry["query"])
            except ValueError:
                sig = {}
            problem = check_signature(entry["seq"], entry["query"], leaf_of, texts_of)
            found.append({"tx": entry["seq"], "utc": entry["utc"], "name": sig.get("name", entry["actor"]),
                          "role": sig.get("role", entry["role"]), "meaning": sig.get("meaning"),
                          "episode": sig.get("episode"), "digest": sig.get("digest"), "seqs": sig.get("seqs", []),
                          "iris": sig.get("iris", []), "valid": problem is None, "problem": problem,
                          "signer": sig.get("signer"), "printed_name": sig.get("printed_name")})
    return found


# -- audit bundles ---------------------------------------------------------------


def bundle(data: str | os.PathLike[str], seqs: Iterable[int], journal: Journal | None = None) -> dict[str, Any]:
    """An audit bundle for entries `seqs` of data directory `data` (format in the module
    docstring), against the newest saved checkpoint, which must cover the entries.  `journal`
    is the directory's journal opened read-only (by default its SQLite journal is opened).
    An open store signs a fresh checkpoint first: `KnowledgeBase.audit_bundle`."""
    wanted = entry_numbers(seqs)
    data = Path(data)
    own = journal is None
    journal = Journal(data / JOURNAL_NAME, read_only=True) if journal is None else journal
    try:
        newest = journal.store.notes.newest()
        if not newest:
            raise QueryError("existence_error", f"no checkpoint in {data}")
        public_key = public_key_of(data)
        cp = open_note(journal.store.notes.read(newest), public_key)
        return bundle_of(journal, cp.note, cp.size, public_key, wanted)
    finally:
        if own:
            journal.close()


def entry_numbers(seqs: Iterable[int]) -> list[int]:
    """`seqs` sorted without repeats; a QueryError unless each is an int."""
    wanted = sorted(set(seqs))
    if not all(isinstance(s, int) and not isinstance(s, bool) for s in wanted):
        raise QueryError("type_error", "entry numbers must be integers")
    return wanted


def bundle_of(journal: Journal, note: str, size: int, public_key: bytes, seqs: list[int]) -> dict[str, Any]:
    """The audit bundle of entries `seqs` (sorted, see `entry_numbers`) of `journal`, proved
    against the signed checkpoint `note` of the journal's first `size` entries."""
    for s in seqs:
        if not 0 < s <= size:
            raise QueryError("existence_error", f"entry {s} is not covered by the checkpoint of {size} entries")
    entries = []
    for s, path in zip(seqs, journal.inclusion_proofs(seqs, size)):
        row = journal.row(s)
        assert row is not None
        entries.append({"seq": s, "entry": canonical(row).decode("utf-8"), "index": s - 1,
                        "path": [h.hex() for h in path]})
    return {"origin": origin_of(public_key), "checkpoint": note,
            "public_key": base64.b64encode(public_key).decode(), "entries": entries}


def verify_bundle(bundle: Any, public_key: bytes | None = None) -> list[str]:
    """The problems of an audit bundle (empty when every proof holds).

    `public_key` (raw Ed25519), when given, must be the bundle's key: without
    it the bundle only proves itself consistent with the key it carries."""
    return [text for _, text in bundle_problems(bundle, public_key)]


def bundle_problems(bundle: Any, public_key: bytes | None = None) -> list[tuple[int | None, str]]:
    """`verify_bundle`'s problems, each with the entry it concerns (None: the whole bundle)."""
    if not isinstance(bundle, dict):
        return [(None, "the audit bundle is not a JSON object")]
    try:
        key = base64.b64decode(bundle["public_key"], validate=True)
        note, origin, entries = bundle["checkpoint"], bundle["origin"], bundle["entries"]
    except (KeyError, TypeError, binascii.Error):
        return [(None, "the audit bundle lacks public_key, checkpoint, origin or entries")]
    if len(key) != 32:
        return [(None, "the audit bundle's public key is not an Ed25519 key")]
    if public_key is not None and key != public_key:
        return [(None, "the audit bundle is signed by another key than the data directory's")]
    if not isinstance(note, str) or not isinstance(entries, list):
        return [(None, "the audit bundle's checkpoint or entries have the wrong type")]
    try:
        cp = open_note(note, key)
    except CheckpointError as exc:
        return [(None, f"the audit bundle's checkpoint: {exc}")]
    problems: list[tuple[int | None, str]] = []
    if origin != cp.origin or origin != origin_of(key):
        problems.append((None, f"the audit bundle's origin {origin!r} is not its checkpoint's"))
    for item in entries:
        try:
            seq, text, index, path = item["seq"], item["entry"], item["index"], [bytes.fromhex(h) for h in item["path"]]
            fields = json.loads(text)
        except (KeyError, TypeError, ValueError):
            problems.append((None, f"bundle entry {item.get('seq') if isinstance(item, dict) else item!r} is malformed"))
            continue
        if not isinstance(fields, dict) or fields.get("seq") != seq or index != seq - 1:
            problems.append((seq if isinstance(seq, int) else None,
                             f"bundle entry {seq}: its seq and index do not match its content"))
            continue
        leaf = merkle.leaf_hash(text.encode("utf-8"))
        if not merkle.verify_inclusion(leaf, index, cp.size, path, cp.root):
            problems.append((seq, f"bundle entry {seq}: its inclusion proof does not verify against the "
                                  f"checkpoint of {cp.size} entries (changed or not in the log)"))
    return problems


def export_statement(bundle: dict[str, Any], checkpoint: Checkpoint, format: str, digest: str) -> bytes:
    """The bytes an export signature signs (module docstring); `digest` is the content's hex SHA-256."""
    leaves = hashlib.sha256()
    for item in bundle["entries"]:
        leaves.update(merkle.leaf_hash(item["entry"].encode("utf-8")))
    root = base64.b64encode(checkpoint.root).decode()
    return (f"tracekb export v1\n{checkpoint.origin}\n{format}\nsha256:{digest}\n"
            f"{checkpoint.size} {root}\nsha256:{leaves.hexdigest()}\n").encode()


def sign_export(bundle: dict[str, Any], signer: Signer, format: str, digest: str) -> dict[str, Any]:
    """`bundle` with its `export` signature over the content digest `digest` (hex SHA-256)."""
    checkpoint = open_note(bundle["checkpoint"], signer.public_key)
    signature = signer.sign_bytes(export_statement(bundle, checkpoint, format, digest))
    return {**bundle, "export": {"format": format, "content": f"sha256:{digest}",
                                 "signature": base64.b64encode(signature).decode()}}


def verify_export(bundle: Any, format: str, digest: str, public_key: bytes | None = None) -> list[str]:
    """The problems of an export's bundle (`verify_bundle`) and of its content: whether
    `digest`, the hex SHA-256 of the export's canonical content in `format`, is the one
    the bundle's export signature signs, with its entries and checkpoint."""
    problems = verify_bundle(bundle, public_key)
    if problems:
        return problems
    signed = bundle.get("export")
    if not isinstance(signed, dict):
        return ["the export's content is not signed (no export signature in its audit bundle): "
                "nothing binds its facts to its proofs"]
    key = base64.b64decode(bundle["public_key"])
    cp = open_note(bundle["checkpoint"], key)
    try:
        signature = base64.b64decode(signed["signature"], validate=True)
        claimed_format, claimed = signed["format"], signed["content"]
    except (KeyError, TypeError, binascii.Error):
        return ["the export signature lacks format, content or signature"]
    if claimed_format != format:
        return [f"the export signature is for a {claimed_format!r} export, this file is {format!r}"]
    if claimed != f"sha256:{digest}":
        return [f"the export's content was changed: its digest sha256:{digest} is not the signed {claimed}"]
    if not verify_bytes(key, export_statement(bundle, cp, format, digest), signature):
        return ["the export signature does not verify (its content, entries or checkpoint were changed)"]
    return []


# -- backup and restore -------------------------------------------------------------


def _is_empty_dir(path: Path) -> bool:
    return not path.exists() or (path.is_dir() and not any(path.iterdir()))


def _copy_files(source: Path, target: Path, journal_too: bool) -> None:
    """Copies a data directory's files but the writer lock, the open mark, temporary files, the
    manifest and the SQLite journal (with its WAL); its checkpoint files only when `journal_too`
    (else the journal and its checkpoints come through their store)."""
    target.mkdir(parents=True, exist_ok=True)
    skip = {JOURNAL_NAME, JOURNAL_NAME + "-wal", JOURNAL_NAME + "-shm", MANIFEST_NAME, LOCK_NAME, MIGRATED_NAME}
    for path in sorted(source.rglob("*")):
        relative = path.relative_to(source)
        if relative.name in skip and relative.parent == Path(".") or relative.name == OPEN_MARKER \
                or relative.name.endswith(".tmp") or not journal_too and relative.parts[0] == DIRECTORY:
            continue
        if path.is_dir():
            (target / relative).mkdir(exist_ok=True)
        elif path.is_file():
            shutil.copy2(path, target / relative)


def _copy_store(source: Path, target: Path) -> None:
    """Copies a data directory with its SQLite journal: every file but the journal by file,
    then the journal through SQLite's online backup API, so the copy is
    consistent while a writer keeps committing.  Checkpoints are copied before
    the journal, so none covers more than the copied journal holds."""
    _copy_files(source, target, journal_too=True)
    src = connect_read_only(source / JOURNAL_NAME)
    dst = sqlite3.connect(target / JOURNAL_NAME)
    try:
        src.backup(dst)
    finally:
        dst.close()
        src.close()
    fsync_path(target / JOURNAL_NAME)
    fsync_path(target)


def _copy_journal(source: Store, target: Store) -> None:
    """Copies a journal into an empty store, row by row with the stored leaf hashes (so a
    changed row stays detectable), in one transaction of the target.  The checkpoint records
    are read first, so none covers more than the copied rows hold."""
    sizes = source.notes.sizes()
    saved = source.notes.frontier()
    notes = [(size, source.notes.read(size), saved[1] if saved and saved[0] == size else None) for size in sizes]
    rows = source.query(f"SELECT {_columns(source)} FROM tx ORDER BY seq", (), 5000)
    target.load(([(*r[:9], bytes(r[9]) if isinstance(r[9], memoryview) else r[9]) for r in batch] for batch in rows),
                notes)
    archive_table.copy(source, target)


def _checkpoint_tail(data_dir: Path, store: Store, report: Report) -> None:
    """Signs a checkpoint of a copied journal whose last entries no saved checkpoint covers
    (the copy of a running, or crashed, writer's journal)."""
    if report.size == report.newest:
        return
    journal = Journal(store, frontier=None)
    size, root, subtrees = journal.tree_head()
    Checkpoints(data_dir, notes=store.notes).write(size, root, subtrees)


def _is_empty_store(store: Store) -> bool:
    row = store.one("SELECT count(*) FROM tx")
    return not (row and row[0]) and not store.notes.newest()


def backup(data_dir: str | os.PathLike[str], target: str | os.PathLike[str], store: str | None = None) -> Report:
    """Copies a data directory (also while the service runs) into an empty `target`.

    With `store`, a PostgreSQL URL, the journal comes from that database: the copy is a
    self-contained data directory with a SQLite journal, verifiable without the server.
    The copy is verified; entries after the source's newest checkpoint get a
    checkpoint of their own in the copy, and `backup.json` records its size
    and root.  Raises AuditError when the source does not verify."""
    source, dest = Path(data_dir), Path(target)
    if store is None and not (source / JOURNAL_NAME).is_file():
        raise AuditError(f"no journal in {source}")
    if not _is_empty_dir(dest):
        raise AuditError(f"{dest} is not empty; a backup goes into a new directory")
    if store is None:
        running = (source / DIRECTORY / OPEN_MARKER).exists()
        _copy_store(source, dest)
    else:
        journal = _open(source, store, read_only=True)
        try:
            running = journal.notes.left_open()
            _copy_files(source, dest, journal_too=False)
            copy = SqliteStore(dest / JOURNAL_NAME)
            try:
                _copy_journal(journal, copy)
            finally:
                copy.close()
        finally:
            journal.close()
    marker = dest / DIRECTORY / OPEN_MARKER
    if running:  # the copy's tail is the running writer's, until it is checkpointed below
        marker.parent.mkdir(exist_ok=True)
        marker.touch()
    report = verify_store(dest)
    if not report.ok:
        raise AuditError(f"the data directory does not verify, no backup made: {report.problems[0]}")
    copy = SqliteStore(dest / JOURNAL_NAME)
    try:
        _checkpoint_tail(dest, copy, report)
    finally:
        copy.close()
    marker.unlink(missing_ok=True)
    report = verify_store(dest)
    if not report.ok:
        raise AuditError(f"the backup does not verify: {report.problems[0]}")
    manifest = {"size": report.size, "root": report.root.hex(),
                "source": redact(store) if store is not None else str(source.resolve())}
    (dest / MANIFEST_NAME).write_text(json.dumps(manifest, indent=2) + "\n")
    return report


def _open(data_dir: Path, store: str, read_only: bool) -> Store:
    """The PostgreSQL store `store` of a data directory, its failures as AuditError."""
    if not is_url(store):
        raise AuditError(f"--store must be a postgresql:// URL, not {redact(store)!r}")
    try:
        return open_store(data_dir, store, read_only)
    except (OSError, QueryError) as exc:
        raise AuditError(exc.message if isinstance(exc, QueryError) else str(exc)) from None


def _fill(source: Store, data_dir: Path, store: str, expected: Report) -> Report:
    """Copies a verified journal (`expected` its report) into the empty PostgreSQL database
    `store`, signs a checkpoint of a tail no checkpoint covers (a crashed writer's), and
    verifies the database: the report, with the same size and root as `expected`.  On any
    failure the tables it filled are dropped again, so the database is as empty as it was."""
    target = _open(data_dir, store, read_only=False)
    try:
        if not _is_empty_store(target):
            raise AuditError(f"{target.name} already holds a journal; the target must be an empty database")
        try:
            _copy_journal(source, target)
            _checkpoint_tail(data_dir, target, expected)
            report = verify_store(data_dir, store=store)
            if not report.ok or (report.size, report.root) != (expected.size, expected.root):
                raise AuditError(f"the copy in {target.name} does not match: "
                                 f"{report.problems[0] if report.problems else 'a different tree'}")
        except BaseException:
            target.discard()
            raise
    finally:
        target.close()
    return report


def restore(backup_dir: str | os.PathLike[str], data_dir: str | os.PathLike[str], store: str | None = None) -> Report:
    """Restores a backup into an empty (or new) data directory; checks the same size and root.

    With `store`, a PostgreSQL URL, the journal goes into that database, which must hold none."""
    source, dest = Path(backup_dir), Path(data_dir)
    try:
        manifest = json.loads((source / MANIFEST_NAME).read_text())
        size, root = int(manifest["size"]), str(manifest["root"])
    except (OSError, ValueError, KeyError, TypeError):
        raise AuditError(f"{source} is not a TraceKB backup (no readable {MANIFEST_NAME})") from None
    if not _is_empty_dir(dest):
        raise AuditError(f"refusing to restore into {dest}: it is not empty")
    report = verify_store(source)
    if not report.ok:
        raise AuditError(f"the backup does not verify: {report.problems[0]}")
    if (report.size, report.root.hex()) != (size, root):
        raise AuditError(f"the backup holds {report.size} entries with root {report.root.hex()}, "
                         f"its manifest says {size} with root {root}")
    if store is None:
        _copy_store(source, dest)
        restored = verify_store(dest)
    else:
        _copy_files(source, dest, journal_too=False)
        journal = SqliteStore(source / JOURNAL_NAME, read_only=True)
        try:
            restored = _fill(journal, dest, store, report)
        except BaseException:
            for path in list(dest.iterdir()):  # it was empty: no half-restored directory stays
                shutil.rmtree(path) if path.is_dir() else path.unlink()
            raise
        finally:
            journal.close()
    if not restored.ok or (restored.size, restored.root.hex()) != (size, root):
        raise AuditError(f"the restored store does not match the backup: "
                         f"{restored.problems[0] if restored.problems else 'different tree'}")
    return restored


def migrate(data_dir: str | os.PathLike[str], store: str) -> Report:
    """Moves a data directory's SQLite journal and checkpoints into the empty PostgreSQL database
    `store`, one way: the journal is verified before, the database after, and both must give
    the same size and root.  The directory then keeps `journal.migrated` (naming the database,
    without its password), so it no longer opens without `--store`; its other files stay
    where they are.  Takes the directory's writer lock, so no service runs meanwhile."""
    data = Path(data_dir)
    if not (data / JOURNAL_NAME).is_file():
        raise AuditError(f"no journal in {data}")
    try:
        lock = WriterLock(data)
    except QueryError as exc:
        raise AuditError(exc.message) from None
    try:
        before = verify_store(data)
        if not before.ok:
            raise AuditError(f"{data} does not verify, nothing migrated: {before.problems[0]}")
        journal = SqliteStore(data / JOURNAL_NAME, read_only=True)
        try:
            after = _fill(journal, data, store, before)
        finally:
            journal.close()
        (data / MIGRATED_NAME).write_text(redact(store) + "\n")
        fsync_path(data)
    finally:
        lock.release()
    return after
