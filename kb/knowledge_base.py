"""The knowledge base: TELL, UNTELL and ASK over the Prolog store, journaled.

A TELL is parsed, checked and applied inside Prolog; its concrete changes are
then committed to the journal, and only after that commit does `tell`
return.  Concurrent writers are combined: whichever writer holds the commit
lock applies every pending TELL and commits them with one fsync (group
commit), while the others wait for their result.  Queries never see a change
whose journal commit is still in flight, because the engine stays locked
until the commit is done; a commit that fails reverts the batch in Prolog.
"""

from __future__ import annotations

import hashlib
import logging
import os
import re
import sqlite3
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

from . import imports, prolog_text, rdf
from .bridge import PrologBridge
from .errors import QueryError
from .journal import Entry, Journal

log = logging.getLogger("tracekb.kb")

SNAPSHOT_NAME = "snapshot.kbs"
SNAPSHOT_DIGEST_NAME = "snapshot.kbs.sha256"
MAX_NESTING = 1000
_BRACKETS = re.compile(r"[()\[\]{}]")
JOURNAL_NAME = "journal.sqlite"

_open_lock = threading.Lock()
_open_instance: "KnowledgeBase | None" = None


def parse_time(value: float | int | str) -> float:
    """Unix seconds from a number or an RFC 3339 string."""
    if isinstance(value, bool):
        raise QueryError("type_error", "time must be a number or an RFC 3339 string")
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, str):
        try:
            return datetime.fromisoformat(value.replace("Z", "+00:00")).timestamp()
        except ValueError:
            raise QueryError("domain_error", f"not an RFC 3339 time: {value!r}") from None
    raise QueryError("type_error", "time must be a number or an RFC 3339 string")


def nesting_depth(text: str) -> int:
    """The deepest bracket nesting in text (quotes not excluded: an over-estimate).

    Prolog's reader and writer recurse on the C stack per nesting level, so
    very deep terms are refused before they reach Prolog.
    """
    if text.count("(") + text.count("[") + text.count("{") <= MAX_NESTING:
        return 0
    depth = deepest = 0
    for match in _BRACKETS.finditer(text):
        if match.group() in "([{":
            depth += 1
            deepest = max(deepest, depth)
        else:
            depth -= 1
    return deepest


@dataclass
class _Write:
    """A pending TELL or UNTELL waiting for its group commit."""

    op: str
    query: str
    reason: str | None
    actor: str
    done: bool = False
    result: dict[str, Any] | None = None
    error: Exception | None = None
    entry: Entry | None = field(default=None, repr=False)


