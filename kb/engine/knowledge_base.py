"""The knowledge base: TELL, UNTELL and ASK over the Prolog store, journaled.

`KnowledgeBase` opens and closes the store and answers; its collaborators each do one
job: `writer` the group commit of every journal entry, `sources` the ontology and rule
files, `recovery` and `snapshots` the start, `audit_view` the audit trail, `protocol` the
text of every request to Prolog, `checks` the arguments refused before they reach it.
"""

from __future__ import annotations

import functools
import logging
import os
import sqlite3
import threading
import time  # noqa: F401 -- the time module TxClock reads; tests step the clock through `knowledge_base.time`
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tracekb.kb.errors import QueryError
from tracekb.kb.trail.checkpoints import Checkpoints, Signer
from tracekb.kb.trail.journal import Journal, rfc3339
from tracekb.kb.trail.lock import WriterLock

from . import protocol, recovery, snapshots
from .archive import CACHE, Archive
from .audit_view import AuditTrail
from .bridge import BUSY, PrologBridge
from .checks import Explain, check_explain, check_query, check_reason, parse_time
from .follower import Follower, Lag
from .sources import Sources
from .writer import Write, Writer

log = logging.getLogger("tracekb.kb")

_open_lock = threading.Lock()
_open_instance: "KnowledgeBase | None" = None


@dataclass(frozen=True)
class Ask:
    """The arguments of one `KnowledgeBase.ask`, for `ask_each`."""

    query: str
    limit: int = 100
    as_of: float | int | str | None = None
    explain: Explain = False
    #: Seconds the ask may run; None is the knowledge base's `time_limit`.
    time_limit: float | None = None
    #: Values for some of the query's variables (`KnowledgeBase.ask`), None for none.
    bindings: Mapping[str, Any] | None = None


