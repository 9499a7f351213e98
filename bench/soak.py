"""Soak: mixed load on a real server for minutes, so that a leak or a slow growth shows.

`python -m bench.soak [--minutes M] [--window S] [--json]` starts `tracekb serve` on a
temporary data directory (the journal, checkpoints and snapshots all on) and drives it from
four client threads at once, for M minutes (default 10):

- asks of ground and open patterns over the facts told so far;
- tells of fresh facts, one per request;
- NEEM recording: episodes of three traced actions and a verification, through `KBClient`;
- exports of the newest episode (Turtle and PROV-JSON in turn), with their audit bundles.

For the last fifth of the time the writers stop and only asks and exports go on: the store
keeps every belief it was told (history is the audit trail), so memory grows with the writes
while they run, and what would be a leak is memory that still grows once they stop.

Every window (default 30 s) it prints the server's resident memory (its process tree, read
with psutil), the requests done, and p50/p99 of asks and tells within the window.  The last
lines compare the last windows with the first: memory growth per minute after warm-up, and
the p99 ratio.  The alternative beside it is the same server's own first windows, since a
soak asks whether it stays as it started.
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import statistics
import sys
import tempfile
import threading
import time
from contextlib import closing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import psutil

from bench.http import free_port, wait_ready
from tracekb.client import KBClient, soma
from tracekb.kb.trail.journal import connect_read_only

TRACEKB = Path(sys.executable).with_name("tracekb")


@dataclass
class Window:
    """What the load did within one window."""

    asks: list[float] = field(default_factory=list)
    tells: list[float] = field(default_factory=list)
    episodes: int = 0
    exports: int = 0
    errors: int = 0


class Load:
    """The four client threads and their figures, swapped out window by window."""

    def __init__(self, url: str, token: str, outbox: Path) -> None:
        self.url, self.token, self.outbox = url, token, outbox
        self.lock = threading.Lock()
        self.window = Window()
        self.stop = threading.Event()
        self.writers_stop = threading.Event()
        self.told = 0
        self.newest_episode: str | None = None

    def take(self) -> Window:
        with self.lock:
            done, self.window = self.window, Window()
        return done

    def _note(self, kind: str, seconds: float | None = None) -> None:
        with self.lock:
            if kind == "error":
                self.window.errors += 1
            elif kind in ("asks", "tells"):
                getattr(self.window, kind).append(seconds or 0.0)
            else:
                setattr(self.window, kind, getattr(self.window, kind) + 1)

    def _timed(self, client: httpx.Client, path: str, body: dict[str, Any], kind: str) -> None:
        start = time.perf_counter()
        try:
            reply = client.post(path, json=body)
            reply.raise_for_status()
        except httpx.HTTPError:
            self._note("error")
            return
        self._note(kind, time.perf_counter() - start)

    def asker(self) -> None:
        with self._http() as client:
            n = 0
            while not self.stop.is_set():
                n += 1
                subject = n % max(1, self.told) if self.told else 0
                query = f"triple(tracebot:soak_{subject}, P, O)" if n % 2 else "triple(S, tracebot:soakValue, 7)"
                self._timed(client, "/ask", {"query": query, "limit": 50}, "asks")

    def teller(self) -> None:
        with self._http() as client:
            while not self.writers_stop.is_set():
                i = self.told
                self._timed(client, "/tell", {"query": f"triple(tracebot:soak_{i}, tracebot:soakValue, {i % 13})"},
                            "tells")
                self.told += 1

    def recorder(self) -> None:
        with KBClient(self.url, self.token, outbox=self.outbox) as kb:
            n = 0
            while not self.writers_stop.is_set():
                n += 1
                try:
                    with kb.episode(f"soak-{n}") as ep:
                        for step in ("grasp", "pour", "place"):
                            with ep.traceable(task=soma.Grasping, participants=[f"canister_{n}"],
                                              parameters={"step": step, "force": 3.0}):
                                pass
                        ep.verify("canister_placed", n % 5 != 0, score=0.9, participants=[f"canister_{n}"])
                    self.newest_episode = ep.iri.local_name
                    self._note("episodes")
                except Exception:  # noqa: BLE001 - a soak counts failures instead of stopping
                    self._note("error")

    def exporter(self) -> None:
        with self._http() as client:
            formats = ("turtle", "prov-json")
            n = 0
            while not self.stop.is_set():
                episode = self.newest_episode
                if episode is None:
                    self.stop.wait(0.5)
                    continue
                n += 1
                try:
                    client.get(f"/neems/{episode}/export", params={"format": formats[n % 2]}).raise_for_status()
                    self._note("exports")
                except httpx.HTTPError:
                    self._note("error")
                self.stop.wait(1.0)

    def _http(self) -> httpx.Client:
        return httpx.Client(base_url=self.url, headers={"Authorization": f"Bearer {self.token}"}, timeout=60)


def resident_mb(process: psutil.Process) -> float:
    """Resident memory of the server and its children, in MB."""
    total = process.memory_info().rss
    for child in process.children(recursive=True):
        try:
            total += child.memory_info().rss
        except psutil.NoSuchProcess:
            pass
    return total / 1e6


def journal_entries(data: Path) -> int:
    """Entries in the server's journal so far, read through a read-only connection."""
    with closing(connect_read_only(data / "journal.sqlite")) as db:
        return db.execute("SELECT count(*) FROM tx").fetchone()[0]


def percentile(values: list[float], q: float) -> float | None:
    if len(values) < 2:
        return values[0] * 1000 if values else None
    return statistics.quantiles(values, n=100, method="inclusive")[round(q) - 1] * 1000


