"""The write path: tells, file loads and fact-less events, group-committed to the journal.

A TELL is parsed, checked and applied inside Prolog; its concrete changes are then
committed to the journal, and only after that commit does `Writer.write` return.
Concurrent writers are combined: whichever writer holds the commit lock applies every
pending TELL and commits them with one fsync (group commit), while the others wait for
their result.  Queries never see a change whose journal commit is still in flight,
because the engine stays locked until the commit is done; a commit that fails reverts
the batch in Prolog.  A commit whose outcome is unknown (the connection to PostgreSQL broke
during it) is settled before the next one: what the store holds is applied again.
"""

from __future__ import annotations

import logging
import sqlite3
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tracekb.kb import prolog_text
from tracekb.kb.errors import QueryError
from tracekb.kb.trail import archive_table
from tracekb.kb.trail.journal import Entry, rfc3339

from . import protocol
from .clock import TxClock

if TYPE_CHECKING:
    from .knowledge_base import KnowledgeBase

log = logging.getLogger("tracekb.kb")


@dataclass
class Write:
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
    # The intervals the tell gave an end (its reply's `ended_intervals`): one may end an episode.
    ended_intervals: list[str] = field(default_factory=list, repr=False)


class Writer:
    """Numbers, stamps and commits every journal entry of `kb`; `seq` is the newest one's number.

    The bridge, the commit lock, the journal and the checkpoints are `kb`'s, read at each
    commit (as `AuditTrail` reads them), because `kb` opens and closes them.  `kb` checks
    that it is open and writable, and the query text, before it calls.
    """

    def __init__(self, kb: KnowledgeBase) -> None:
        self._kb = kb
        self.clock = TxClock()
        self.seq = 0
        self.changes_since_snapshot = 0
        # (since, reason) of the first of the failed commits since the last good one.
        self.commit_failure: tuple[float, str] | None = None
        self._pending_lock = threading.Lock()
        self._pending: list[Write] = []

    def write(self, job: Write) -> Write:
        """Applies and commits `job`, in a batch with the other writes waiting; returns it done,
        with its `result` and `entry`, or its `error`."""
        with self._pending_lock:
            self._pending.append(job)
        with self._kb._commit_lock:
            if not job.done:
                with self._pending_lock:
                    batch, self._pending = self._pending, []
                self._apply_batch(batch)
        return job

    def _apply_batch(self, batch: list[Write]) -> None:
        kb, bridge = self._kb, self._kb._bridge
        applied: list[Write] = []
        entries: list[Entry] = []
        changes = 0
        with bridge.exclusive():
            try:
                self._settle()
            except Exception as exc:
                for job in batch:
                    job.error = QueryError("system_error", f"journal commit failed: {exc}")
                    job.done = True
                return
            for job in batch:
                tx_time = self.clock.next_time()
                reply = bridge.request(protocol.tell(job.op, tx_time, kb.time_limit), job.query)
                if "error" in reply:
                    job.error = QueryError(reply["error"]["type"], reply["error"]["message"])
                    continue
                if kb.gmp and not (job.reason and job.reason.strip()) and reply["ends_belief"]:
                    bridge.request(protocol.undo(tx_time), reply["changes"])
                    job.error = QueryError("domain_error", "this tell ends a belief and needs a reason "
                                                           "(the service runs with --gmp)")
                    continue
                entries += self.clock.clock_entries(tx_time, self.seq + len(entries))
                seq = self.seq + len(entries) + 1
                job.entry = Entry(seq, tx_time, job.actor, job.op, job.reason, job.query, reply["changes"], job.role)
                job.result = {"ok": True, "tx": seq, "bindings": reply["bindings"]}
                job.ended_intervals = reply["ended_intervals"]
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

    def load(self, file: Path, digest: str, kind: str, terms: str, actor: str) -> tuple[int, int]:
        """Loads a file's terms (the `load` payload) as one journaled transaction; its number
        and change count."""
        bridge = self._kb._bridge
        with self._kb._commit_lock, bridge.exclusive():
            self._settle_or_fail()
            tx_time = self.clock.next_time()
            reply = bridge.request(protocol.load(tx_time, digest), terms)
            if "error" in reply:
                raise QueryError(reply["error"]["type"], reply["error"]["message"])
            entries = self.clock.clock_entries(tx_time, self.seq)
            entry = Entry(self.seq + len(entries) + 1, tx_time, actor, "load", f"{kind} sha256:{digest}", str(file),
                          reply["changes"], "local")
            self._commit_or_revert([*entries, entry], reply["count"])
        return entry.seq, reply["count"]

    def record(self, op: str, actor: str, role: str, detail: str, reason: str | None) -> dict[str, Any]:
        """Journals a fact-less event; `{"tx", "utc", "detail"}`."""
        with self._kb._commit_lock, self._kb._bridge.exclusive():
            self._settle_or_fail()
            tx_time = self.clock.next_time()
            entries = self.clock.clock_entries(tx_time, self.seq)
            entry = Entry(self.seq + len(entries) + 1, tx_time, actor, op, reason, detail, "[]", role)
            try:
                self._commit([*entries, entry], 0)
            except (sqlite3.Error, OSError) as exc:
                raise QueryError("system_error", f"journal commit failed: {exc}") from None
            return {"tx": entry.seq, "utc": rfc3339(tx_time), "detail": entry.query}

    def archive(self, episode: str, reason: str) -> int | None:
        """Archives `episode` (`tracekb.kb.engine.archive`): its rows into the facts table, then
        the journal entry `archive` naming their count and digest, then, once that is durable,
        out of Prolog.  Its number, or None when `episode` is no episode in memory.  A failure
        before the entry is durable changes nothing in memory (table rows without an entry are
        never read, and the next archive of the episode replaces them)."""
        kb, bridge = self._kb, self._kb._bridge
        journal = kb._journal
        assert journal is not None
        with kb._commit_lock, bridge.exclusive():
            self._settle_or_fail()
            reply = kb._reply(bridge.request(protocol.archive_rows(episode)))
            if not reply["found"]:
                return None
            rows = [archive_table.row(r) for r in reply["rows"]]
            tx_time = self.clock.next_time()
            entries = self.clock.clock_entries(tx_time, self.seq)
            entry = Entry(self.seq + len(entries) + 1, tx_time, "tracekb", archive_table.OP, reason,
                          archive_table.detail(episode, rows, reply["summary"]),
                          f"[archive({prolog_text.atom(episode)})]", "system")
            try:
                archive_table.write(journal.store, episode, entry.seq, tx_time, rows, reply["summary"])
                self._commit([*entries, entry], len(rows))
            except (sqlite3.Error, OSError) as exc:
                raise QueryError("system_error", f"archive of {episode} failed: {exc}") from None
            kb._reply(bridge.request(protocol.replay(), protocol.replay_payload([(tx_time, entry.changes)])))
            kb._archive.archived[episode] = archive_table.Archived(
                episode, entry.seq, tx_time, len(rows), archive_table.digest(rows), reply["summary"])
            kb._archive.forget(episode)
        return entry.seq

    def _settle(self) -> None:
        """Applies again the entries of a failed commit that the store committed all the same
        (`Journal.settle`), so memory, `seq` and the tree match the journal before the next
        commit.  Their callers were told the commit failed; the journal is what counts."""
        journal = self._kb._journal
        late = journal.settle() if journal is not None else []
        if not late:
            return
        reply = self._kb._bridge.request(protocol.replay(), protocol.replay_payload((t, c) for _, t, c in late))
        if "error" in reply:
            raise QueryError(reply["error"]["type"], reply["error"]["message"])
        self.seq = late[-1][0]
        self.clock.resume(max(self.clock.last_time, late[-1][1]))
        self.changes_since_snapshot += reply["replayed"]
        log.warning("journal: %d entries of a commit reported failed were committed after all; applied again",
                    len(late))

    def _settle_or_fail(self) -> None:
        """`_settle`, its failure a `system_error`."""
        try:
            self._settle()
        except (sqlite3.Error, OSError) as exc:
            raise QueryError("system_error", f"journal commit failed: {exc}") from None

    def _commit_or_revert(self, entries: list[Entry], changes: int) -> None:
        """Commits entries (holding `changes` changes), or reverts them in Prolog and re-raises."""
        try:
            self._commit(entries, changes)
        except Exception:
            for entry in reversed(entries):
                self._kb._bridge.request(protocol.undo(entry.time), entry.changes)
            raise

    def _commit(self, entries: list[Entry], changes: int) -> None:
        """Makes entries durable (when journaled) and advances the position.

        `changes` counts their fact changes, toward the next snapshot."""
        if not entries:
            return
        journal, checkpoints = self._kb._journal, self._kb._checkpoints
        failure = self.commit_failure
        if journal is not None:
            try:
                journal.append(entries)
            except Exception as exc:
                since = self.commit_failure[0] if self.commit_failure else time.time()
                self.commit_failure = (since, str(exc))
                raise
            self.commit_failure = None
        self.seq = entries[-1].seq
        self.changes_since_snapshot += changes
        if failure is not None and entries[-1].op != "journal_recovered":
            # The first commit after an outage (a full disk, a database restart): the trail shows it.
            since, reason = failure
            entry = Entry(self.seq + 1, self.clock.next_time(), "tracekb", "journal_recovered", None,
                          f"journal commits failed from {rfc3339(since)}: {reason}", "[]", "system")
            try:
                self._commit([entry], 0)
            except Exception as exc:  # the entries before are durable: they stay
                log.error("cannot journal the end of a journal outage: %s", exc)
        if checkpoints is not None and checkpoints.due(self.seq):
            try:
                self._kb._audit.write_checkpoint()
            except OSError as exc:
                # The entries are durable; the next checkpoint will cover them.
                log.error("cannot write a checkpoint: %s", exc)