class PreparedAsk:
    """A query text compiled once (`KnowledgeBase.prepare`), asked with values for its variables.

    The engine keeps the compiled query in its memo of query texts (`kb_prepared.pl`); `ask`
    binds the values as terms, never as text (`KnowledgeBase.ask`, `bindings`)."""

    def __init__(self, kb: "KnowledgeBase", query: str, variables: Sequence[str]) -> None:
        self._kb = kb
        #: The query text.
        self.query = query
        #: The names of the query's variables, in their order in the text.
        self.variables: tuple[str, ...] = tuple(variables)

    def ask(self, bindings: Mapping[str, Any] | None = None, *, limit: int = 100,
            as_of: float | int | str | None = None, explain: Explain = False) -> dict[str, Any]:
        """`KnowledgeBase.ask` of the query with `bindings`: the same answer as the query with
        those values written in its text, the bound variables left out of the solutions."""
        return self._kb.ask(self.query, limit, as_of, explain, bindings=bindings)

    def __repr__(self) -> str:
        return f"PreparedAsk({self.query!r})"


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
    `store`, a `postgresql://` URL, keeps the journal and its checkpoints in that database
    (`tracekb.kb.trail.postgres`) instead of `journal.sqlite` and `checkpoints/`; the data
    directory, which it needs, keeps the rest (key, tokens, snapshot, blobs).
    `gmp=True` refuses, with `domain_error`, a change that ends a belief
    (any untell, or a tell whose changes end one) without a reason, and lets the verdict of a
    learned model that is not validated decide nothing in a rule body (`kb_validation.pl`).

    An ask runs for at most `time_limit` seconds, and its answer may be at most
    `max_answer_bytes` large (8 bytes a value plus the UTF-8 bytes of its texts,
    about its JSON size); a larger one is refused with `resource_error`.

    `archive_after` (seconds, None never: the default) archives an episode that long after its
    end: its facts leave memory for the store's facts table (`tracekb.kb.engine.archive`); a
    timer calls `archive()`.  A question about now then sees the working set only; NEEM reads,
    exports, the report (`read_with`, `ask_about`) and asks as of a time that name an archived
    episode's IRIs load it back, at most `archive_cache` episodes at a time.

    A read-only store writes nothing in its data directory, which may be a writer's or a copy
    of one: it starts from the data directory's snapshot when that fits the journal (a reader
    beside the writer, `tracekb serve --workers`), and with `snapshot_cache`, a directory of its
    own (made mode 0700), also keeps its own snapshot there, written after `snapshot_every`
    changes followed and at `close()`, so that its next start replays only the entries after
    it (`tracekb serve --replica-of --cache`).  A snapshot is used only when the journal's entry
    at its position is still the one it was made after (`recovery.recover`).
    `replayed_at_start` is the number of journal entries the start replayed after its snapshot.

    The audit methods (`checkpoint` to `integrity`) are `AuditTrail`'s (`audit_view`).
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
        store: str | None = None,
        archive_after: float | None = None,
        archive_cache: int = CACHE,
        snapshot_cache: str | os.PathLike[str] | None = None,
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
        self._archive_timer: threading.Thread | None = None
        self._stopping = threading.Event()
        self._bridge = PrologBridge()
        # Held for every journal commit, checkpoint and snapshot: each sees a whole transaction.
        self._commit_lock = threading.Lock()
        self._closed = False
        self._bridge.request(protocol.clear())
        self._bridge.request(protocol.gmp(gmp))
        self.data_dir = Path(data_dir) if data_dir is not None else None
        self.store = store
        #: the journal entries the start replayed after the snapshot it loaded
        self.replayed_at_start = 0
        #: where this store writes its snapshots: the data directory, a read-only one's cache, or None
        self._snapshot_dir = self.data_dir if not read_only else (
            Path(snapshot_cache) if snapshot_cache is not None else None)
        self._journal: Journal | None = None
        self._lock: WriterLock | None = None
        self._writer = Writer(self)
        self._audit = AuditTrail(self)
        self._sources = Sources(self)
        self._follower = Follower(self) if read_only else None
        try:
            self._archive = Archive(self, archive_after, archive_cache)
            if archive_after is not None and self.data_dir is None:
                raise QueryError("domain_error", "archive_after needs a data directory (the facts table is in "
                                                 "its journal store)")
            if snapshot_cache is not None and not (read_only and self.data_dir is not None):
                raise QueryError("domain_error", "snapshot_cache is a read-only store's with a data directory: a "
                                                 "writer keeps its snapshot in its data directory")
            if store is not None and self.data_dir is None:
                raise QueryError("domain_error", "a journal store needs a data directory beside it (its key, "
                                                 "tokens and snapshot)")
            if self.data_dir is not None:
                if not read_only:
                    self.data_dir.mkdir(parents=True, exist_ok=True)
                    self._lock = WriterLock(self.data_dir)
                self._journal = recovery.open_journal(self.data_dir, read_only, store)
                if self._snapshot_dir is not None and read_only:
                    snapshots.private_directory(self._snapshot_dir)
                if not read_only:
                    self._checkpoints = Checkpoints(self.data_dir, checkpoint_every, checkpoint_interval,
                                                    Path(witness_dir) if witness_dir is not None else None,
                                                    self._journal.store.notes)
                self._recover()
                if self._checkpoints is not None:
                    self._audit.check_final_checkpoint()
                    self._checkpoints.mark_open()
                    self._checkpoint_timer = threading.Thread(target=self._audit.checkpoint_periodically,
                                                              args=(self._stopping,),
                                                              name="tracekb-checkpoints", daemon=True)
                    self._checkpoint_timer.start()
                if archive_after is not None and not read_only:
                    self._archive_timer = threading.Thread(target=self._archive.periodically, args=(self._stopping,),
                                                           name="tracekb-archive", daemon=True)
                    self._archive_timer.start()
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
        explain: Explain = False,
        *,
        bindings: Mapping[str, Any] | None = None,
    ) -> dict[str, Any]:
        """`kb_call(query)`; returns `{"truth", "solutions"[, "explanation"]}`.  `explain=True`
        explains with the decisive atoms, `explain="all"` with every missing atom.

        `bindings` maps some of the query's variable names to values (`IRI`, `str` for a string
        literal, numbers, bools, `TypedLiteral`, lists of them; `tracekb.client.values`): they
        are bound as terms, so the answer is that of the query with the values in its text,
        and the bound variables are not in the solutions.  A name the query has not is an
        `existence_error`, a value of another type a `type_error`."""
        self._check_open()
        request, payload = self._ask_request(query, limit, as_of, explain, None, bindings)
        if as_of is None or not self._archive.archived:
            return self._reply(self._bridge.request(request, payload, self.max_answer_bytes))
        return self._archive.with_loaded(self._archive_named(query, payload), lambda: self._reply(
            self._bridge.request(request, payload, self.max_answer_bytes)))

    def prepare(self, query: str) -> PreparedAsk:
        """The query compiled once (read, its prefixes expanded, checked against the whitelist),
        for asks with values bound to its variables (`PreparedAsk.ask`).  Raises the query's
        error now, as an ask of it would."""
        self._check_open()
        check_query(query, self.max_query_bytes)
        reply = self._reply(self._bridge.request(protocol.prepare(self.time_limit), query))
        return PreparedAsk(self, query, reply["variables"])

    def ask_about(self, episodes: Iterable[str], query: str, limit: int = 100,
                  as_of: float | int | str | None = None, explain: Explain = False) -> dict[str, Any]:
        """`ask` as the store answered it before `episodes` were archived: now (with them) or
        as of a time, their archived facts loaded.  The report asks about an episode's actions so."""
        self._check_open()
        self._check_ask(query, limit, explain)
        episodes = [e for e in episodes if e in self._archive.archived]
        if not episodes:
            return self.ask(query, limit, as_of, explain)
        moment = protocol.LATEST if as_of is None else parse_time(as_of)
        request = protocol.ask(limit, moment, None if as_of is None else moment, explain, self.time_limit)
        return self._archive.with_loaded(episodes, lambda: self._reply(
            self._bridge.request(request, query, self.max_answer_bytes)))

    def ask_each(self, asks: Sequence[Ask], as_json: bool = False) -> list[dict[str, Any] | bytes | QueryError]:
        """Each ask as `ask` answers it, in one crossing of the bridge; a refused ask has its
        `QueryError` in its place.  Each has its own time limit.  With `as_json`, an answer
        is mostly its JSON text, `bytes`, as `orjson.dumps` writes the dict (`PrologBridge.request`)."""
        self._check_open()
        requests: list[tuple[str, str] | QueryError] = []
        for ask in asks:
            try:
                requests.append(self._ask_request(ask.query, ask.limit, ask.as_of, ask.explain, ask.time_limit,
                                                  ask.bindings))
            except QueryError as error:
                requests.append(error)
        # An ask as of a time that names archived episodes crosses alone, with them loaded: in
        # the batch, the others would see them too, and an answer would depend on its batch.
        alone: dict[int, dict[str, Any] | QueryError] = {}
        for i, (request, ask) in enumerate(zip(requests, asks)):
            if not isinstance(request, QueryError) and ask.as_of is not None and self._archive.archived:
                named = self._archive_named(ask.query, request[1])
                if named:
                    alone[i] = _answer(self._archive.with_loaded(named, functools.partial(
                        self._bridge.request, request[0], request[1], self.max_answer_bytes)))
        sent = [request for i, request in enumerate(requests) if not isinstance(request, QueryError) and i not in alone]
        header = protocol.ask_each([request for request, _ in sent])
        texts = protocol.ask_each_payload(payload for _, payload in sent)
        replies = iter(self._bridge.request(header, texts, self.max_answer_bytes, as_json=as_json) if sent else ())
        return [alone[i] if i in alone else request if isinstance(request, QueryError) else _answer(next(replies))
                for i, request in enumerate(requests)]

    def try_ask(self, ask: Ask, time_limit: float | None = None, as_json: bool = False) -> dict[str, Any] | bytes | None:
        """`ask` answered at once on the calling thread, as `ask` answers it, or None when
        another thread's request holds the bridge (the caller then waits its turn elsewhere:
        the service's event loop hands such an ask to its ask thread).  `time_limit`, when
        given, replaces the ask's own; `as_json` as for `ask_each`."""
        self._check_open()
        request, payload = self._ask_request(ask.query, ask.limit, ask.as_of, ask.explain,
                                             ask.time_limit if time_limit is None else time_limit, ask.bindings)
        if ask.as_of is not None and self._archive.archived:
            return None  # it may load archived episodes first: the ask thread's work
        reply = self._bridge.request(request, payload, self.max_answer_bytes, wait=False, as_json=as_json)
        return None if reply is BUSY else self._reply(reply)

    def _archive_named(self, query: str, payload: str) -> list[str]:
        """The archived episodes an ask names, in its text or in the values bound to it."""
        named = self._archive.named(query)
        return named if payload is query else sorted({*named, *self._archive.named(payload)})

    def _check_ask(self, query: str, limit: int, explain: Explain) -> None:
        """Refuses an ask's text, limit or explain before it reaches Prolog (QueryError)."""
        check_query(query, self.max_query_bytes)
        check_explain(explain)
        if isinstance(limit, bool) or not isinstance(limit, int) or limit < 0:
            raise QueryError("type_error", "limit must be a non-negative integer")

    def _ask_request(self, query: str, limit: int, as_of: float | int | str | None, explain: Explain,
                     time_limit: float | None = None,
                     bindings: Mapping[str, Any] | None = None) -> tuple[str, str]:
        """The bridge request for an ask and its payload, its arguments checked."""
        self._check_ask(query, limit, explain)
        moment = None if as_of is None else parse_time(as_of)
        seconds = self.time_limit if time_limit is None else time_limit
        if not bindings:
            return protocol.ask(limit, moment, moment, explain, seconds), query
        if not isinstance(bindings, Mapping):
            raise QueryError("type_error", "bindings must map variable names to values")
        payload = protocol.ask_bound_payload(bindings)
        check_query(payload, self.max_query_bytes)
        return protocol.ask_bound(limit, moment, moment, explain, seconds, query), payload

    def load_ontology(self, path: str | os.PathLike[str], actor: str = "local",
                      _importing: frozenset[Path] = frozenset()) -> dict[str, Any]:
        """Tells the triples of an RDF/OWL file with the universal scope.

        A file whose content was told before is not told again, so a restart
        with the same `ontologies` neither duplicates blank nodes nor revives
        triples that were untold since.  Its `owl:imports` are loaded first
        from local files (`tracekb.kb.owl.imports`); one that is not found is a warning.
        """
        return self._sources.load_ontology(path, actor, _importing)

    def load_rules(self, path: str | os.PathLike[str], actor: str = "local") -> dict[str, Any]:
        """Adds the rules of a SWRL rule file (human-readable syntax, see `tracekb.kb.owl.swrl_text`).

        Names resolve against the loaded ontologies (QUERY_LANGUAGE.md section
        6), so load those first.  Like an ontology, a file is added once per
        content; a rule that cannot be read is skipped with a warning.
        """
        return self._sources.load_rules(path, actor)

    def record(self, op: str, actor: str, detail: str, reason: str | None = None, role: str = "local") -> int:
        """Journals an event that changes no fact (a token created, a failed login).

        Returns its transaction number.
        """
        return self._record(op, actor, role, detail, reason)["tx"]

    def _record(self, op: str, actor: str, role: str, detail: str, reason: str | None) -> dict[str, Any]:
        """Journals a fact-less event; `{"tx", "utc", "detail"}`."""
        self._check_open()
        self._check_writable()
        return self._writer.record(op, actor, role, detail, reason)

    def journal_problem(self) -> str | None:
        """Why the journal cannot commit, or None when it can.

        After a failed commit this tries one: it journals a `journal_recovered` event
        naming the first failure, so the answer is None again once commits work, and
        the audit trail shows the outage."""
        failure = self._writer.commit_failure
        if failure is None:
            return None
        try:
            self.record("journal_recovered", "tracekb", f"journal commits failed from {rfc3339(failure[0])}: "
                        f"{failure[1]}", role="system")
        except QueryError:
            since, reason = self._writer.commit_failure or failure
            return f"the journal cannot commit (since {rfc3339(since)}): {reason}"
        return None

    # -- audit trail: AuditTrail's, see there and tracekb.kb.trail.audit for the formats --------

    def checkpoint(self) -> dict[str, Any]:
        """A signed checkpoint covering the whole journal now: `{"size", "root" (hex), "note"}`."""
        return self._audit.checkpoint()

    def signer(self) -> Signer:
        """The data directory's Ed25519 key, which signs checkpoints and export statements."""
        return self._audit.signer()

    def entry(self, seq: int) -> dict[str, Any]:
        """Journal entry `seq` as a dict of its canonical fields."""
        return self._audit.entry(seq)

    def inclusion_proof(self, seq: int) -> dict[str, Any]:
        """Proof that entry `seq` is in the tree of a fresh checkpoint (an audit bundle of it)."""
        return self._audit.audit_bundle([seq])

    def audit_bundle(self, seqs: Iterable[int]) -> dict[str, Any]:
        """The audit bundle of entries `seqs`."""
        return self._audit.audit_bundle(seqs)

    def entries_mentioning(self, iris: Iterable[str], intervals: Iterable[str] | None = None) -> list[int]:
        """Seqs of the entries that name one of `iris` or of their time intervals."""
        return self._audit.entries_mentioning(iris, intervals)

    def sign_episode(self, episode: str, meaning: str, actor: str, role: str,
                     seqs: list[int], iris: list[str], signer: dict[str, str] | None = None) -> dict[str, Any]:
        """Journals an electronic review signature over the entries `seqs` of `episode`."""
        return self._audit.sign_episode(episode, meaning, actor, role, seqs, iris, signer)

    def signatures(self, episode: str) -> list[dict[str, Any]]:
        """The review signatures of `episode`, oldest first, each with `valid`."""
        return self._audit.signatures(episode)

    def integrity(self) -> dict[str, Any]:
        """`tracekb.kb.trail.audit.verify_store` of the data directory, as a dict."""
        return self._audit.integrity()

    # -- the store --------------------------------------------------------------

    @property
    def tx(self) -> int:
        """The number of the newest transaction applied (0 before the first): the journal seq
        this store is at, which a read-only store's `catch_up` advances."""
        return self._writer.seq

    def catch_up(self) -> int:
        """Applies, in order, every journal entry committed after `tx` (by another process:
        this one is read-only) and returns the new position; see `tracekb.kb.engine.follower`.

        Each entry is checked against its stored leaf hash, each new checkpoint against the
        data directory's `audit.pub`; `IntegrityError` names the first that fails, and
        following stops there.  `system_error` when the journal cannot be read (try again)."""
        self._check_open()
        if self._follower is None:
            raise QueryError("permission_error", "this knowledge base writes its journal: it has nothing to follow")
        return self._follower.catch_up()

    def lag(self) -> Lag:
        """How far a read-only store is behind its journal (`Lag`)."""
        self._check_open()
        if self._follower is None:
            return Lag(self.tx, self.tx, 0, 0.0)
        return self._follower.lag()

    @property
    def follow_failure(self) -> str | None:
        """Why following stopped (the entry named), or None while it goes on."""
        failure = self._follower.failure if self._follower is not None else None
        return failure.message if failure is not None else None

    def statistics(self) -> dict[str, Any]:
        """Counts of stored records and the journal position."""
        self._check_open()
        stats = self._reply(self._bridge.request(protocol.statistics()))
        stats["tx"] = self._writer.seq
        stats.update(self._archive.statistics())
        return stats

    def read(self, request: str) -> dict[str, Any]:
        """The reply of a read-only extension request (a `kb_api` clause such as `neem(...)`).

        `request` is built by `tracekb.kb.engine.protocol` (e.g. `protocol.neem_facts`)."""
        self._check_open()
        return self._reply(self._bridge.request(request))

    def read_with(self, episodes: Iterable[str], request: str) -> dict[str, Any]:
        """`read(request)` with the archived ones of `episodes` loaded (a NEEM read of them, as of a
        time or `protocol.LATEST`)."""
        self._check_open()
        return self._archive.with_loaded(episodes, lambda: self._reply(self._bridge.request(request)))

    def archived(self) -> dict[str, Any]:
        """The archived episodes by IRI (`tracekb.kb.trail.archive_table.Archived`)."""
        return dict(self._archive.archived)

    def archived_changed(self) -> set[str]:
        """The archived episodes whose facts changed in memory after their archive (a fact told
        about one of their nodes): their entry in the list of episodes is not the archived one."""
        self._check_open()
        return set(self._archive.changed())

    def archived_summaries(self) -> dict[str, dict[str, Any]]:
        """Each archived episode's entry in the list of episodes now, by IRI (`archived_changed`
        ones computed, the others as archived)."""
        self._check_open()
        return self._archive.summaries()

    def archive(self, now: float | None = None) -> int:
        """Archives every episode whose end is `archive_after` seconds before `now` (default the
        clock's time); how many.  None are without `archive_after`."""
        self._check_open()
        self._check_writable()
        return self._archive.run(now)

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
            if self._archive_timer is not None:
                self._archive_timer.join()
            if self._checkpoints is not None and self._journal is not None:
                try:
                    with self._commit_lock:
                        self._audit.write_checkpoint()
                    self._checkpoints.mark_closed()
                except OSError as exc:
                    # writer.open stays: verify then reads the tail as an unclean stop's.
                    log.error("cannot write the closing checkpoint: %s", exc)
            if (self._snapshot_dir is not None and self._journal is not None and self._writer.changes_since_snapshot
                    and self.follow_failure is None):  # a journal that did not verify: no snapshot of it
                self._save_snapshot_locked()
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
        check_query(query, self.max_query_bytes)
        if reason is not None and not isinstance(reason, str):
            raise QueryError("type_error", "reason must be a string")
        if reason is not None:
            check_reason(reason)
        if self.gmp and op == "unproject" and not (reason and reason.strip()):
            raise QueryError("domain_error", "an untell needs a reason (the service runs with --gmp)")
        if op == "unproject" and self._archive.archived and (named := self._archive.named(query)):
            # Its records are not in memory: the untell would end nothing and say it succeeded.
            raise QueryError("permission_error", f"the untell names a node of the archived episode {named[0]}, "
                                                 f"whose beliefs are in the archive and cannot be ended")
        job = self._writer.write(Write(op, query, reason, actor, role))
        if job.error is not None:
            raise job.error
        assert job.result is not None and job.entry is not None
        if self._checkpoints is not None and job.ended_intervals:
            self._audit.checkpoint_at_episode_end(job.ended_intervals)
        return job.result

    # -- recovery and snapshots ---------------------------------------------------

    def _recover(self) -> None:
        assert self._journal is not None and self.data_dir is not None
        places = [self.data_dir] + ([self._snapshot_dir] if self.read_only and self._snapshot_dir else [])
        recovered = recovery.recover(self._bridge, self._journal, places, self._archive.before_replay,
                                     trust_unrecorded=not self.read_only)
        missing = self._archive.recovered()
        if missing and not self.read_only:
            # The facts table is derived from the journal: a replay of the whole journal writes
            # the rows of every archive entry again (checked against its digest).
            log.warning("the facts table lacks %d archived episodes (%s, ...): replaying the journal to "
                        "write them again", len(missing), missing[0])
            recovered = recovery.recover(self._bridge, self._journal, (), self._archive.before_replay)
            missing = self._archive.recovered()
        if missing:
            log.error("the facts table lacks %d archived episodes (%s, ...): reads of them fail until a "
                      "writer opens the store", len(missing), missing[0])
        self._writer.seq = recovered.seq
        self._writer.clock.resume(recovered.last_time)
        self._writer.changes_since_snapshot = recovered.replayed
        self.replayed_at_start = recovered.entries
        if recovered.snapshot or recovered.entries:
            log.info("started from %s, then replayed %d journal entries", f"the snapshot at entry {recovered.snapshot}"
                     if recovered.snapshot else "an empty store", recovered.entries)
        if recovered.replayed >= self.snapshot_every and not self.read_only:
            self._save_snapshot()

    def _save_snapshot(self) -> None:
        """Writes the snapshot where this store keeps it (caller holds the commit lock, or is still
        opening), with the leaf hash of the entry at its position."""
        assert self._snapshot_dir is not None and self._journal is not None
        seq = self._writer.seq
        leaf = self._follower.applied_leaf() if self._follower is not None else None
        snapshots.save(self._bridge, self._snapshot_dir, seq, leaf or recovery.leaf_at(self._journal, seq))
        self._writer.changes_since_snapshot = 0

    def _snapshot_followed(self) -> None:
        """After a follower's batch: its own snapshot, once `snapshot_every` changes were followed."""
        if self._snapshot_dir is not None and self._writer.changes_since_snapshot >= self.snapshot_every:
            self._save_snapshot_locked()

    def _save_snapshot_locked(self) -> None:
        """`_save_snapshot` under the commit lock.  A read-only store's snapshot is a cache: one
        that cannot be written is logged, and following goes on without it."""
        try:
            with self._commit_lock:
                self._save_snapshot()
        except (OSError, sqlite3.Error, QueryError) as exc:
            if not self.read_only:
                raise
            log.warning("cannot write the snapshot cache in %s: %s", self._snapshot_dir, exc)

    # -- helpers --------------------------------------------------------------

    def _check_writable(self) -> None:
        if self.read_only:
            raise QueryError("permission_error", "the knowledge base is open read-only")

    def _check_open(self) -> None:
        if self._closed:
            raise QueryError("permission_error", "the knowledge base is closed")

    @staticmethod
    def _reply(reply: Any) -> Any:
        if isinstance(reply, dict) and "error" in reply:
            raise QueryError(reply["error"]["type"], reply["error"]["message"])
        return reply

    def _release(self) -> None:
        global _open_instance
        self._closed = True
        if self._journal is not None:
            self._journal.close()
        if self._lock is not None:
            self._lock.release()
        self._bridge.request(protocol.clear())
        with _open_lock:
            if _open_instance is self:
                _open_instance = None


def _answer(reply: dict[str, Any] | bytes) -> dict[str, Any] | bytes | QueryError:
    """A reply of `ask_each`: the answer, or its error as a `QueryError`."""
    try:
        return KnowledgeBase._reply(reply)
    except QueryError as error:
        return error
