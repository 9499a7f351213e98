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

import functools
import hashlib
import json
import logging
import os
import re
import sqlite3
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tracekb.kb import prolog_text
from tracekb.kb.errors import QueryError
from tracekb.kb.files import fsync_path, make_private, sha256_file, write_durably
from tracekb.kb.owl import imports, rdf
from tracekb.kb.trail import audit
from tracekb.kb.trail.checkpoints import Checkpoint, CheckpointError, Checkpoints, Signer, load_frontier
from tracekb.kb.trail.journal import FIELDS, Entry, Journal, canonical, rfc3339
from tracekb.kb.trail.lock import WriterLock
from tracekb.kb.trail.merkle import leaf_hash

from .bridge import PrologBridge

log = logging.getLogger("tracekb.kb")

SNAPSHOT_NAME = "snapshot.kbs"
SNAPSHOT_DIGEST_NAME = "snapshot.kbs.sha256"
MAX_NESTING = 1000
_BRACKETS = re.compile(r"[()\[\]{}]")
JOURNAL_NAME = "journal.sqlite"

# A wall clock read this far behind the last transaction time is a backwards step
# (the strictly increasing transaction times run ahead of it by a few microseconds
# at most otherwise).
CLOCK_STEP = 0.001
MEANINGS = ("reviewed", "approved")
_QUOTED = re.compile(r"'(?:[^'\\]|\\.)*'|\"(?:[^\"\\]|\\.)*\"")
_ENDS_BELIEF = re.compile(r"[\[,]end\(")
_INTERVAL_END = re.compile(r"add\(pos,('(?:[^'\\]|\\.)*'),'http://www\.ease-crc\.org/ont/SOMA\.owl#hasIntervalEnd'")

_open_lock = threading.Lock()
_open_instance: "KnowledgeBase | None" = None


def parse_time(value: float | int | str) -> float:
    """Unix seconds from a number or an RFC 3339 string with its UTC offset (`client.values.timestamp`)."""
    # The clients check with the same function; imported here because the client package takes
    # half a second to import, which an engine that is never asked about the past need not pay.
    from tracekb.client.values import timestamp

    try:
        return timestamp(value)
    except TypeError as exc:
        raise QueryError("type_error", str(exc)) from None
    except ValueError as exc:
        raise QueryError("domain_error", str(exc)) from None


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


@dataclass(frozen=True)
class Ask:
    """The arguments of one `KnowledgeBase.ask`, for `ask_each`."""

    query: str
    limit: int = 100
    as_of: float | int | str | None = None
    explain: bool = False


