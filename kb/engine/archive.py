"""Closed episodes out of memory: archiving them into the store's facts table, and reading them back.

An episode whose interval ended more than `archive_after` seconds ago is archived: its rows
(`kb_archive.pl` says which) are written to the facts table (`tracekb.kb.trail.archive_table`),
then the journal entry `archive` (with their count and digest) is committed, then Prolog drops
them (the journaled change `archive(Episode)`, which a replay applies the same way).  A
question about now sees the working set only.  Reads of an archived episode (NEEM reads,
exports, the report, asks as of a time that name its IRIs) load its rows back into Prolog
first, where only the views as of a time (and `latest`, now with them) see them, and only
during the read that named them, so the same evaluator answers them as it would have with
everything in memory, whatever else the cache holds.  At most `cache` episodes
stay loaded (least recently used first out).
"""

from __future__ import annotations

import logging
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING, Any, TypeVar

from tracekb.kb import prolog_text
from tracekb.kb.errors import QueryError
from tracekb.kb.trail import archive_table
from tracekb.kb.trail.archive_table import Archived
from tracekb.kb.trail.journal import rfc3339

from . import protocol

if TYPE_CHECKING:
    from .knowledge_base import KnowledgeBase

log = logging.getLogger("tracekb.kb")

T = TypeVar("T")

#: Archived episodes kept loaded for reads, by default.
CACHE = 8


