"""The ask thread: every ask waiting crosses the bridge in one call.

Asks come from the event loop; one engine thread answers them.  Each hand-off between
the loop and that thread costs more than a simple ask itself (the two threads take turns at
the GIL, and each wake-up goes through the kernel), so the thread takes all the asks queued
while it was busy and answers them with one `KnowledgeBase.ask_each`, then settles their
futures with one call into the loop.  Under light load a batch is a single ask.

Cheaper still is no hand-off at all, when the service is not busy: an ask is first answered
inline, on the event loop's thread, under a short time limit (`inline_limit`), when no ask is
waiting for the ask thread, the loop has run what was ready since the last inline ask (a
`call_soon` callback has run), and no other thread's request holds the bridge.  One that runs
longer is stopped and handed to the ask thread with the rest of its time, so the loop is never
blocked for longer than about that limit (plus the 10 ms the time-limit watchdog may take to
notice).  Under concurrent requests the asks thus go to the ask thread, which batches them and
runs Prolog on the other core while the loop serves HTTP: at 32 connections that answers
nearly twice as many asks as answering each inline, while a single connection's asks are
answered inline, in about half the time (bench.http).
"""

from __future__ import annotations

import asyncio
import dataclasses
import queue
import threading
import time
from typing import TYPE_CHECKING, Any

from tracekb.kb import Ask, KnowledgeBase, QueryError

if TYPE_CHECKING:
    from prometheus_client import Gauge

Answer = dict[str, Any] | bytes  # bytes: JSON text (as_json)
Result = Answer | BaseException
_Item = tuple[Ask, asyncio.AbstractEventLoop, "asyncio.Future[Answer]"]


class Asker:
    """Answers asks on a thread of its own, at most `max_batch` per crossing of the bridge;
    first inline for at most `inline_limit` seconds when the bridge is free (0: never).
    With `as_json`, answers are mostly their JSON text (`KnowledgeBase.ask_each`).
    `queue_depth`, when given, counts the asks handed to the thread until they are answered."""

    def __init__(self, kb: KnowledgeBase, max_batch: int = 64, inline_limit: float = 0.0,
                 as_json: bool = False, queue_depth: Gauge | None = None) -> None:
        self._kb = kb
        self._queue_depth = queue_depth
        self._as_json = as_json
        self._max_batch = max_batch
        self._inline_limit = inline_limit
        self._waiting = 0  # asks handed to the ask thread and not answered yet
        self._inline_turn = True  # the loop has run what was ready since the last inline ask
        self._queue: queue.SimpleQueue[_Item | None] = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._serve, name="tracekb-ask", daemon=True)
        self._thread.start()

    async def ask(self, ask: Ask) -> Answer:
        """The reply to `ask`; raises its `QueryError`."""
        loop = asyncio.get_running_loop()
        if self._inline_limit > 0 and self._waiting == 0 and self._inline_turn:
            self._inline_turn = False
            loop.call_soon(self._next_turn)
            answered, ask = self._inline(ask)
            if answered is not None:
                return answered
        future: asyncio.Future[Answer] = loop.create_future()
        self._waiting += 1
        if self._queue_depth is not None:
            self._queue_depth.inc()
        try:
            self._queue.put((ask, loop, future))
            return await future
        finally:
            self._waiting -= 1
            if self._queue_depth is not None:
                self._queue_depth.dec()

    def _next_turn(self) -> None:
        self._inline_turn = True

    def _inline(self, ask: Ask) -> tuple[Answer | None, Ask]:
        """The reply to `ask` answered on this thread, or None and the ask for the ask thread:
        with the rest of its time when the short limit stopped it, as it was when the bridge
        was busy."""
        limit = self._kb.time_limit if ask.time_limit is None else ask.time_limit
        if limit <= self._inline_limit:
            return self._kb.try_ask(ask, as_json=self._as_json), ask
        start = time.monotonic()
        try:
            return self._kb.try_ask(ask, time_limit=self._inline_limit, as_json=self._as_json), ask
        except QueryError as error:
            left = limit - (time.monotonic() - start)
            if error.type != "time_limit_exceeded" or left <= 0:
                raise
            return None, dataclasses.replace(ask, time_limit=left)

    def close(self) -> None:
        """Answers the asks already queued, then stops the thread."""
        self._queue.put(None)
        self._thread.join()

    def _serve(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            batch = [item]
            while len(batch) < self._max_batch:
                try:
                    item = self._queue.get_nowait()
                except queue.Empty:
                    break
                if item is None:
                    self._answer(batch)
                    return
                batch.append(item)
            self._answer(batch)

    def _answer(self, batch: list[_Item]) -> None:
        try:
            results: list[Result] = list(self._kb.ask_each([ask for ask, _, _ in batch], as_json=self._as_json))
        except BaseException as exc:  # the whole batch failed (e.g. the store was closed)
            results = [exc] * len(batch)
        loop = batch[0][1]
        loop.call_soon_threadsafe(_settle, [(future, result) for (_, _, future), result in zip(batch, results)])


def _settle(outcomes: list[tuple[asyncio.Future[Answer], Result]]) -> None:
    for future, result in outcomes:
        if future.cancelled():
            continue
        if isinstance(result, BaseException):
            future.set_exception(result)
        else:
            future.set_result(result)