@dataclass
class _Write:
    """A pending TELL or UNTELL waiting for its group commit."""

    op: str
    query: str
    reason: str | None
    actor: str
    role: str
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
    read-only, nothing is told, and no file in the directory is created or
    changed.  A writable open takes the directory's writer lock (`tracekb.kb.trail.lock`)
    first, so a second writer is refused.  Only one knowledge base can be open
    per process, because the Prolog store is process-wide.

    With a data directory the journal is an audit trail (see `tracekb.kb.trail.journal`,
    `tracekb.kb.trail.checkpoints`, `tracekb.kb.trail.audit`): a signed checkpoint is written every
    `checkpoint_every` entries or `checkpoint_interval` seconds, on
    `checkpoint()` and on `close()`, also into `witness_dir` when given.
    `gmp=True` refuses, with `domain_error`, a change that ends a belief
    (any untell, or a tell whose changes end one) without a reason.

    An ask runs for at most `time_limit` seconds, and its answer may be at most
    `max_answer_bytes` large (8 bytes a value plus the UTF-8 bytes of its texts,
    about its JSON size); a larger one is refused with `resource_error`.
    """

    def __init__(
        self,
        data_dir: str | os.PathLike[str] | None = None,
        ontologies: Iterable[str | os.PathLike[str]] = (),
        rules: Iterable[str | os.PathLike[str]] = (),
        *,
        time_limit: float = 5.0,
        max_query_bytes: int = 1 << 20,
        max_answer_bytes: int = 64 << 20,
        snapshot_every: int = 200_000,
        read_only: bool = False,
        gmp: bool = False,
        checkpoint_every: int = 1000,
        checkpoint_interval: float = 60.0,
        witness_dir: str | os.PathLike[str] | None = None,
    ) -> None:
        global _open_instance
        with _open_lock:
            if _open_instance is not None:
                raise RuntimeError("another KnowledgeBase is open in this process; close it first")
            _open_instance = self
        self.time_limit = float(time_limit)
        self.max_query_bytes = max_query_bytes
        self.max_answer_bytes = max_answer_bytes
        self.snapshot_every = snapshot_every
        self.read_only = read_only
        self.gmp = gmp
        self._checkpoints: Checkpoints | None = None
        self._checkpoint_timer: threading.Thread | None = None
        self._stopping = threading.Event()
        self._bridge = PrologBridge()
        self._commit_lock = threading.Lock()
        self._pending_lock = threading.Lock()
        self._pending: list[_Write] = []
        self._closed = False
        self._changes_since_snapshot = 0
        self._bridge.request("clear")
        self.data_dir = Path(data_dir) if data_dir is not None else None
        self._journal: Journal | None = None
        self._lock: WriterLock | None = None
        self._commit_failure: tuple[float, str] | None = None
        self._seq = 0
        self._last_time = 0.0
        self._clock_step: tuple[float, float] | None = None
        self._last_wall = 0.0
        try:
            if self.data_dir is not None:
                if not read_only:
                    self.data_dir.mkdir(parents=True, exist_ok=True)
                    self._lock = WriterLock(self.data_dir)
                    self._checkpoints = Checkpoints(self.data_dir, checkpoint_every, checkpoint_interval,
                                                    Path(witness_dir) if witness_dir is not None else None)
                try:
                    self._journal = Journal(self.data_dir / JOURNAL_NAME, read_only=read_only,
                                            frontier=load_frontier(self.data_dir))
                except (FileNotFoundError, sqlite3.Error) as exc:
                    raise QueryError("existence_error", f"cannot open the journal in {self.data_dir}: {exc}") from None
                self._recover()
                if self._checkpoints is not None:
                    self._check_final_checkpoint()
                    self._checkpoints.mark_open()
                    self._checkpoint_timer = threading.Thread(target=self._checkpoint_periodically,
                                                              name="tracekb-checkpoints", daemon=True)
                    self._checkpoint_timer.start()
            for path in ontologies:
                self.load_ontology(path)
            for path in rules:
                self.load_rules(path)
        except BaseException:
            self._release()
            raise

    # -- public API -------------------------------------------------------

    def tell(self, query: str, reason: str | None = None, actor: str = "local", role: str = "local") -> dict[str, Any]:
        """`kb_project(query)`; returns `{"ok", "tx", "bindings"}` once durable.

        `actor` and `role` are journaled with the change (a service caller's
        token name and role; `local` for in-process callers)."""
        return self._write("project", query, reason, actor, role)

    def untell(self, query: str, reason: str | None = None, actor: str = "local", role: str = "local") -> dict[str, Any]:
        """`kb_unproject(query)`: ends the belief in every matching fact."""
        return self._write("unproject", query, reason, actor, role)

    def ask(
        self,
        query: str,
        limit: int = 100,
        as_of: float | int | str | None = None,
        explain: bool = False,
    ) -> dict[str, Any]:
        """`kb_call(query)`; returns `{"truth", "solutions"[, "explanation"]}`."""
        self._check_open()
        request = self._ask_request(query, limit, as_of, explain)
        return self._reply(self._bridge.request(request, query, self.max_answer_bytes))

    def ask_each(self, asks: Sequence[Ask]) -> list[dict[str, Any] | QueryError]:
        """Each ask as `ask` answers it, in one crossing of the bridge; a refused ask has its
        `QueryError` in its place.  Each has its own time limit."""
        self._check_open()
        requests: list[str | QueryError] = []
        for ask in asks:
            try:
                requests.append(self._ask_request(ask.query, ask.limit, ask.as_of, ask.explain))
            except QueryError as error:
                requests.append(error)
        sent = [(request, ask.query) for request, ask in zip(requests, asks) if isinstance(request, str)]
        texts = "[" + ", ".join(prolog_text.string(query) for _, query in sent) + "]"
        header = "ask_each([" + ", ".join(request for request, _ in sent) + "])"
        replies = iter(self._bridge.request(header, texts, self.max_answer_bytes) if sent else ())
        return [request if isinstance(request, QueryError) else _answer(next(replies)) for request in requests]

    def _ask_request(self, query: str, limit: int, as_of: float | int | str | None, explain: bool) -> str:
        """The bridge request for an ask, its arguments checked."""
        self._check_query(query)
        if isinstance(limit, bool) or not isinstance(limit, int) or limit < 0:
            raise QueryError("type_error", "limit must be a non-negative integer")
        if as_of is None:
            return _ask_header(limit, "none", "now", explain, self.time_limit)
        moment = prolog_text.number(parse_time(as_of))
        return _ask_header(limit, moment, moment, explain, self.time_limit)

    def load_ontology(self, path: str | os.PathLike[str], actor: str = "local",
                      _importing: frozenset[Path] = frozenset()) -> dict[str, Any]:
        """Tells the triples of an RDF/OWL file with the universal scope.

        A file whose content was told before is not told again, so a restart
        with the same `ontologies` neither duplicates blank nodes nor revives
        triples that were untold since.  Its `owl:imports` are loaded first
        from local files (`tracekb.kb.owl.imports`); one that is not found is a warning.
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
        """Adds the rules of a SWRL rule file (human-readable syntax, see `tracekb.kb.owl.swrl_text`).

        Names resolve against the loaded ontologies (QUERY_LANGUAGE.md section
        6), so load those first.  Like an ontology, a file is added once per
        content; a rule that cannot be read is skipped with a warning.
        """
        from tracekb.kb.owl import swrl_text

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
        return {"ok": True, "tx": tx, "rules": sum(r.startswith("rule(") for r in rules), "warnings": warnings}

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
            entries = self._clock_entries(tx_time)
            entry = Entry(self._seq + len(entries) + 1, tx_time, actor, "load", f"{kind} sha256:{digest}", str(file),
                          reply["changes"], "local")
            self._commit_or_revert([*entries, entry], reply["count"])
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

    def record(self, op: str, actor: str, detail: str, reason: str | None = None, role: str = "local") -> int:
        """Journals an event that changes no fact (a token created, a failed login).

        Returns its transaction number.
        """
        return self._record(op, actor, role, lambda _: detail, reason)["tx"]

    def _record(self, op: str, actor: str, role: str, detail: Callable[[str], str],
                reason: str | None) -> dict[str, Any]:
        """Journals a fact-less event whose detail text may depend on its UTC time."""
        self._check_open()
        self._check_writable()
        with self._commit_lock, self._bridge.exclusive():
            tx_time = self._next_time()
            entries = self._clock_entries(tx_time)
            utc = rfc3339(tx_time)
            entry = Entry(self._seq + len(entries) + 1, tx_time, actor, op, reason, detail(utc), "[]", role)
            try:
                self._commit([*entries, entry], 0)
            except (sqlite3.Error, OSError) as exc:
                raise QueryError("system_error", f"journal commit failed: {exc}") from None
            return {"tx": entry.seq, "utc": utc, "detail": entry.query}

    def journal_problem(self) -> str | None:
        """Why the journal cannot commit, or None when it can.

        After a failed commit this tries one: it journals a `journal_recovered` event
        naming the first failure, so the answer is None again once commits work, and
        the audit trail shows the outage."""
        failure = self._commit_failure
        if failure is None:
            return None
        try:
            self.record("journal_recovered", "tracekb", f"journal commits failed from {rfc3339(failure[0])}: "
                        f"{failure[1]}", role="system")
        except QueryError:
            since, reason = self._commit_failure or failure
            return f"the journal cannot commit (since {rfc3339(since)}): {reason}"
        return None

    # -- audit trail (see tracekb.kb.trail.audit for the formats) -------------------------------

    def checkpoint(self) -> dict[str, Any]:
        """A signed checkpoint covering the whole journal now: `{"size", "root" (hex), "note"}`.

        A new one is signed and saved unless the newest already covers every entry (e.g. the
        one signed when an episode ended)."""
        self._check_open()
        checkpoints = self._audit_checkpoints()
        with self._commit_lock:
            checkpoint = self._write_checkpoint()
            if checkpoint is None:
                checkpoint = checkpoints.newest or self._write_checkpoint(force=True)
        assert checkpoint is not None
        return checkpoint.as_dict()

    def signer(self) -> Signer:
        """The data directory's Ed25519 key, which signs checkpoints and export statements
        (read-only, it is read from `audit.key`; `permission_error` when it cannot be)."""
        self._audit_journal()
        if self._checkpoints is not None:
            return self._checkpoints.signer
        assert self.data_dir is not None
        try:
            return Signer.load(self.data_dir)
        except CheckpointError as exc:
            raise QueryError("permission_error", f"exports cannot be signed: {exc}") from None

    def entry(self, seq: int) -> dict[str, Any]:
        """Journal entry `seq` as a dict of its canonical fields (`tracekb.kb.trail.journal.FIELDS`)."""
        row = self._audit_journal().row(seq) if isinstance(seq, int) and not isinstance(seq, bool) else None
        if row is None:
            raise QueryError("existence_error", f"no journal entry {seq!r}")
        return dict(zip(FIELDS, row))

    def inclusion_proof(self, seq: int) -> dict[str, Any]:
        """Proof that entry `seq` is in the tree of a fresh checkpoint (`tracekb.kb.trail.audit.bundle` format)."""
        return self.audit_bundle([seq])

    def audit_bundle(self, seqs: Iterable[int]) -> dict[str, Any]:
        """The audit bundle of entries `seqs`; an open store signs a fresh checkpoint for it, a
        read-only one uses the newest saved checkpoint (`tracekb.kb.trail.audit.bundle`)."""
        if self.read_only or self.data_dir is None:
            if self.data_dir is None:
                raise QueryError("existence_error", "an in-memory store keeps no audit trail")
            return audit.bundle(self.data_dir, seqs)
        wanted = audit.entry_numbers(seqs)
        checkpoint = self.checkpoint()
        return audit.bundle_of(self._audit_journal(), checkpoint["note"], checkpoint["size"],
                               audit.public_key_of(self.data_dir), wanted)

    def entries_mentioning(self, iris: Iterable[str], intervals: Iterable[str] | None = None) -> list[int]:
        """Seqs of the entries whose query or changes name one of `iris` (full IRIs, as quoted atoms),
        or the time interval (`dul:hasTimeInterval`) of one of them.  A caller that has read
        those intervals already passes them as `intervals`; otherwise they are looked up."""
        wanted = set(iris)
        found = self._intervals_of(wanted) if intervals is None else set(intervals)
        return self._audit_journal().mentioning(wanted | found)

    def sign_episode(self, episode: str, meaning: str, actor: str, role: str,
                     seqs: list[int], iris: list[str], signer: dict[str, str] | None = None) -> dict[str, Any]:
        """Journals an electronic review signature over the entries `seqs` of `episode`.

        `iris` are the episode's tree (the episode first); their time
        intervals are added.  The entry's detail is the JSON object
        `{"digest", "episode", "iris", "meaning", "name", "role", "seqs"}`,
        `digest` being the hex SHA-256 of the covered entries' leaf hashes in
        seq order.  `signer` (`{"signer", "printed_name"}`, the person who re-authenticated,
        issue 18) is added to the detail and the reply.  Returns `{"tx", "utc", "digest",
        "meaning", "name", ...}`."""
        journal = self._audit_journal()
        if meaning not in MEANINGS:
            raise QueryError("domain_error", f"meaning must be one of {', '.join(MEANINGS)}, not {meaning!r}")
        if not isinstance(episode, str) or not episode:
            raise QueryError("type_error", "episode must be an IRI")
        if not isinstance(seqs, list) or not seqs or not all(isinstance(q, int) and not isinstance(q, bool) for q in seqs):
            raise QueryError("type_error", "seqs must be a non-empty list of entry numbers")
        covered = sorted(set(seqs))
        digest = hashlib.sha256()
        for seq in covered:
            row = journal.row(seq)
            if row is None:
                raise QueryError("existence_error", f"no journal entry {seq}")
            digest.update(leaf_hash(canonical(row)))
        named = [episode, *(i for i in dict.fromkeys(iris) if i != episode)]
        named += sorted(self._intervals_of(set(named)) - set(named))
        detail = json.dumps({"digest": digest.hexdigest(), "episode": episode, "iris": named, "meaning": meaning,
                             "name": actor, "role": role, "seqs": covered, **(signer or {})}, sort_keys=True, separators=(",", ":"),
                            ensure_ascii=False)
        problem = audit.check_signature(self._seq + 1, detail, lambda q: leaf_hash(canonical(journal.row(q))),
                                        lambda q: journal.row(q)[7:9])
        if problem is not None:
            raise QueryError("domain_error", f"cannot sign: {problem}")
        recorded = self._record("signature", actor, role, lambda _: detail, meaning)
        return {"tx": recorded["tx"], "utc": recorded["utc"], "digest": digest.hexdigest(), "meaning": meaning,
                "name": actor, "role": role, "episode": episode, "seqs": covered, **(signer or {})}

    def signatures(self, episode: str) -> list[dict[str, Any]]:
        """The review signatures of `episode`, oldest first, each with `valid` (its digest still matches)."""
        return [s for s in audit.signatures(self._audit_journal()) if s["episode"] == episode]

    def integrity(self) -> dict[str, Any]:
        """`tracekb.kb.trail.audit.verify_store` of the data directory: `{"ok", "size", "root", "checkpoints", "problems",
        "failed" (the failing entries as [first, last] ranges), ...}`."""
        self._check_open()
        if self.data_dir is None:
            return {"ok": False, "size": self._seq, "root": None, "checkpoints": 0, "signatures": 0,
                    "problems": ["in memory: there is no journal to verify"], "failed": []}
        return audit.verify_store(self.data_dir).as_dict()

    def _audit_journal(self) -> Journal:
        self._check_open()
        if self._journal is None:
            raise QueryError("existence_error", "no audit trail: the knowledge base has no data directory")
        return self._journal

    def _audit_checkpoints(self) -> Checkpoints:
        self._audit_journal()
        if self._checkpoints is None:
            raise QueryError("permission_error", "the knowledge base is open read-only: no checkpoints are written")
        return self._checkpoints

    def _intervals_of(self, iris: set[str]) -> set[str]:
        """The `dul:hasTimeInterval` individuals of `iris` (their begin and end are told about them)."""
        found: set[str] = set()
        names = sorted(iris)
        for start in range(0, len(names), 1000):
            chunk = ",".join(prolog_text.atom(i) for i in names[start:start + 1000])
            reply = self.ask(f"member(E, [{chunk}]), triple(E, dul:hasTimeInterval, I)", limit=1_000_000)
            found.update(s["I"]["@id"] for s in reply["solutions"] if "@id" in s.get("I", {}))
        return found

    def _check_final_checkpoint(self) -> None:
        """Journals an `integrity_alert` when the journal no longer ends at the checkpoint
        its last writer signed when it closed: entries were added or removed while no
        writer ran.  `verify` shows the alert; a removal also fails verification."""
        assert self._checkpoints is not None
        final = self._checkpoints.size
        if final == 0 or self._checkpoints.left_open() or self._seq == final:
            return
        if self._seq > final:
            detail = f"{self._seq - final} entries after the final checkpoint at {final} were found at start"
        else:
            detail = f"the journal ends at {self._seq}, below the final checkpoint at {final}"
        log.error("journal integrity: %s", detail)
        self.record("integrity_alert", "tracekb", detail, role="system")

    def _write_checkpoint(self, force: bool = False) -> Checkpoint | None:
        """Signs the tree head now (caller holds the commit lock); skipped when nothing is new."""
        assert self._checkpoints is not None and self._journal is not None
        size, root, subtrees = self._journal.tree_head()
        if size == self._checkpoints.size and not force:
            return None
        return self._checkpoints.write(size, root, subtrees)

    def _checkpoint_periodically(self) -> None:
        assert self._checkpoints is not None
        while not self._stopping.wait(min(self._checkpoints.interval, 1.0)):
            if self._checkpoints.due(self._seq):
                with self._commit_lock:
                    try:
                        self._write_checkpoint()
                    except OSError as exc:
                        log.error("cannot write a checkpoint: %s", exc)

    def _checkpoint_at_episode_end(self, changes: str) -> None:
        """Checkpoints when a tell gave a `soma:Episode` the end of its interval."""
        intervals = [m.group(1) for m in _INTERVAL_END.finditer(changes)]
        for interval in intervals:
            query = f"triple(E, dul:hasTimeInterval, {interval}), has_type(E, soma:'Episode')"
            try:
                if self.ask(query, limit=1)["truth"] == "true":
                    with self._commit_lock:
                        self._write_checkpoint()
                    return
            except (QueryError, OSError) as exc:
                log.error("cannot checkpoint at an episode end: %s", exc)
                return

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

    def read(self, request: str) -> dict[str, Any]:
        """The reply of a read-only extension request (a `kb_api` clause such as `neem(...)`).

        `request` is term text built from trusted values with `tracekb.kb.prolog_text`."""
        self._check_open()
        return self._reply(self._bridge.request(request))

    def snapshot(self) -> None:
        """Writes a snapshot of the store so the next start skips the journal."""
        self._check_open()
        self._check_writable()
        if self.data_dir is None:
            return
        with self._commit_lock:
            self._save_snapshot()

    def close(self) -> None:
        """Writes a checkpoint and a snapshot (with a data directory) and releases the store."""
        if self._closed:
            return
        try:
            self._stopping.set()
            if self._checkpoint_timer is not None:
                self._checkpoint_timer.join()
            if self._checkpoints is not None and self._journal is not None:
                try:
                    with self._commit_lock:
                        self._write_checkpoint()
                    self._checkpoints.mark_closed()
                except OSError as exc:
                    # writer.open stays: verify then reads the tail as an unclean stop's.
                    log.error("cannot write the closing checkpoint: %s", exc)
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

    def _write(self, op: str, query: str, reason: str | None, actor: str, role: str) -> dict[str, Any]:
        self._check_open()
        self._check_writable()
        self._check_query(query)
        if reason is not None and not isinstance(reason, str):
            raise QueryError("type_error", "reason must be a string")
        if self.gmp and op == "unproject" and not (reason and reason.strip()):
            raise QueryError("domain_error", "an untell needs a reason (the service runs with --gmp)")
        job = _Write(op, query, reason, actor, role)
        with self._pending_lock:
            self._pending.append(job)
        with self._commit_lock:
            if not job.done:
                with self._pending_lock:
                    batch, self._pending = self._pending, []
                self._apply_batch(batch)
        if job.error is not None:
            raise job.error
        assert job.result is not None and job.entry is not None
        if self._checkpoints is not None and "hasIntervalEnd" in job.entry.changes:
            self._checkpoint_at_episode_end(job.entry.changes)
        return job.result

    def _apply_batch(self, batch: list[_Write]) -> None:
        applied: list[_Write] = []
        entries: list[Entry] = []
        changes = 0
        with self._bridge.exclusive():
            for job in batch:
                tx_time = self._next_time()
                request = f"tell({job.op}, {prolog_text.number(tx_time)}, {prolog_text.number(self.time_limit)})"
                reply = self._bridge.request(request, job.query)
                if "error" in reply:
                    job.error = QueryError(reply["error"]["type"], reply["error"]["message"])
                    continue
                if self.gmp and not (job.reason and job.reason.strip()) and _ends_belief(reply["changes"]):
                    self._bridge.request(f"undo({prolog_text.number(tx_time)})", reply["changes"])
                    job.error = QueryError("domain_error", "this tell ends a belief and needs a reason "
                                                           "(the service runs with --gmp)")
                    continue
                entries += self._clock_entries(tx_time, self._seq + len(entries))
                seq = self._seq + len(entries) + 1
                job.entry = Entry(seq, tx_time, job.actor, job.op, job.reason, job.query, reply["changes"], job.role)
                job.result = {"ok": True, "tx": seq, "bindings": reply["bindings"]}
                changes += reply["count"]
                applied.append(job)
                entries.append(job.entry)
            try:
                self._commit_or_revert(entries, changes)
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
            try:
                self._journal.append(entries)
            except Exception as exc:
                since = self._commit_failure[0] if self._commit_failure else time.time()
                self._commit_failure = (since, str(exc))
                raise
            self._commit_failure = None
        self._seq = entries[-1].seq
        self._changes_since_snapshot += changes
        if self._checkpoints is not None and self._checkpoints.due(self._seq):
            try:
                self._write_checkpoint()
            except OSError as exc:
                # The entries are durable; the next checkpoint will cover them.
                log.error("cannot write a checkpoint: %s", exc)

    def _next_time(self) -> float:
        """Server UTC transaction time, strictly increasing, in whole microseconds.

        A wall clock found stepped back is noted for `_clock_entries`."""
        wall = time.time()
        step = wall < self._last_wall - CLOCK_STEP
        if step:
            self._clock_step = (wall, self._last_wall)
        self._last_wall = wall
        now = round(wall, 6)
        if now <= self._last_time:
            # After a step, leave a microsecond free for the clock_step entry.
            now = round(self._last_time + (2e-6 if step else 1e-6), 6)
        self._last_time = now
        return now

    def _clock_entries(self, tx_time: float, seq: int | None = None) -> list[Entry]:
        """A `clock_step` entry for a backwards step of the wall clock seen since the last one.

        It is journaled (and flagged by `verify`) just before the entry stamped
        `tx_time`, and takes the microsecond before it."""
        if self._clock_step is None:
            return []
        wall, last = self._clock_step
        self._clock_step = None
        detail = (f"wall clock stepped back {last - wall:.6f} s, from {rfc3339(last)} to {rfc3339(wall)}; "
                  f"transaction times stay increasing")
        seq = self._seq if seq is None else seq
        return [Entry(seq + 1, round(tx_time - 1e-6, 6), "tracekb", "clock_step", "backwards clock step", detail, "[]", "system")]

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
        self._last_time = self._last_wall = last_time
        self._changes_since_snapshot = replayed
        if replayed >= self.snapshot_every and not self.read_only:
            self._save_snapshot()

    def _save_snapshot(self) -> None:
        assert self.data_dir is not None
        path = self.data_dir / SNAPSHOT_NAME
        # The snapshot holds what the journal holds: Prolog writes it to `<path>.tmp` and renames
        # that, so a temporary file made private first keeps its mode through both.
        make_private(path.with_name(path.name + ".tmp"))
        with self._bridge.exclusive():
            self._reply(self._bridge.request(f"save_snapshot({prolog_text.atom(str(path))}, {self._seq})"))
        fsync_path(path)
        digest_path = self.data_dir / SNAPSHOT_DIGEST_NAME
        write_durably(digest_path, (sha256_file(path) + "\n").encode())
        self._changes_since_snapshot = 0

    def _snapshot_intact(self, snapshot: Path) -> bool:
        """True when the snapshot's SHA-256 matches the digest written with it."""
        assert self.data_dir is not None
        digest_path = self.data_dir / SNAPSHOT_DIGEST_NAME
        try:
            expected = digest_path.read_text().strip()
        except OSError:
            return False
        return expected == sha256_file(snapshot)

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
        try:
            size = len(query.encode("utf-8"))
        except UnicodeEncodeError as error:
            raise QueryError("syntax_error", f"query text is not Unicode text: {error.reason} "
                             f"at character {error.start}") from None
        if size > self.max_query_bytes:
            raise QueryError("resource_error", f"query text exceeds {self.max_query_bytes} bytes")
        if "\x00" in query:
            # Prolog's C interface ends text at a NUL byte.
            raise QueryError("syntax_error", "query text contains a NUL character")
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
        if self._lock is not None:
            self._lock.release()
        self._bridge.request("clear")
        with _open_lock:
            if _open_instance is self:
                _open_instance = None


@functools.lru_cache(maxsize=64)
def _ask_header(limit: int, view: str, now: str, explain: bool, time_limit: float) -> str:
    """The bridge request of an ask; `now` is a time or `now`, the clock's time in Prolog.
    The same text for every ask with the same arguments, so Prolog reads it once."""
    return (f"ask({limit}, {view}, {now}, {'true' if explain else 'false'}, "
            f"{prolog_text.number(time_limit)})")


def _answer(reply: dict[str, Any]) -> dict[str, Any] | QueryError:
    """A reply of `ask_each`: the answer, or its error as a `QueryError`."""
    try:
        return KnowledgeBase._reply(reply)
    except QueryError as error:
        return error


def _ends_belief(changes: str) -> bool:
    """Whether a change list (Prolog text) ends a belief: an `end(...)` outside quoted text."""
    return "end(" in changes and _ENDS_BELIEF.search(_QUOTED.sub("''", changes)) is not None
