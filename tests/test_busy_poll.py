"""Busy polling after replies (service/busy_poll.py): when a window opens and closes, on a
real event loop with a clock the test moves, and in a real `tracekb serve`."""

from __future__ import annotations

import asyncio
import os
import subprocess
import sys
import time
from typing import Any

import httpx
import psutil

from tests.server import TRACEKB, Server
from tracekb.service.busy_poll import CHECK_EVERY, BusyPolling, cores_wanted

WINDOW = 100e-6


class Clock:
    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


class Machine:
    """What `cores_wanted` would say, as the test sets it; and how often it was asked."""

    def __init__(self) -> None:
        self.busy = False
        self.asked = 0

    def __call__(self) -> bool:
        self.asked += 1
        return self.busy


class Replying:
    """An ASGI app that replies at once, or when `release` is set."""

    def __init__(self) -> None:
        self.release: asyncio.Event | None = None
        self.polling_inside: list[bool] = []
        self.poller: BusyPolling | None = None

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        assert self.poller is not None
        self.polling_inside.append(self.poller.polling)
        if self.release is not None:
            await self.release.wait()


def polling_app(window: float = WINDOW, misses: int = 4,
                machine: Machine | None = None) -> tuple[BusyPolling, Replying, Clock]:
    clock = Clock()
    inner = Replying()
    poller = inner.poller = BusyPolling(inner, window, misses=misses, clock=clock,
                                        contended=machine if machine is not None else Machine())
    return poller, inner, clock


async def request(poller: BusyPolling) -> None:
    await poller({"type": "http"}, None, None)


async def turns(n: int = 5) -> None:
    for _ in range(n):
        await asyncio.sleep(0)


def test_a_reply_opens_a_window_that_the_loop_polls_until_it_ends() -> None:
    async def main() -> None:
        poller, _, clock = polling_app()
        assert not poller.polling
        await request(poller)
        assert poller.polling
        await turns()
        assert poller.polling  # the clock has not moved: still inside the window
        clock.now += WINDOW / 2
        await turns()
        assert poller.polling
        clock.now += WINDOW
        await turns()
        assert not poller.polling

    asyncio.run(main())


def test_a_request_closes_the_window_while_it_waits() -> None:
    async def main() -> None:
        poller, inner, clock = polling_app()
        await request(poller)
        inner.release = asyncio.Event()
        waiting = asyncio.ensure_future(request(poller))
        await turns()
        assert inner.polling_inside == [False, False]  # the loop does not turn for a request in flight
        assert not poller.polling
        inner.release.set()
        await waiting
        assert poller.polling  # its reply opens the next window

    asyncio.run(main())


def test_no_window_opens_while_another_request_is_in_flight() -> None:
    async def main() -> None:
        poller, inner, _ = polling_app()
        held = inner.release = asyncio.Event()
        slow = asyncio.ensure_future(request(poller))
        await turns()
        inner.release = None
        await request(poller)  # answered while the slow one waits
        assert not poller.polling
        held.set()
        await slow
        assert poller.polling  # the last reply: nothing in flight

    asyncio.run(main())


def test_windows_stop_after_misses_until_a_request_comes_within_one() -> None:
    async def main() -> None:
        poller, _, clock = polling_app(misses=3)
        for _ in range(3):  # a slow client: each window ends before its next request
            await request(poller)
            assert poller.polling
            clock.now += 5 * WINDOW
            await turns()
            assert not poller.polling
        await request(poller)
        assert not poller.polling  # three missed in a row: no window
        clock.now += 5 * WINDOW
        await request(poller)
        assert not poller.polling  # still slow
        clock.now += WINDOW / 2  # within a window of the last reply: a window would have caught it
        await request(poller)
        assert poller.polling

    asyncio.run(main())


def test_a_caught_request_resets_the_misses() -> None:
    async def main() -> None:
        poller, _, clock = polling_app(misses=2)
        await request(poller)
        clock.now += 5 * WINDOW
        await turns()  # one miss
        await request(poller)
        await request(poller)  # caught inside the window that request opened
        clock.now += 5 * WINDOW
        await turns()  # one miss again, not two
        await request(poller)
        assert poller.polling

    asyncio.run(main())


def test_no_window_while_other_work_wants_the_cores() -> None:
    async def main() -> None:
        machine = Machine()
        poller, _, clock = polling_app(machine=machine)
        machine.busy = True
        await request(poller)
        assert not poller.polling
        machine.busy = False
        clock.now += CHECK_EVERY / 2
        await request(poller)
        assert not poller.polling  # the machine was read less than CHECK_EVERY ago: busy still
        assert machine.asked == 1
        clock.now += CHECK_EVERY
        await request(poller)
        assert poller.polling
        assert machine.asked == 2

    asyncio.run(main())


def test_cores_wanted_reads_the_machine() -> None:
    assert isinstance(cores_wanted(), bool)
    cores = len(os.sched_getaffinity(0))
    spinners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(cores + 2)]
    try:
        deadline = time.monotonic() + 60
        while not cores_wanted():  # once the spinners run, more threads are runnable than there are cores
            assert time.monotonic() < deadline, "cores_wanted() never saw the spinners"
            time.sleep(0.05)
    finally:
        for spinner in spinners:
            spinner.kill()
            spinner.wait()


def test_no_window_at_zero_nor_for_the_lifespan() -> None:
    async def main() -> None:
        poller, _, _ = polling_app(window=0.0)
        await request(poller)
        assert not poller.polling
        poller, _, _ = polling_app()
        await poller({"type": "lifespan"}, None, None)
        assert not poller.polling

    asyncio.run(main())


def test_a_served_connection_left_idle_costs_no_cpu() -> None:
    # A window that never closed would keep the loop turning: a core's worth of CPU.
    with Server("--memory", admin="admin-secret") as server:
        process = psutil.Process(server.process.pid)
        with httpx.Client(base_url=server.url, headers={"Authorization": "Bearer admin-secret"}) as client:
            for i in range(200):
                assert client.post("/ask", json={"query": "true"}).status_code == 200
        time.sleep(0.5)
        before = process.cpu_times()
        wall = time.monotonic()
        time.sleep(2.0)
        after = process.cpu_times()
        used = (after.user + after.system) - (before.user + before.system)
        assert used < 0.25 * (time.monotonic() - wall), used


def test_a_window_out_of_bounds_is_refused_in_one_line() -> None:
    for value in ("-5", "10001"):
        done = subprocess.run([str(TRACEKB), "serve", "--memory", "--busy-poll-us", value], capture_output=True,
                              text=True, timeout=120)
        assert done.returncode == 2
        assert done.stderr.strip() == "tracekb: serve: --busy-poll-us must be from 0 to 10000 (10 ms)"
