"""Failed authentications on the audit trail, detected at once and reported in bounded space.

Part 11 (§11.300(d)) wants attempts at unauthorized use detected and reported; a journal entry
per 401 would let anyone grow the permanent trail without bound.  So failures are taken in
windows of `window` seconds (60 by default), each opened by the first failure after the last
one closed, and in each window:

- the first failure from a source address is journaled at once, before its 401 is sent:
  `auth_failure`, detail `POST /ask from 10.0.0.7`, or, when a known token was refused
  (issue 18), `POST /ask from 10.0.0.7: token_revoked 'robot-1'`;
- further failures from that address are only counted, and so are all failures from addresses
  beyond the first `max_sources` (16) of the window;
- after the window, one `auth_failure_summary` entry gives its counts, when they say more than
  its `auth_failure` entries did.  Its detail is the JSON object
  `{"from", "until", "failures", "sources": {address: failures}, "other_sources": failures}`:
  `sources` are the addresses with an entry of their own (that failure counted too),
  `other_sources` the failures from the addresses beyond them.

Anonymous requests thus add at most `max_sources + 1` entries per window.  The summary is
written by the first failure after its window (before that failure's own entry), by
`flush_due`, which the service calls when a window ends, and by `close` at shutdown (then
`until` is the time of the shutdown), so a clean stop loses no count.
"""

from __future__ import annotations

import asyncio
import json
import logging
import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field

from tracekb.kb.trail.journal import rfc3339

log = logging.getLogger("tracekb.service")

Journal = Callable[[str, str], Awaitable[object]]
"""Journals an anonymous event: (op, detail)."""


@dataclass
class _Window:
    start: float
    end: float
    sources: dict[str, int] = field(default_factory=dict)
    other_sources: int = 0

    def summary(self, until: float) -> str | None:
        """The detail of the window's summary entry; None when its entries said it all."""
        if self.other_sources == 0 and all(n == 1 for n in self.sources.values()):
            return None
        return json.dumps({"from": rfc3339(self.start), "until": rfc3339(min(until, self.end)),
                           "failures": sum(self.sources.values()) + self.other_sources,
                           "sources": self.sources, "other_sources": self.other_sources},
                          sort_keys=True, separators=(",", ":"))


class AuthFailures:
    """Counts failed authentications and journals them as the module docstring says.

    Runs on one event loop; `clock` (Unix seconds) is injectable so that tests drive time.
    `on_failure` is called once per failure (the Prometheus counter)."""

    def __init__(self, journal: Journal, *, window: float = 60.0, max_sources: int = 16,
                 clock: Callable[[], float] = time.time, on_failure: Callable[[], None] = lambda: None,
                 op: str = "auth_failure") -> None:
        if not window > 0 or max_sources < 1:
            raise ValueError("window must be positive and max_sources at least 1")
        self._journal = journal
        self.window = window
        self.max_sources = max_sources
        self._clock = clock
        self._on_failure = on_failure
        self.op = op  # the entries' op, and `<op>_summary` (service.signing uses `signature_failure`)
        self._current: _Window | None = None
        # FIFO, so that entries reach the journal in the order the failures came.
        self._writing = asyncio.Lock()

    async def failed(self, source: str, what: str, refused: str | None = None) -> None:
        """Takes note of one failure from `source` (an address) doing `what` (method and path);
        `refused` says which known token was refused and why (`token_expired 'robot-1'`)."""
        self._on_failure()
        now = self._clock()
        writes = self._close_due(now)
        window = self._current
        if window is None:
            window = self._current = _Window(now, now + self.window)
        if source in window.sources:
            window.sources[source] += 1
        elif len(window.sources) < self.max_sources:
            window.sources[source] = 1
            detail = f"{what[:200]} from {source}"
            writes.append((self.op, f"{detail}: {refused}" if refused else detail))
        else:
            window.other_sources += 1
        await self._write(writes)

    async def flush_due(self) -> None:
        """Journals the summary of a window that has ended."""
        await self._write(self._close_due(self._clock()))

    async def close(self) -> None:
        """Journals the summary of the open window too (at shutdown)."""
        now = self._clock()
        window, self._current = self._current, None
        summary = window.summary(now) if window is not None else None
        await self._write([(f"{self.op}_summary", summary)] if summary else [])

    def seconds_left(self) -> float | None:
        """Until the open window ends; None when there is none."""
        return None if self._current is None else max(0.0, self._current.end - self._clock())

    def _close_due(self, now: float) -> list[tuple[str, str]]:
        window = self._current
        if window is None or now < window.end:
            return []
        self._current = None
        summary = window.summary(now)
        return [(f"{self.op}_summary", summary)] if summary else []

    async def _write(self, writes: list[tuple[str, str]]) -> None:
        if not writes:
            return
        async with self._writing:
            for op, detail in writes:
                try:
                    await self._journal(op, detail)
                except Exception:
                    # The journal is failing (e.g. a full disk): the log keeps what it could not.
                    log.error("cannot journal %s %s", op, detail)
                    raise
