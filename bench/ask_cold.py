"""A lone ask, cold, in process: the service's app, a floor app and the engine's ask alone, in turns.

`python -m bench.ask_cold [--asks N] [--gap-us G] [--spin]` loads `bench.http`'s 10,000 facts
`triple(s{i}, p, o{i})` with the bundled ontology and rules, builds the service's ASGI app
(`create_app`) and a floor app (Starlette, the constant reply of `bench.http`'s floor), and
times, on uvloop without a network, N random ground asks `POST /ask {"query": "triple(sI, p,
oI)"}` through each app and N through `KnowledgeBase.try_ask` alone, the three in a shuffled
order each time, after sleeping G µs (default 200, 0 for a hot loop). Asleep, the thread's
caches go to the machine's other work, as between the requests of one HTTP connection: the
hot in-process ask of `bench.http` is 13 µs, the same ask cold takes several times that. With
`--spin` the thread busy-waits the G µs instead of sleeping, as `tracekb serve` polls between
a client's requests (`service.busy_poll`): the figures are then those of a hot loop. It
prints the p50 and p25 of each, and the app's time above the floor app and above the ask.
To compare two worktrees, run it with each one's `.venv/bin/python` in turns.
"""

from __future__ import annotations

import argparse
import asyncio
import gc
import random
import sys
import time
from collections.abc import Callable
from typing import Any

FACTS = 10_000


def build() -> tuple[Any, Any, Any]:
    """The knowledge base, the service's app and the floor app."""
    from starlette.applications import Starlette
    from starlette.responses import JSONResponse
    from starlette.routing import Route

    from tracekb.kb import KnowledgeBase
    from tracekb.service.app import create_app
    from tracekb.service.auth import TokenStore
    from tracekb.service.server import BUNDLED_ONTOLOGIES, BUNDLED_RULES

    kb = KnowledgeBase(ontologies=BUNDLED_ONTOLOGIES, rules=BUNDLED_RULES)
    for start in range(0, FACTS, 1000):
        kb.tell("[" + ",".join(f"triple(s{i}, p, o{i})" for i in range(start, start + 1000)) + "]")
    tokens = TokenStore(None)
    tokens.add_secret("bench", "admin", "bench-token", persist=False)

    async def floor_ask(request: Any) -> JSONResponse:
        await request.body()
        return JSONResponse({"truth": "true", "solutions": [{}]})

    floor = Starlette(routes=[Route("/ask", floor_ask, methods=["POST"])])
    return kb, create_app(kb, tokens), floor


async def through(app: Any, i: int) -> float:
    """Seconds `app` takes to answer the ground ask of fact i (its reply must be 200)."""
    body = b'{"query": "triple(s%d, p, o%d)"}' % (i, i)
    scope = {"type": "http", "asgi": {"version": "3.0", "spec_version": "2.4"}, "http_version": "1.1",
             "method": "POST", "scheme": "http", "path": "/ask", "raw_path": b"/ask", "query_string": b"",
             "root_path": "", "client": ("127.0.0.1", 40000), "server": ("127.0.0.1", 8080), "state": {},
             "headers": [(b"host", b"127.0.0.1:8080"), (b"authorization", b"Bearer bench-token"),
                         (b"content-type", b"application/json"), (b"content-length", b"%d" % len(body))]}
    sent: list[dict[str, Any]] = []

    async def receive() -> dict[str, Any]:
        return {"type": "http.request", "body": body, "more_body": False}

    async def send(message: dict[str, Any]) -> None:
        sent.append(message)

    start = time.perf_counter()
    await app(scope, receive, send)
    seconds = time.perf_counter() - start
    if sent[0]["status"] != 200:
        raise RuntimeError(f"the ask was refused: {sent}")
    return seconds


def spin(seconds: float) -> None:
    """Keeps the thread on its core for `seconds`."""
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


async def run(kb: Any, app: Any, floor: Any, asks: int, gap: float,
              wait: Callable[[float], None]) -> dict[str, list[float]]:
    from tracekb.kb import Ask

    gc.collect()
    gc.freeze()  # as `tracekb serve` does after its start
    rng = random.Random(21)

    def alone(i: int) -> float:
        start = time.perf_counter()
        kb.try_ask(Ask(f"triple(s{i}, p, o{i})"), as_json=True)
        return time.perf_counter() - start

    times: dict[str, list[float]] = {"app": [], "floor": [], "try_ask": []}
    names = list(times)
    for _ in range(asks):
        rng.shuffle(names)
        for name in names:
            await asyncio.sleep(0)  # the loop's turn: the next ask may be answered inline again
            if gap:
                wait(gap)
            i = rng.randrange(FACTS)
            times[name].append(alone(i) if name == "try_ask" else await through(app if name == "app" else floor, i))
    return times


def main() -> None:
    import uvloop

    parser = argparse.ArgumentParser(prog="python -m bench.ask_cold", description=__doc__.splitlines()[0])
    parser.add_argument("--asks", type=int, default=2000)
    parser.add_argument("--gap-us", type=float, default=200.0)
    parser.add_argument("--spin", action="store_true", help="busy-wait the gap instead of sleeping")
    args = parser.parse_args()
    sys.setswitchinterval(1e-4)  # as `tracekb serve`
    kb, app, floor = build()
    try:
        times = uvloop.run(run(kb, app, floor, args.asks, args.gap_us / 1e6, spin if args.spin else time.sleep))
    finally:
        kb.close()
    p50 = {}
    for name, values in times.items():
        values.sort()
        p50[name] = values[len(values) // 2] * 1e6
        print(f"{name:8} p50 {p50[name]:6.1f} us  p25 {values[len(values) // 4] * 1e6:6.1f} us")
    print(f"app above the floor app {p50['app'] - p50['floor']:.1f} us, above the ask alone "
          f"{p50['app'] - p50['try_ask']:.1f} us ({args.asks} asks each, {args.gap_us:g} us "
          f"{'spinning' if args.spin else 'asleep'} before each)")


if __name__ == "__main__":
    main()
