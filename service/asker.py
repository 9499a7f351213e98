"""The ask thread: every ask waiting crosses the bridge in one call.

Asks come from the event loop; one engine thread answers them.  Each hand-off between
the loop and that thread costs more than a simple ask itself (the two threads take turns at
the GIL, and each wake-up goes through the kernel), so the thread takes all the asks queued
while it was busy and answers them with one `KnowledgeBase.ask_each`, then settles their
futures with one call into the loop.  Under light load a batch is a single ask.
"""

from __future__ import annotations

import asyncio
import queue
import threading
from typing import Any

from tracekb.kb import Ask, KnowledgeBase

Result = dict[str, Any] | BaseException
_Item = tuple[Ask, asyncio.AbstractEventLoop, "asyncio.Future[dict[str, Any]]"]


class Asker:
    """Answers asks on a thread of its own, at most `max_batch` per crossing of the bridge."""

    def __init__(self, kb: KnowledgeBase, max_batch: int = 64) -> None:
        self._kb = kb
        self._max_batch = max_batch
        self._queue: queue.SimpleQueue[_Item | None] = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._serve, name="tracekb-ask", daemon=True)
        self._thread.start()

    async def ask(self, ask: Ask) -> dict[str, Any]:
        """The reply to `ask`; raises its `QueryError`."""
        loop = asyncio.get_running_loop()
        future: asyncio.Future[dict[str, Any]] = loop.create_future()
        self._queue.put((ask, loop, future))
        return await future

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
            results: list[Result] = list(self._kb.ask_each([ask for ask, _, _ in batch]))
        except BaseException as exc:  # the whole batch failed (e.g. the store was closed)
            results = [exc] * len(batch)
        loop = batch[0][1]
        loop.call_soon_threadsafe(_settle, [(future, result) for (_, _, future), result in zip(batch, results)])


def _settle(outcomes: list[tuple[asyncio.Future[dict[str, Any]], Result]]) -> None:
    for future, result in outcomes:
        if future.cancelled():
            continue
        if isinstance(result, BaseException):
            future.set_exception(result)
        else:
            future.set_result(result)