class KnowledgeBase:
    """An embedded TraceKB store.

    `data_dir=None` keeps everything in memory.  `ontologies` are files whose
    triples are told with the universal scope when the base opens.
    `read_only=True` opens an existing data directory for questions only (an
    auditor's session beside a running service): the journal is opened
    read-only, nothing is told, no snapshot is written.  Only one knowledge
    base can be open per process, because the Prolog store is process-wide.
    """

    def __init__(
        self,
        data_dir: str | os.PathLike[str] | None = None,
        ontologies: Iterable[str | os.PathLike[str]] = (),
        rules: Iterable[str | os.PathLike[str]] = (),
        *,
        time_limit: float = 5.0,
        max_query_bytes: int = 1 << 20,
        snapshot_every: int = 200_000,
        read_only: bool = False,
    ) -> None:
        global _open_instance
        with _open_lock:
            if _open_instance is not None:
                raise RuntimeError("another KnowledgeBase is open in this process; close it first")
            _open_instance = self
        self.time_limit = float(time_limit)
        self.max_query_bytes = max_query_bytes
        self.snapshot_every = snapshot_every
        self.read_only = read_only
        self._bridge = PrologBridge()
        self._commit_lock = threading.Lock()
        self._pending_lock = threading.Lock()
        self._pending: list[_Write] = []
        self._closed = False
        self._changes_since_snapshot = 0
        self._bridge.request("clear")
        self.data_dir = Path(data_dir) if data_dir is not None else None
        self._journal: Journal | None = None
        self._seq = 0
        self._last_time = 0.0
        try:
            if self.data_dir is not None:
                if not read_only:
                    self.data_dir.mkdir(parents=True, exist_ok=True)
                try:
                    self._journal = Journal(self.data_dir / JOURNAL_NAME, read_only=read_only)
                except (FileNotFoundError, sqlite3.Error) as exc:
                    raise QueryError("existence_error", f"cannot open the journal in {self.data_dir}: {exc}") from None
                self._recover()
            for path in ontologies:
                self.load_ontology(path)
            for path in rules:
                self.load_rules(path)
        except BaseException:
            self._release()
            raise

    # -- public API -------------------------------------------------------

    def tell(self, query: str, reason: str | None = None, actor: str = "local") -> dict[str, Any]:
        """`kb_project(query)`; returns `{"ok", "tx", "bindings"}` once durable."""
        return self._write("project", query, reason, actor)

    def untell(self, query: str, reason: str | None = None, actor: str = "local") -> dict[str, Any]:
        """`kb_unproject(query)`: ends the belief in every matching fact."""
        return self._write("unproject", query, reason, actor)

    def ask(
        self,
        query: str,
        limit: int = 100,
        as_of: float | int | str | None = None,
        explain: bool = False,
    ) -> dict[str, Any]:
        """`kb_call(query)`; returns `{"truth", "solutions"[, "explanation"]}`."""
        self._check_open()
        self._check_query(query)
        if isinstance(limit, bool) or not isinstance(limit, int) or limit < 0:
            raise QueryError("type_error", "limit must be a non-negative integer")
        if as_of is None:
            view, now = "none", time.time()
        else:
            now = parse_time(as_of)
            view = prolog_text.number(now)
        request = (
            f"ask({limit}, {view}, {prolog_text.number(now)}, "
            f"{'true' if explain else 'false'}, {prolog_text.number(self.time_limit)})"
        )
        return self._reply(self._bridge.request(request, query))

    def load_ontology(self, path: str | os.PathLike[str], actor: str = "local",
                      _importing: frozenset[Path] = frozenset()) -> dict[str, Any]:
        """Tells the triples of an RDF/OWL file with the universal scope.

        A file whose content was told before is not told again, so a restart
        with the same `ontologies` neither duplicates blank nodes nor revives
        triples that were untold since.  Its `owl:imports` are loaded first
        from local files (`kb.imports`); one that is not found is a warning.
        """
        source = self._new_source(path, "ontology")
        if source is None:
            return {"ok": True, "tx": None, "changes": 0, "warnings": []}
        file, data, digest = source
        terms, warnings, imported = rdf.load_terms(data, file)
        for iri in imported:
            local = imports.locate(iri, file)
            if local is None:
                warnings.append(f"owl:imports {iri}: no local file (catalog-v001.xml or same name); not loaded")
            elif local.resolve() not in _importing and local.resolve() != file.resolve():
                warnings += self.load_ontology(local, actor, _importing | {file.resolve()})["warnings"]
        tx, count = self._told_source(file, digest, "ontology", terms, warnings, actor)
        return {"ok": True, "tx": tx, "changes": count, "warnings": warnings}

    def load_rules(self, path: str | os.PathLike[str], actor: str = "local") -> dict[str, Any]:
        """Adds the rules of a SWRL rule file (human-readable syntax, see `kb.swrl_text`).

        Names resolve against the loaded ontologies (QUERY_LANGUAGE.md section
        6), so load those first.  Like an ontology, a file is added once per
        content; a rule that cannot be read is skipped with a warning.
        """
        from . import swrl_text

        source = self._new_source(path, "rule")
        if source is None:
            return {"ok": True, "tx": None, "rules": 0, "warnings": []}
        file, data, digest = source
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError:
            raise QueryError("syntax_error", f"{file.name}: not UTF-8 text") from None
        rules, warnings = swrl_text.parse_rules(text, self._name_resolver())
        tx, _ = self._told_source(file, digest, "rules", "[" + ",".join(rules) + "]", warnings, actor)
        return {"ok": True, "tx": tx, "rules": len(rules), "warnings": warnings}

    def _new_source(self, path: str | os.PathLike[str], kind: str) -> tuple[Path, bytes, str] | None:
        """The file, its bytes and digest; None when that content was told before."""
        self._check_open()
        self._check_writable()
        file = Path(path)
        try:
            data = file.read_bytes()
        except OSError as exc:
            raise QueryError("existence_error", f"cannot read {kind} file {file}: {exc.strerror}") from None
        digest = rdf.file_digest(data)
        if self._reply(self._bridge.request(f"ontology_loaded({prolog_text.atom(digest)})"))["loaded"]:
            return None
        return file, data, digest

    def _told_source(self, file: Path, digest: str, kind: str, terms: str, warnings: list[str],
                     actor: str) -> tuple[int, int]:
        """Loads a file's terms as one journaled transaction; its number and change count."""
        for warning in warnings:
            log.warning("%s: %s", file.name, warning)
        with self._commit_lock, self._bridge.exclusive():
            tx_time = self._next_time()
            request = f"load({prolog_text.number(tx_time)}, {prolog_text.atom(digest)})"
            reply = self._reply(self._bridge.request(request, terms))
            entry = Entry(self._seq + 1, tx_time, actor, "load", f"{kind} sha256:{digest}", str(file), reply["changes"])
            self._commit_or_revert([entry], reply["count"])
        return entry.seq, reply["count"]

    def _name_resolver(self) -> Callable[[str, str | None], str]:
        """Resolves a rule file's names: namespace#Name if known, else the one known
        IRI with that local name, else namespace#Name as a new name."""
        reply = self._reply(self._bridge.request("local_names"))
        known = {iri for _, iri in reply["resources"]}
        by_local: dict[str, list[str]] = {}
        for local, iri in reply["resources"]:
            by_local.setdefault(local, []).append(iri)
        prefixes = dict(reply["prefixes"])

        def resolve(name: str, namespace: str | None) -> str:
            if name.startswith("<") and name.endswith(">"):
                return name[1:-1]
            prefix, colon, local = name.partition(":")
            if colon and not local.startswith("//"):
                if prefix not in prefixes:
                    raise QueryError("existence_error", f"unknown prefix {prefix!r} in {name!r}")
                return prefixes[prefix] + local
            if namespace is not None and namespace + name in known:
                return namespace + name
            candidates = sorted(set(by_local.get(name, [])))
            if len(candidates) == 1:
                return candidates[0]
            if len(candidates) > 1:
                raise QueryError("existence_error", f"ambiguous name {name!r}: {', '.join(candidates)}")
            if namespace is not None:
                return namespace + name
            raise QueryError("existence_error", f"unknown name {name!r} and no namespace declared")

        return resolve

    def record(self, op: str, actor: str, detail: str, reason: str | None = None) -> int:
        """Journals an event that changes no fact (a token created, a failed login).

        Returns its transaction number.
        """
        self._check_open()
        self._check_writable()
        with self._commit_lock, self._bridge.exclusive():
            entry = Entry(self._seq + 1, self._next_time(), actor, op, reason, detail, "[]")
            self._commit([entry], 0)
            return entry.seq

    @property
    def tx(self) -> int:
        """The number of the newest transaction (0 before the first)."""
        return self._seq

    def statistics(self) -> dict[str, Any]:
        """Counts of stored records and the journal position."""
        self._check_open()
        stats = self._reply(self._bridge.request("statistics"))
        stats["tx"] = self._seq
        return stats

    def snapshot(self) -> None:
        """Writes a snapshot of the store so the next start skips the journal."""
        self._check_open()
        self._check_writable()
        if self.data_dir is None:
            return
        with self._commit_lock:
            self._save_snapshot()

    def close(self) -> None:
        """Writes a snapshot (with a data directory) and releases the store."""
        if self._closed:
            return
        try:
            if self.data_dir is not None and self._changes_since_snapshot and not self.read_only:
                with self._commit_lock:
                    self._save_snapshot()
        finally:
            self._release()

    def __enter__(self) -> "KnowledgeBase":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- writing ------------------------------------------------------------

    def _write(self, op: str, query: str, reason: str | None, actor: str) -> dict[str, Any]:
        self._check_open()
        self._check_writable()
        self._check_query(query)
        if reason is not None and not isinstance(reason, str):
            raise QueryError("type_error", "reason must be a string")
        job = _Write(op, query, reason, actor)
        with self._pending_lock:
            self._pending.append(job)
        with self._commit_lock:
            if not job.done:
                with self._pending_lock:
                    batch, self._pending = self._pending, []
                self._apply_batch(batch)
        if job.error is not None:
            raise job.error
        assert job.result is not None
        return job.result

    def _apply_batch(self, batch: list[_Write]) -> None:
        applied: list[_Write] = []
        changes = 0
        with self._bridge.exclusive():
            seq = self._seq
            for job in batch:
                tx_time = self._next_time()
                request = f"tell({job.op}, {prolog_text.number(tx_time)}, {prolog_text.number(self.time_limit)})"
                reply = self._bridge.request(request, job.query)
                if "error" in reply:
                    job.error = QueryError(reply["error"]["type"], reply["error"]["message"])
                    continue
                seq += 1
                job.entry = Entry(seq, tx_time, job.actor, job.op, job.reason, job.query, reply["changes"])
                job.result = {"ok": True, "tx": seq, "bindings": reply["bindings"]}
                changes += reply["count"]
                applied.append(job)
            try:
                self._commit_or_revert([job.entry for job in applied if job.entry is not None], changes)
            except Exception as exc:
                for job in applied:
                    job.result = None
                    job.error = QueryError("system_error", f"journal commit failed: {exc}")
            for job in batch:
                job.done = True

    def _commit_or_revert(self, entries: list[Entry], changes: int) -> None:
        """Commits entries (holding `changes` changes), or reverts them in Prolog and re-raises."""
        try:
            self._commit(entries, changes)
        except Exception:
            for entry in reversed(entries):
                self._bridge.request(f"undo({prolog_text.number(entry.time)})", entry.changes)
            raise

    def _commit(self, entries: list[Entry], changes: int) -> None:
        """Makes entries durable (when journaled) and advances the position.

        `changes` counts their fact changes, toward the next snapshot."""
        if not entries:
            return
        if self._journal is not None:
            self._journal.append(entries)
        self._seq = entries[-1].seq
        self._changes_since_snapshot += changes

    def _next_time(self) -> float:
        """Server UTC transaction time, strictly increasing, in whole microseconds."""
        now = round(time.time(), 6)
        if now <= self._last_time:
            now = round(self._last_time + 1e-6, 6)
        self._last_time = now
        return now

    # -- recovery -------------------------------------------------------------

    def _recover(self) -> None:
        assert self._journal is not None and self.data_dir is not None
        position = 0
        snapshot = self.data_dir / SNAPSHOT_NAME
        if snapshot.is_file() and self._snapshot_intact(snapshot):
            reply = self._bridge.request(f"load_snapshot({prolog_text.atom(str(snapshot))})")
            if "error" in reply:
                self._bridge.request("clear")
            else:
                position = reply["position"]
        last_seq, last_time = self._journal.last()
        if position > last_seq:
            # A snapshot ahead of the journal cannot be trusted: rebuild.
            self._bridge.request("clear")
            position = 0
        replayed = 0
        for rows in self._journal.entries(after=position):
            payload = "[" + ",".join(f"tx({prolog_text.number(t)},{changes})" for _, t, changes in rows) + "]"
            reply = self._reply(self._bridge.request("replay", payload))
            replayed += reply["replayed"]
        self._seq = last_seq
        self._last_time = last_time
        self._changes_since_snapshot = replayed
        if replayed >= self.snapshot_every and not self.read_only:
            self._save_snapshot()

    def _save_snapshot(self) -> None:
        assert self.data_dir is not None
        path = self.data_dir / SNAPSHOT_NAME
        with self._bridge.exclusive():
            self._reply(self._bridge.request(f"save_snapshot({prolog_text.atom(str(path))}, {self._seq})"))
        _fsync(path)
        digest_path = self.data_dir / SNAPSHOT_DIGEST_NAME
        tmp = digest_path.with_suffix(".tmp")
        tmp.write_text(_file_digest(path) + "\n")
        _fsync(tmp)
        tmp.replace(digest_path)
        self._changes_since_snapshot = 0

    def _snapshot_intact(self, snapshot: Path) -> bool:
        """True when the snapshot's SHA-256 matches the digest written with it."""
        assert self.data_dir is not None
        digest_path = self.data_dir / SNAPSHOT_DIGEST_NAME
        try:
            expected = digest_path.read_text().strip()
        except OSError:
            return False
        return expected == _file_digest(snapshot)

    # -- helpers --------------------------------------------------------------

    def _check_writable(self) -> None:
        if self.read_only:
            raise QueryError("permission_error", "the knowledge base is open read-only")

    def _check_open(self) -> None:
        if self._closed:
            raise QueryError("permission_error", "the knowledge base is closed")

    def _check_query(self, query: str) -> None:
        if not isinstance(query, str):
            raise QueryError("type_error", "query must be a string")
        if len(query.encode("utf-8")) > self.max_query_bytes:
            raise QueryError("resource_error", f"query text exceeds {self.max_query_bytes} bytes")
        if nesting_depth(query) > MAX_NESTING:
            raise QueryError("resource_error", f"query nests deeper than {MAX_NESTING} brackets")

    @staticmethod
    def _reply(reply: dict[str, Any]) -> dict[str, Any]:
        if "error" in reply:
            raise QueryError(reply["error"]["type"], reply["error"]["message"])
        return reply

    def _release(self) -> None:
        global _open_instance
        self._closed = True
        if self._journal is not None:
            self._journal.close()
        self._bridge.request("clear")
        with _open_lock:
            if _open_instance is self:
                _open_instance = None


def _file_digest(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as f:
        while chunk := f.read(1 << 20):
            digest.update(chunk)
    return digest.hexdigest()


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