def run(minutes: float, window: float, quiet: bool) -> dict[str, Any]:
    token = secrets.token_urlsafe(16)
    with tempfile.TemporaryDirectory(prefix="tracekb-soak-") as tmp:
        port = free_port()
        server = psutil.Popen([str(TRACEKB), "serve", "--data", str(Path(tmp) / "data"), "--port", str(port)],
                              env={**os.environ, "TRACEKB_ADMIN_TOKEN": token},
                              stdout=open(os.devnull, "wb"), stderr=open(Path(tmp) / "serve.log", "wb"))
        url = f"http://127.0.0.1:{port}"
        try:
            wait_ready(url, server)
            load = Load(url, token, Path(tmp) / "outbox.sqlite")
            threads = [threading.Thread(target=work, daemon=True)
                       for work in (load.asker, load.teller, load.recorder, load.exporter)]
            for thread in threads:
                thread.start()
            rows = []
            started = time.monotonic()
            if not quiet:
                print(f"{'t (s)':>6} {'RSS MB':>8} {'asks':>6} {'ask p50':>8} {'ask p99':>8} {'tells':>6} "
                      f"{'tell p99':>8} {'episodes':>8} {'exports':>7} {'errors':>6}", flush=True)
            while time.monotonic() - started < minutes * 60:
                time.sleep(window)
                done = load.take()
                row = {"t": round(time.monotonic() - started), "rss_mb": round(resident_mb(server), 1),
                       "asks": len(done.asks), "ask_p50_ms": percentile(done.asks, 50),
                       "ask_p99_ms": percentile(done.asks, 99), "tells": len(done.tells),
                       "tell_p99_ms": percentile(done.tells, 99), "episodes": done.episodes,
                       "exports": done.exports, "errors": done.errors,
                       "journal_entries": journal_entries(Path(tmp) / "data"),
                       "writing": not load.writers_stop.is_set()}
                if time.monotonic() - started >= minutes * 60 * 0.8:
                    load.writers_stop.set()  # from the next window on
                rows.append(row)
                if not quiet:
                    print(f"{row['t']:>6} {row['rss_mb']:>8} {row['asks']:>6} {_ms(row['ask_p50_ms'])} "
                          f"{_ms(row['ask_p99_ms'])} {row['tells']:>6} {_ms(row['tell_p99_ms'])} "
                          f"{row['episodes']:>8} {row['exports']:>7} {row['errors']:>6}", flush=True)
            load.stop.set()
            for thread in threads:
                thread.join(timeout=60)
        finally:
            server.terminate()
            server.wait(timeout=60)
    return {"minutes": minutes, "window_s": window, "windows": rows, "summary": summarise(rows, window)}


def _ms(value: float | None) -> str:
    return f"{value:>8.1f}" if value is not None else f"{'-':>8}"


def summarise(rows: list[dict[str, Any]], window: float) -> dict[str, Any]:
    """Growth after warm-up (the first quarter of the windows, at least one): MB per minute from
    a least-squares line through the later windows' RSS, and the p99 of the last quarter over
    the first (after warm-up)."""
    reading = [r for r in rows if not r["writing"]]
    rows = [r for r in rows if r["writing"]]
    if len(rows) < 3:
        return {}
    warm = max(1, len(rows) // 4)
    later = rows[warm:]
    xs = [r["t"] / 60 for r in later]
    ys = [r["rss_mb"] for r in later]
    slope = statistics.linear_regression(xs, ys).slope if len(later) >= 2 else 0.0
    quarter = max(1, len(later) // 4)

    def p99(part: list[dict[str, Any]], key: str) -> float | None:
        values = [r[key] for r in part if r[key] is not None]
        return statistics.median(values) if values else None

    first, last = p99(later[:quarter], "ask_p99_ms"), p99(later[-quarter:], "ask_p99_ms")
    entries = later[-1]["journal_entries"] - rows[warm - 1]["journal_entries"]
    writes_per_min = entries / max(1e-9, (later[-1]["t"] - rows[warm - 1]["t"]) / 60)
    return {"rss_first_mb": later[0]["rss_mb"], "rss_last_mb": later[-1]["rss_mb"],
            "rss_growth_mb_per_min": round(slope, 2),
            "journal_entries_per_min": round(writes_per_min),
            "kb_per_write": round(slope * 1000 / writes_per_min, 2) if writes_per_min else None,
            "ask_p99_first_ms": first, "ask_p99_last_ms": last,
            "ask_p99_ratio": round(last / first, 2) if first and last else None,
            "rss_reads_only_mb": [r["rss_mb"] for r in reading],
            "requests": sum(r["asks"] + r["tells"] for r in rows), "episodes": sum(r["episodes"] for r in rows),
            "exports": sum(r["exports"] for r in rows), "errors": sum(r["errors"] for r in rows)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--window", type=float, default=30.0, help="seconds per printed window (default 30)")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON only")
    args = parser.parse_args()
    result = run(args.minutes, args.window, quiet=args.json)
    if args.json:
        print(json.dumps(result, indent=2))
        return
    s = result["summary"]
    if s:
        print(f"\nafter warm-up: RSS {s['rss_first_mb']} -> {s['rss_last_mb']} MB, "
              f"{s['rss_growth_mb_per_min']:+} MB/min (least squares) for {s['journal_entries_per_min']} journal entries/min, "
              f"{s['kb_per_write']} kB per entry; ask p99 {s['ask_p99_first_ms']:.1f} -> "
              f"{s['ask_p99_last_ms']:.1f} ms ({s['ask_p99_ratio']}x); {s['requests']} requests, "
              f"{s['episodes']} episodes, {s['exports']} exports, {s['errors']} errors")
        print(f"writers stopped: RSS {' -> '.join(str(m) for m in s['rss_reads_only_mb'])} MB under asks and exports alone")


if __name__ == "__main__":
    main()
