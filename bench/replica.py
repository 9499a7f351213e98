"""Read-replica lag under load: a replica woken by the primary's notifications beside replicas
that poll a hot standby.

Run as ``python -m bench.replica [--seconds 20] [--writers 2] [--every 5]``.

One run, real components: a throw-away PostgreSQL cluster on loopback (started as the tests
start theirs, tests/postgres.py), a hot standby of it made with ``pg_basebackup`` (streaming
replication), a primary ``tracekb serve --store`` on the cluster, and three replicas
(``tracekb serve --replica-of``): ``notified`` on the primary's database (LISTEN/NOTIFY, and a
1 s poll), ``poll 0.1 s`` and ``poll 1 s`` on the standby, which delivers no notifications.

Load: ``--writers`` threads tell distinct single facts (``bench.core.distinct_fact``) over HTTP
as fast as the primary acknowledges them, for ``--seconds``.  Measured:

- **read-your-writes delay**: from a tell's acknowledgement to the answer of an ask for that
  fact with ``min_tx`` at each replica, asked at once and in parallel by a prober thread, for
  the newest of the ``--every``-th tells whenever the last probe is done (the writers never wait
  for it); the median, 95th percentile and maximum;
- **lag while loaded**: each replica's ``/health`` ``lag_entries`` and ``lag_seconds`` sampled
  every 0.2 s; the median and maximum.

With ``--notify-cost N`` it measures instead what the notification costs the primary: N
durable single-row commits of the journal's INSERT statement with and without the
``pg_notify`` it now carries (``kb/trail/postgres.py``, ``NOTIFYING``), the two alternating for
``--rounds`` rounds on one connection with ``synchronous_commit=on`` (medians, commits/s).

The delay includes the ask's own round trip and the prober's wait for its turn, the same for
every replica: the baseline row is the same ask, without ``min_tx``, sent to the primary in the
same probe.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import httpx

from bench.core import distinct_fact, log

ROOT = Path(__file__).resolve().parents[1]
ADMIN = "tkb_bench-replica-admin-token-0123456789"
AUTH = {"Authorization": f"Bearer {ADMIN}"}
TIMEOUT = 120.0


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))] if ordered else float("nan")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="seconds of load (default 20)")
    parser.add_argument("--writers", type=int, default=2, help="threads telling at once (default 2)")
    parser.add_argument("--every", type=int, default=5, help="probe among every Nth tell (default 5)")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    parser.add_argument("--notify-cost", type=int, metavar="N", help="measure N commits with and without the "
                                                                     "notification instead")
    parser.add_argument("--rounds", type=int, default=5, help="rounds of --notify-cost (default 5)")
    args = parser.parse_args(argv)
    if args.notify_cost:
        return notify_cost(args.notify_cost, args.rounds, args.json)

    sys.path.insert(0, str(ROOT / "tests"))
    from postgres import PostgresServer  # the tests' throw-away cluster
    from server import Server

    tmp = Path(tempfile.mkdtemp(prefix="tracekb-bench-replica-"))
    cluster = PostgresServer().start()
    servers: list[Server] = []
    standby = None
    try:
        url = cluster.new_database()
        primary = Server("--data", str(tmp / "primary"), "--store", url, admin=ADMIN).start()
        servers.append(primary)
        httpx.post(primary.url + "/tell", json={"query": distinct_fact(0)}, headers=AUTH, timeout=TIMEOUT)
        standby = PostgresServer(standby_of=cluster).start()
        standby_url = standby.url(url.rsplit("/", 1)[1])
        replicas: dict[str, Server] = {}
        for name, target, interval in (("notified", url, "1"), ("poll 0.1 s", standby_url, "0.1"),
                                       ("poll 1 s", standby_url, "1")):
            folder = tmp / f"replica-{len(replicas)}"
            folder.mkdir()
            shutil.copy(tmp / "primary" / "audit.pub", folder / "audit.pub")
            replicas[name] = Server("--data", str(folder), "--replica-of", target, "--follow-interval", interval,
                                    "--time-limit", str(TIMEOUT), admin=ADMIN).start()
            servers.append(replicas[name])
        log(f"primary and {len(replicas)} replicas up; {args.seconds:g} s of tells from {args.writers} threads")
        figures = run_load(primary, replicas, args)
    finally:
        for server in servers:
            server.stop()
        if standby is not None:
            standby.remove()
        cluster.remove()
        shutil.rmtree(tmp, ignore_errors=True)
    if args.json:
        print(json.dumps(figures, indent=2))
    else:
        report(figures)
    return 0


def notify_cost(commits: int, rounds: int, as_json: bool) -> int:
    """Commits/s of the journal's INSERT with and without its pg_notify, alternating (medians)."""
    import psycopg

    from tracekb.kb.trail.journal import Entry, canonical
    from tracekb.kb.trail.merkle import leaf_hash
    from tracekb.kb.trail.postgres import INSERT, NOTIFYING, PostgresStore

    sys.path.insert(0, str(ROOT / "tests"))
    from postgres import PostgresServer

    cluster = PostgresServer().start()
    try:
        url = cluster.new_database()
        PostgresStore(url).close()  # the tables
        statements = {"INSERT": INSERT, "INSERT with pg_notify": NOTIFYING.format(insert=INSERT)}
        rates: dict[str, list[float]] = {name: [] for name in statements}
        seq = 0
        with psycopg.connect(url, autocommit=True, options="-c synchronous_commit=on") as conn:
            for turn in range(rounds):
                order = list(statements) if turn % 2 == 0 else list(reversed(statements))
                for name in order:
                    start = time.perf_counter()
                    for _ in range(commits):
                        seq += 1
                        row = Entry(seq, time.time(), "bench", "project", None, "triple(a, p, o)", "[]").row()
                        conn.execute(statements[name], (*row, leaf_hash(canonical(row))))
                    rates[name].append(commits / (time.perf_counter() - start))
    finally:
        cluster.remove()
    figures = {name: round(statistics.median(r), 1) for name, r in rates.items()}
    if as_json:
        print(json.dumps(figures, indent=2))
    else:
        base = figures["INSERT"]
        for name, rate in figures.items():
            print(f"| {name} | {rate} commits/s ({rate / base:.2f}×) |")
    return 0


