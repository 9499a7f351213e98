"""The audit side of a knowledge base: signed checkpoints, entries, proofs, bundles, signatures.

The formats are `tracekb.kb.trail.audit`'s.  `AuditTrail` only reads the journal and signs
its tree heads; every fact change goes through the knowledge base's write path.
"""

from __future__ import annotations

import hashlib
import json
import logging
import sqlite3
import threading
from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

from tracekb.kb import prolog_text
from tracekb.kb.errors import QueryError
from tracekb.kb.trail import audit
from tracekb.kb.trail.checkpoints import Checkpoint, CheckpointError, Checkpoints, Signer
from tracekb.kb.trail.journal import FIELDS, Journal, canonical
from tracekb.kb.trail.merkle import leaf_hash

if TYPE_CHECKING:
    from .knowledge_base import KnowledgeBase

log = logging.getLogger("tracekb.kb")

MEANINGS = ("reviewed", "approved")


class AuditTrail:
    """The audit interface of `kb`, which holds one and delegates its audit methods to it.

    It keeps no state: the journal, the checkpoints and the commit lock are read from `kb` at
    each call, since `kb` opens, closes and (in tests and `bench.audit`) replaces them.
    `write_checkpoint` and the other checkpointing methods expect their caller to hold
    `kb`'s commit lock where they say so, so that a tree head is never signed mid-commit.
    """

    def __init__(self, kb: KnowledgeBase) -> None:
        self._kb = kb

    # -- checkpoints ----------------------------------------------------------

    def write_checkpoint(self, force: bool = False) -> Checkpoint | None:
        """Signs the tree head now (caller holds the commit lock); skipped when nothing is new."""
        checkpoints, journal = self._kb._checkpoints, self._kb._journal
        assert checkpoints is not None and journal is not None
        size, root, subtrees = journal.tree_head()
        if size == checkpoints.size and not force:
            return None
        return checkpoints.write(size, root, subtrees)

    def checkpoint_periodically(self, stopping: threading.Event) -> None:
        """Signs a checkpoint whenever one is due, until the event `stopping` is set (a thread's
        body).  After each checkpoint (this thread's, an episode end's, an explicit one) it
        extends the journal's index of IRIs, and once more when stopping, so that a start finds
        the index covering all but the entries since the last checkpoint."""
        checkpoints = self._kb._checkpoints
        assert checkpoints is not None
        indexed = checkpoints.size
        while not stopping.wait(min(checkpoints.interval, 1.0)):
            if checkpoints.due(self._kb.tx):
                with self._kb._commit_lock:
                    try:
                        self.write_checkpoint()
                    except OSError as exc:
                        log.error("cannot write a checkpoint: %s", exc)
            if checkpoints.size != indexed:
                indexed = checkpoints.size
                self._index_mentions()
        self._index_mentions()

    def _index_mentions(self) -> None:
        """Extends the journal's index of IRIs, outside the commit lock (a checkpoint's pace: the
        data directory changes only when a checkpoint is written anyway)."""
        journal = self._kb._journal
        if journal is None:
            return
        try:
            journal.index_mentions()
        except (OSError, sqlite3.Error) as exc:  # a cache: an export reads the entries it lacks
            log.error("cannot extend the index of IRIs: %s", exc)

    def checkpoint_at_episode_end(self, intervals: list[str]) -> None:
        """Checkpoints when one of `intervals`, just given an end by a tell, is a `soma:Episode`'s."""
        for interval in intervals:
            query = f"triple(E, dul:hasTimeInterval, {prolog_text.atom(interval)}), has_type(E, soma:'Episode')"
            try:
                if self._kb.ask(query, limit=1)["truth"] == "true":
                    with self._kb._commit_lock:
                        self.write_checkpoint()
                    return
            except (QueryError, OSError) as exc:
                log.error("cannot checkpoint at an episode end: %s", exc)
                return

    def check_final_checkpoint(self) -> None:
        """Journals an `integrity_alert` when the journal no longer ends at the checkpoint
        its last writer signed when it closed: entries were added or removed while no
        writer ran.  `verify` shows the alert; a removal also fails verification."""
        checkpoints, seq = self._kb._checkpoints, self._kb.tx
        assert checkpoints is not None
        final = checkpoints.size
        if final == 0 or checkpoints.left_open() or seq == final:
            return
        if seq > final:
            detail = f"{seq - final} entries after the final checkpoint at {final} were found at start"
        else:
            detail = f"the journal ends at {seq}, below the final checkpoint at {final}"
        log.error("journal integrity: %s", detail)
        self._kb.record("integrity_alert", "tracekb", detail, role="system")

    def checkpoint(self) -> dict[str, Any]:
        """A signed checkpoint covering the whole journal now: `{"size", "root" (hex), "note"}`.

        A new one is signed and saved unless the newest already covers every entry (e.g. the
        one signed when an episode ended)."""
        self._kb._check_open()
        checkpoints = self._checkpoints()
        with self._kb._commit_lock:
            checkpoint = self.write_checkpoint()
            if checkpoint is None:
                checkpoint = checkpoints.newest or self.write_checkpoint(force=True)
        assert checkpoint is not None
        return checkpoint.as_dict()

    def signer(self) -> Signer:
        """The data directory's Ed25519 key, which signs checkpoints and export statements
        (read-only, it is read from `audit.key`; `permission_error` when it cannot be)."""
        self._journal()
        if self._kb._checkpoints is not None:
            return self._kb._checkpoints.signer
        assert self._kb.data_dir is not None
        try:
            return Signer.load(self._kb.data_dir)
        except CheckpointError as exc:
            raise QueryError("permission_error", f"exports cannot be signed: {exc}") from None

    # -- entries and proofs ---------------------------------------------------

    def entry(self, seq: int) -> dict[str, Any]:
        """Journal entry `seq` as a dict of its canonical fields (`tracekb.kb.trail.journal.FIELDS`)."""
        row = self._journal().row(seq) if isinstance(seq, int) and not isinstance(seq, bool) else None
        if row is None:
            raise QueryError("existence_error", f"no journal entry {seq!r}")
        return dict(zip(FIELDS, row))

    def audit_bundle(self, seqs: Iterable[int]) -> dict[str, Any]:
        """The audit bundle of entries `seqs`; an open store signs a fresh checkpoint for it, a
        read-only one uses the newest saved checkpoint (`tracekb.kb.trail.audit.bundle`)."""
        data_dir = self._kb.data_dir
        if self._kb.read_only or data_dir is None:
            if data_dir is None:
                raise QueryError("existence_error", "an in-memory store keeps no audit trail")
            return audit.bundle(data_dir, seqs, self._journal())
        wanted = audit.entry_numbers(seqs)
        checkpoint = self.checkpoint()
        return audit.bundle_of(self._journal(), checkpoint["note"], checkpoint["size"],
                               audit.public_key_of(data_dir), wanted)

    def entries_mentioning(self, iris: Iterable[str], intervals: Iterable[str] | None = None) -> list[int]:
        """Seqs of the entries whose query or changes name one of `iris` (full IRIs, as quoted atoms),
        or the time interval (`dul:hasTimeInterval`) of one of them.  A caller that has read
        those intervals already passes them as `intervals`; otherwise they are looked up."""
        wanted = set(iris)
        found = self._intervals_of(wanted) if intervals is None else set(intervals)
        return self._journal().mentioning(wanted | found)

    def integrity(self) -> dict[str, Any]:
        """`tracekb.kb.trail.audit.verify_store` of the data directory: `{"ok", "size", "root", "checkpoints", "problems",
        "failed" (the failing entries as [first, last] ranges), ...}`."""
        self._kb._check_open()
        if self._kb.data_dir is None:
            return {"ok": False, "size": self._kb.tx, "root": None, "checkpoints": 0, "signatures": 0,
                    "problems": ["in memory: there is no journal to verify"], "failed": []}
        return audit.verify_store(self._kb.data_dir, store=self._kb.store).as_dict()

    # -- review signatures ----------------------------------------------------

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
        journal = self._journal()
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
                             "name": actor, "role": role, "seqs": covered, **(signer or {})},
                            sort_keys=True, separators=(",", ":"), ensure_ascii=False)
        problem = audit.check_signature(self._kb.tx + 1, detail, lambda q: leaf_hash(canonical(journal.row(q))),
                                        lambda q: journal.row(q)[7:9])
        if problem is not None:
            raise QueryError("domain_error", f"cannot sign: {problem}")
        recorded = self._kb._record("signature", actor, role, detail, meaning)
        return {"tx": recorded["tx"], "utc": recorded["utc"], "digest": digest.hexdigest(), "meaning": meaning,
                "name": actor, "role": role, "episode": episode, "seqs": covered, **(signer or {})}

    def signatures(self, episode: str) -> list[dict[str, Any]]:
        """The review signatures of `episode`, oldest first, each with `valid` (its digest still matches)."""
        return [s for s in audit.signatures(self._journal()) if s["episode"] == episode]

    # -- helpers --------------------------------------------------------------

    def _journal(self) -> Journal:
        self._kb._check_open()
        if self._kb._journal is None:
            raise QueryError("existence_error", "no audit trail: the knowledge base has no data directory")
        return self._kb._journal

    def _checkpoints(self) -> Checkpoints:
        self._journal()
        if self._kb._checkpoints is None:
            raise QueryError("permission_error", "the knowledge base is open read-only: no checkpoints are written")
        return self._kb._checkpoints

    def _intervals_of(self, iris: set[str]) -> set[str]:
        """The `dul:hasTimeInterval` individuals of `iris` (their begin and end are told about them)."""
        found: set[str] = set()
        names = sorted(iris)
        for start in range(0, len(names), 1000):
            chunk = ",".join(prolog_text.atom(i) for i in names[start:start + 1000])
            reply = self._kb.ask(f"member(E, [{chunk}]), triple(E, dul:hasTimeInterval, I)", limit=1_000_000)
            found.update(s["I"]["@id"] for s in reply["solutions"] if "@id" in s.get("I", {}))
        return found
