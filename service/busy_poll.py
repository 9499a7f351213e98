"""Busy polling: between a busy client's requests the event loop polls instead of sleeping.

A request that finds the loop's thread asleep in `epoll_wait` finds its caches, and often its
core, given to other work meanwhile: every part of a lone ask then costs 3-8 times its time in
a hot loop, in the service and in a bare Starlette endpoint alike (bench.ask_cold).  After a
reply the loop therefore keeps turning, a zero-timeout poll a turn, for a short window: a
client that asks again within it is served by a thread that never left the core.

The window costs CPU only while a client keeps asking, and little even then: it ends at the
next request, and none opens while another request is in flight (its thread would compete with
the polling loop for the GIL; and the loop is not idle), nor while more threads of the machine
are runnable than there are cores (polling would take from that work and from the client).
Once several windows in a row end with no request (a client slower than the window, such as
one in Python, or a burst that ended), no more are opened until a request comes within a
window's time of the previous reply, which a window would have caught.  An idle service never
polls.  docs/decisions/2026-12-24-busy-polling.md has the figures.
"""

from __future__ import annotations

import asyncio
import os
import time
from collections.abc import Callable

from starlette.types import ASGIApp, Receive, Scope, Send

# On loopback, wrk asks again 39 µs (p50) after a reply the loop polled behind, 44 µs (p90 88 µs)
# after one it slept behind; a Python client (httpx) after 360-500 µs (the decision record).
DEFAULT_WINDOW_US = 100
# A longer window would catch clients that think for milliseconds, and keep a core busy for them.
MAX_WINDOW_US = 10_000
# Polling on cores that other work of this machine wants takes its share from that work, from
# the client and from the service itself: with busy loops beside them on 2 cores, polling made
# a lone ask up to 1.7 times slower.  So a window opens only while no more threads are runnable
# than there are cores, as read at most every CHECK_EVERY seconds.
CHECK_EVERY = 0.01


def cores_wanted() -> bool:
    """Whether more threads of this machine are runnable than this process has cores
    (`/proc/loadavg`'s fourth field; True where it cannot be read)."""
    try:
        with open("/proc/loadavg", "rb") as loadavg:
            runnable = int(loadavg.read().split()[3].split(b"/")[0])
    except (OSError, ValueError, IndexError):
        return True
    return runnable > len(os.sched_getaffinity(0))


class BusyPolling:
    """An ASGI app: `app`, with the event loop polling for up to `window` seconds after each
    HTTP reply that leaves no request in flight, until the next request starts (0: never).
    After `misses` windows in a row that no request ended, none is opened until a request
    starts within `window` of the previous reply.  None opens while `contended()` says other
    work wants the cores (asked at most every `CHECK_EVERY` seconds)."""

    def __init__(self, app: ASGIApp, window: float, *, misses: int = 4,
                 clock: Callable[[], float] = time.perf_counter,
                 contended: Callable[[], bool] = cores_wanted) -> None:
        self.app = app
        self._window = window
        self._misses = misses
        self._clock = clock
        self._contended = contended
        self._wanted = False  # what `contended` said last, until `_checked_until`
        self._checked_until = float("-inf")
        self._until = 0.0  # when the open window ends; 0.0 when none is open
        self._scheduled = False  # a `_poll` turn is scheduled on the loop
        self._missed = 0  # windows in a row that ended without a request
        self._replied = float("-inf")  # when the last reply was sent
        self._in_flight = 0
        self._loop: asyncio.AbstractEventLoop | None = None

    @property
    def polling(self) -> bool:
        """Whether a window is open: the loop polls for the next request."""
        return self._until > 0.0

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or self._window <= 0:
            await self.app(scope, receive, send)
            return
        if self._until or self._clock() - self._replied < self._window:
            self._missed = 0  # caught, or would have been
        self._until = 0.0  # a request waiting for another thread must not keep the loop turning
        self._in_flight += 1
        try:
            await self.app(scope, receive, send)
        finally:
            self._in_flight -= 1
            self._reply_sent()

    def _reply_sent(self) -> None:
        self._replied = self._clock()
        if self._in_flight or self._missed >= self._misses:
            return
        if self._replied >= self._checked_until:
            self._wanted = self._contended()
            self._checked_until = self._replied + CHECK_EVERY
        if self._wanted:
            return
        self._until = self._replied + self._window
        if not self._scheduled:
            self._scheduled = True
            self._loop = asyncio.get_running_loop()
            self._loop.call_soon(self._poll)

    def _poll(self) -> None:
        if self._until and self._clock() < self._until:
            assert self._loop is not None
            self._loop.call_soon(self._poll)
            return
        if self._until:  # the window ended without a request
            self._missed += 1
            self._until = 0.0
        self._scheduled = False
