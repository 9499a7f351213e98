"""When to repeat a request, and how long to wait first."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

from .errors import TIMEOUT, KBError

_RETRY_STATUS = frozenset({429, 502, 503, 504})


@dataclass(frozen=True)
class RetryPolicy:
    """`retries` extra attempts with exponential backoff (`backoff * 2**n`, at most `max_backoff`).

    Every call is repeated when the request provably never left the client (`sent=False`:
    the connection could not be opened in time). Idempotent calls (ask, health) are also
    repeated after a broken connection and after 429/502/503/504, but not after a read
    timeout: a query that outlasted the client's timeout would only do so again.
    """

    retries: int = 2
    backoff: float = 0.1
    max_backoff: float = 2.0

    def should_retry(self, attempt: int, error: KBError, *, idempotent: bool, sent: bool) -> bool:
        """Whether attempt number `attempt` (0-based) that failed with `error` is repeated."""
        if attempt >= self.retries:
            return False
        if error.status is None:
            return not sent or (idempotent and error.type != TIMEOUT)
        return idempotent and error.status in _RETRY_STATUS

    def delay(self, attempt: int) -> float:
        """Seconds to wait before repeating attempt number `attempt`."""
        return min(self.max_backoff, self.backoff * (2**attempt))


class OfflineBackoff:
    """After a failed delivery, how long `record` queues without touching the network.

    The first failure waits `first` seconds, each further one twice as long, at most
    `maximum`; a successful delivery resets it. This bounds how often a robot whose KB is
    down pays a connection attempt (or, for a KB that accepts but does not answer, a timeout).
    """

    def __init__(self, first: float = 1.0, maximum: float = 30.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.first = first
        self.maximum = maximum
        self._clock = clock
        self._delay = first
        self._until = 0.0

    def waiting(self) -> bool:
        return self._clock() < self._until

    def failed(self) -> None:
        self._until = self._clock() + self._delay
        self._delay = min(self.maximum, self._delay * 2)

    def succeeded(self) -> None:
        self._until = 0.0
        self._delay = self.first
