"""Transaction times: server UTC, strictly increasing, and the backwards clock steps seen."""

from __future__ import annotations

import time

from tracekb.kb.trail.journal import Entry, rfc3339

# A wall clock read this far behind the last transaction time is a backwards step
# (the strictly increasing transaction times run ahead of it by a few microseconds
# at most otherwise).
CLOCK_STEP = 0.001


class TxClock:
    """Hands out transaction times; not thread-safe (its caller holds the commit lock)."""

    def __init__(self) -> None:
        self.last_time = 0.0
        self._last_wall = 0.0
        self._step: tuple[float, float] | None = None

    def resume(self, last_time: float) -> None:
        """Continues after the journal's last transaction time (at recovery)."""
        self.last_time = self._last_wall = last_time

    def next_time(self) -> float:
        """Server UTC transaction time, strictly increasing, in whole microseconds.

        A wall clock found stepped back is noted for `clock_entries`."""
        wall = time.time()
        step = wall < self._last_wall - CLOCK_STEP
        if step:
            self._step = (wall, self._last_wall)
        self._last_wall = wall
        now = round(wall, 6)
        if now <= self.last_time:
            # After a step, leave a microsecond free for the clock_step entry.
            now = round(self.last_time + (2e-6 if step else 1e-6), 6)
        self.last_time = now
        return now

    def clock_entries(self, tx_time: float, seq: int) -> list[Entry]:
        """A `clock_step` entry (number `seq + 1`) for a backwards step of the wall clock seen
        since the last one, else none.

        It is journaled (and flagged by `verify`) just before the entry stamped
        `tx_time`, and takes the microsecond before it."""
        if self._step is None:
            return []
        wall, last = self._step
        self._step = None
        detail = (f"wall clock stepped back {last - wall:.6f} s, from {rfc3339(last)} to {rfc3339(wall)}; "
                  f"transaction times stay increasing")
        return [Entry(seq + 1, round(tx_time - 1e-6, 6), "tracekb", "clock_step", "backwards clock step", detail, "[]", "system")]