def run_load(primary: Any, replicas: dict[str, Any], args: argparse.Namespace) -> dict[str, Any]:
    baseline = "baseline (primary, no min_tx)"
    delays: dict[str, list[float]] = {name: [] for name in [baseline, *replicas]}
    lags: dict[str, list[tuple[int, float]]] = {name: [] for name in replicas}
    stop = threading.Event()
    lock = threading.Lock()
    told = [0]
    counter = iter(range(1, 10**9))
    latest: list[tuple[str, int, float]] = []  # (fact, tx, acknowledged at), every --every-th tell

    def writer() -> None:
        with httpx.Client() as client:
            while not stop.is_set():
                with lock:
                    k = next(counter)
                fact = distinct_fact(k)
                reply = client.post(primary.url + "/tell", json={"query": fact}, headers=AUTH, timeout=TIMEOUT)
                acknowledged = time.perf_counter()
                assert reply.status_code == 200, reply.text
                with lock:
                    told[0] += 1
                    if k % args.every == 0:
                        latest.append((fact, reply.json()["tx"], acknowledged))

    def probe(name: str, server: Any, sample: tuple[str, int, float], client: httpx.Client) -> None:
        fact, tx, acknowledged = sample
        body: dict[str, Any] = {"query": fact} if name == baseline else {"query": fact, "min_tx": tx}
        reply = client.post(server.url + "/ask", json=body, headers=AUTH, timeout=TIMEOUT)
        assert reply.status_code == 200 and reply.json()["truth"] == "true", reply.text
        with lock:
            delays[name].append(time.perf_counter() - acknowledged)

    def prober() -> None:
        """Asks every replica for the newest sampled tell at once, from its acknowledgement on;
        tells sampled while a probe ran are skipped (the writers never wait for a probe)."""
        clients = {name: httpx.Client() for name in delays}
        targets = [(baseline, primary), *replicas.items()]
        while not stop.is_set():
            with lock:
                sample = latest[-1] if latest else None
                latest.clear()
            if sample is None:
                time.sleep(0.01)
                continue
            threads = [threading.Thread(target=probe, args=(name, server, sample, clients[name]))
                       for name, server in targets]
            for thread in threads:
                thread.start()
            for thread in threads:
                thread.join()
        for client in clients.values():
            client.close()

    def sampler() -> None:
        with httpx.Client() as client:
            while not stop.wait(0.2):
                for name, server in replicas.items():
                    state = client.get(server.url + "/health", timeout=TIMEOUT).json()
                    lags[name].append((state["lag_entries"], state["lag_seconds"]))

    threads = [threading.Thread(target=writer) for _ in range(args.writers)]
    threads += [threading.Thread(target=prober), threading.Thread(target=sampler)]
    start = time.perf_counter()
    for thread in threads:
        thread.start()
    time.sleep(args.seconds)
    stop.set()
    for thread in threads:
        thread.join()
    elapsed = time.perf_counter() - start
    return {
        "tells": told[0], "tells_per_s": round(told[0] / elapsed, 1),
        "delay_ms": {name: {"median": round(1000 * statistics.median(v), 1), "p95": round(1000 * percentile(v, 0.95), 1),
                            "max": round(1000 * max(v), 1), "n": len(v)} for name, v in delays.items() if v},
        "lag": {name: {"entries_median": statistics.median(e for e, _ in v), "entries_max": max(e for e, _ in v),
                       "seconds_median": round(statistics.median(s for _, s in v), 3),
                       "seconds_max": round(max(s for _, s in v), 3), "samples": len(v)}
                for name, v in lags.items() if v},
    }


def report(figures: dict[str, Any]) -> None:
    print(f"{figures['tells']} tells, {figures['tells_per_s']} tells/s acknowledged by the primary")
    print("| replica | read-your-writes median ms | p95 ms | max ms | probes | lag entries median / max "
          "| lag s median / max |")
    print("|---|---|---|---|---|---|---|")
    base = figures["delay_ms"]["baseline (primary, no min_tx)"]["median"]
    for name, d in figures["delay_ms"].items():
        lag = figures["lag"].get(name)
        lag_text = (f"{lag['entries_median']:g} / {lag['entries_max']:g} | {lag['seconds_median']:g} / "
                    f"{lag['seconds_max']:g}") if lag else "| "
        print(f"| {name} | {d['median']} ({d['median'] / base:.1f}×) | {d['p95']} | {d['max']} | {d['n']} "
              f"| {lag_text} |")


if __name__ == "__main__":
    raise SystemExit(main())