class Archive:
    """The archived episodes of `kb` (`archived`, by IRI) and the cache of those loaded."""

    def __init__(self, kb: KnowledgeBase, after: float | None, cache: int = CACHE) -> None:
        if after is not None and (isinstance(after, bool) or not isinstance(after, (int, float)) or after < 0):
            raise QueryError("domain_error", f"archive_after must be a number of seconds >= 0 or None, not {after!r}")
        if isinstance(cache, bool) or not isinstance(cache, int) or cache < 1:
            raise QueryError("domain_error", f"archive_cache must be an integer >= 1, not {cache!r}")
        self._kb = kb
        self.after = None if after is None else float(after)
        self.cache = cache
        self.archived: dict[str, Archived] = {}
        self._loaded: OrderedDict[str, int] = OrderedDict()
        #: summaries computed now of the episodes with nodes in memory, with the count they hold at
        self._summaries: dict[str, tuple[int, dict[str, Any]]] = {}
        self._lock = threading.Lock()

    # -- archiving ------------------------------------------------------------

    def run(self, now: float | None = None) -> int:
        """Archives every episode whose end is `after` seconds before `now` (default the clock);
        the number archived.  None of them without `after`."""
        if self.after is None:
            return 0
        kb = self._kb
        if kb._journal is None:
            raise QueryError("domain_error", "archiving needs a data directory (the facts table is in its store)")
        moment = time.time() if now is None else float(now)
        due = kb.read(protocol.archive_due(moment - self.after))["episodes"]
        done = 0
        for episode in due:
            if kb._writer.archive(episode, f"ended {self.after:g} s or more before {rfc3339(moment)}"):
                done += 1
        if done:
            # The working set just shrank: a snapshot of it now, so a start after a crash replays
            # the entries since this archive, not the history since the last clean stop.
            kb.snapshot()
        self.changed()  # looks up the subjects told since, so that few wait for the next list
        return done

    def periodically(self, stopping: threading.Event) -> None:
        """The background timer: `run` every `interval` seconds until `stopping` is set."""
        assert self.after is not None
        while not stopping.wait(self.interval()):
            try:
                self.run()
            except Exception as exc:  # the next round tries again; a tell never waits for this
                log.error("archiving failed: %s", exc)

    def interval(self) -> float:
        """Seconds between two rounds of the timer: a tenth of the window, within [1, 60]."""
        return min(60.0, max(1.0, (self.after or 0.0) / 10))

    def recovered(self) -> list[str]:
        """After recovery: the archived episodes, those Prolog knows, with their row of
        `archives`; the IRIs of those the table lacks (a journal migrated or restored into
        PostgreSQL brings the journal's rows only: the table is rebuilt from them)."""
        kb = self._kb
        assert kb._journal is not None
        self._loaded.clear()
        self._summaries.clear()  # the counts they hold at are Prolog's, started again
        known = kb.read(protocol.archived_episodes())["episodes"]
        table = archive_table.archived(kb._journal.store)
        self.archived = {e: table[e] for e in known if e in table}
        return [e for e in known if e not in table]

    def before_replay(self, seq: int, episode: str) -> None:
        """Recovery is about to replay the archive entry `seq` of `episode`: the facts table gets
        its rows when it lacks them (it is derived from the journal; a read-only open writes nothing)."""
        kb = self._kb
        assert kb._journal is not None
        if kb.read_only:
            return
        have = archive_table.archived(kb._journal.store, episode).get(episode)
        if have is not None and have.seq == seq:
            return
        reply = kb.read(protocol.archive_rows(episode))
        entry = kb._journal.row(seq)
        if not reply.get("found") or entry is None:
            raise QueryError("system_error", f"journal entry {seq} archives {episode}, which the replay does not have")
        rows = [archive_table.row(r) for r in reply["rows"]]
        if archive_table.detail(episode, rows, reply["summary"]) != entry[7]:
            # An archive made before the rows came in the store's order had them subject by subject
            # (sorted; current then ended records of each, as told): the same rows, regrouped.
            rows = sorted(rows, key=lambda r: (r[0], r[8] is not None))
        if archive_table.detail(episode, rows, reply["summary"]) != entry[7]:
            raise QueryError("system_error", f"journal entry {seq}: the replay's rows of {episode} do not match "
                                             f"the digest it archived")
        archive_table.write(kb._journal.store, episode, seq, entry[1], rows, reply["summary"])
        log.warning("facts table: the %d rows of %s written again from journal entry %d", len(rows), episode, seq)

    # -- reading --------------------------------------------------------------

    def with_loaded(self, episodes: Iterable[str], read: Callable[[], T]) -> T:
        """`read()` with the archived ones of `episodes` loaded, on the bridge exclusively (so
        no other load evicts them meanwhile)."""
        needed = [e for e in dict.fromkeys(episodes) if e in self.archived]
        kb = self._kb
        if not needed:
            return read()
        with self._lock:
            payloads = {e: self._payload(e) for e in needed if e not in self._loaded}
            with kb._bridge.exclusive():
                for episode, (payload, count) in payloads.items():
                    kb._reply(kb._bridge.request(protocol.load_archived(episode), payload))
                    self._loaded[episode] = count
                for episode in needed:
                    self._loaded.move_to_end(episode)
                while len(self._loaded) > max(self.cache, len(needed)):
                    old, _ = self._loaded.popitem(last=False)
                    kb._bridge.request(protocol.unload_archived(old))
                # Only these are seen, for this read only: what else the cache holds changes no answer.
                kb._reply(kb._bridge.request(protocol.show_archived(needed)))
                try:
                    return read()
                finally:
                    kb._bridge.request(protocol.show_archived([]))

    def summaries(self) -> dict[str, dict[str, Any]]:
        """Each archived episode's entry in the list of episodes now: its row of `archives`, or, for
        one in `changed`, computed with its rows loaded, as its NEEM read would be, and kept until
        a change touches its nodes in memory again."""
        kb = self._kb
        changed = self.changed()
        out = {}
        for episode, info in sorted(self.archived.items()):
            if episode not in changed:
                out[episode] = dict(info.summary)
                continue
            kept = self._summaries.get(episode)
            if kept is None or kept[0] != changed[episode]:
                request = protocol.archived_summary(episode)
                reply = self.with_loaded([episode], lambda: kb._reply(kb._bridge.request(request)))
                if not reply["found"]:
                    continue
                kept = self._summaries[episode] = (reply["count"], reply["summary"])
            out[episode] = dict(kept[1])
        return out

    def changed(self) -> dict[str, int]:
        """The archived episodes of which a node has records in memory (told about after the
        archive, or one shared with an episode in memory when archived), each with the count of
        changes to those nodes: their entry in the list of episodes is computed from their rows
        and memory, not the one archived.  The subjects Prolog saw arrive since the last call are
        looked up in the facts table first (one indexed query per 500 of them: most are new
        nodes, of no archive)."""
        kb = self._kb
        if not self.archived or kb._journal is None:
            return {}
        with self._lock:
            arrived = kb.read(protocol.arrived_subjects())["subjects"]
            if arrived:
                by_seq = {a.seq: e for e, a in self.archived.items()}
                found = archive_table.archives_of(kb._journal.store, arrived)
                pairs = [(s, by_seq[seq]) for s, seq in found.items() if seq in by_seq]
                kb._reply(kb._bridge.request(protocol.note_returned(), protocol.returned_payload(pairs, arrived)))
            return {e: n for e, n in kb.read(protocol.returned_episodes())["episodes"] if e in self.archived}

    def forget(self, episode: str) -> None:
        """Prolog unloaded `episode` (it was archived again, or the store cleared)."""
        self._loaded.pop(episode, None)
        self._summaries.pop(episode, None)

    def named(self, query: str) -> list[str]:
        """The archived episodes of which `query` names a node (the subject of one of their
        facts: the episode, an action, a task, an interval, a parameter, a world state, a
        fluent).  Shared knowledge a query names (a class, a canister) leads to none."""
        if not self.archived or self._kb._journal is None:
            return []
        iris = self._iris(query)
        if not iris:
            return []
        found = archive_table.episodes_naming(self._kb._journal.store, iris)
        return sorted(e for e in found if e in self.archived)

    def _iris(self, query: str) -> list[str]:
        reply = self._kb._bridge.request(protocol.query_iris(), query)
        if "error" in reply:
            return []  # the ask itself reports the error
        return list(reply["iris"])

    def _payload(self, episode: str) -> tuple[str, int]:
        """The `load_archived` payload of an episode's rows, and their number."""
        assert self._kb._journal is not None
        rows = archive_table.rows(self._kb._journal.store, episode)
        info = self.archived[episode]
        if len(rows) != info.rows or archive_table.digest(rows) != info.digest:
            raise QueryError("system_error", f"the facts table's rows of {episode} do not match its archive entry "
                                             f"{info.seq} (run tracekb verify)")
        return "[" + ",".join(_record(r) for r in rows) + "]", len(rows)

    def statistics(self) -> dict[str, Any]:
        return {"archived_episodes": len(self.archived), "archived_loaded": len(self._loaded)}


def _record(row: tuple[Any, ...]) -> str:
    """A fact row as the `r/8` term `kb_store:load_archived/2` takes."""
    s, p, o, o_iri, kind, since, until, told, ended = row
    return (f"r({prolog_text.atom(s)},{prolog_text.atom(p)},{prolog_text.atom(o) if o_iri else o},{kind},"
            f"{prolog_text.number(since)},{prolog_text.number(until)},{int(told)},"
            f"{'none' if ended is None else int(ended)})")
