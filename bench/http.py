"""HTTP load benchmark of the service, on loopback, bounded in time.

`python -m bench.http [--seconds S] [--connections C] [--rounds R] [--json]` starts, in
the same run, `tracekb serve --memory` with 10,000 facts and a floor server (the
same uvicorn settings, a constant JSON reply), and drives each with wrk
(bench/load.lua), a C load generator, so that the client costs little of the
2-core machine's CPU; the servers are up at once, and each load takes turns over
them in R rounds (default 3) of S/R seconds, the medians printed:

- single connection for S seconds: ask p50/p99 for a ground pattern, driven by wrk and then
  by a Python client (httpx, one ask after the other), each with the server's CPU time per
  request; also for `tracekb serve --busy-poll-us 0` and for the floor polling as the service
  does (`service.busy_poll`), since busy polling changes what a lone connection waits;
- C concurrent connections for S seconds: asks/s, errors, p99;
- mixed 90 % ask / 10 % tell of fresh facts: requests/s, errors, and, for
  TraceKB, that the facts present afterwards are at least the acknowledged
  tells (each tell adds one new fact, so none acknowledged was lost);
- the same ask in process (`KnowledgeBase.ask` on the same facts and the
  bundled ontology and rules that `tracekb serve` loads), p50 over 2,000
  random asks, for issue 21's goals: asks/s at C connections at least half
  the floor's, and a single-connection p50 within the floor's plus twice the
  in-process ask.

`python -m bench.http --workers 1,2 [--seconds S] [--connections C]` instead compares, in one
run, `tracekb serve --data DIR --workers N` for each N (a fresh data directory each, the same
10,000 facts) with the floor in one process and in as many processes as the largest N (each
its own SO_REUSEPORT socket, as the workers have): asks/s at C connections, and a mixed
90/10 load whose acknowledged tells must all be there afterwards; each figure also as a ratio
to the one-process floor; and, on one kept-alive connection to each worker in turns, the p50
of a tell (relayed when it lands on a reader), of an ask right after it (a reader catches up
first) and of an ask alone: what the relay and the catch-up cost.

wrk comes from Debian (`make bench` installs it when missing).
"""

from __future__ import annotations

import argparse
import atexit
import json
import os
import secrets
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx

TRACEKB = Path(sys.executable).with_name("tracekb")
LUA = Path(__file__).with_name("load.lua")
FACTS = 10_000
FLOOR_APP = """
import socket, sys
import uvicorn
from starlette.applications import Starlette
from starlette.responses import JSONResponse
from starlette.routing import Route

async def ask(request):
    await request.body()
    return JSONResponse({"truth": "true", "solutions": [{}]})

app = Starlette(routes=[Route("/ask", ask, methods=["POST"]), Route("/tell", ask, methods=["POST"]),
                        Route("/health", ask, methods=["GET"])])
sock = socket.socket()
sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)  # a process of several on the port, as workers are
sock.bind(("127.0.0.1", int(sys.argv[1])))
sock.listen(2048)
if len(sys.argv) > 2:  # the service's busy polling, microseconds
    from tracekb.service.busy_poll import BusyPolling
    app = BusyPolling(app, int(sys.argv[2]) / 1e6)
uvicorn.Server(uvicorn.Config(app, loop="uvloop", http="httptools", log_level="warning",
                              access_log=False)).run(sockets=[sock])
"""


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def wait_ready(url: str, process: subprocess.Popen) -> None:
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise RuntimeError(f"server exited with {process.returncode}")
        try:
            if httpx.get(url + "/health", timeout=1).status_code == 200:
                return
        except httpx.TransportError:
            time.sleep(0.1)
    raise RuntimeError(f"{url} did not become ready")


def start_tracekb(token: str, *where: str) -> tuple[str, subprocess.Popen]:
    """`tracekb serve` with the benchmark's facts; `where` its store (default `--memory`)."""
    port = free_port()
    env = {**os.environ, "TRACEKB_ADMIN_TOKEN": token}
    log = tempfile.NamedTemporaryFile(prefix="bench-http-", suffix=".log", delete=False)
    atexit.register(Path(log.name).unlink, missing_ok=True)  # read while it runs; runs had left 106 in /tmp
    process = subprocess.Popen([str(TRACEKB), "serve", *(where or ["--memory"]), "--port", str(port)], env=env,
                               stdout=subprocess.DEVNULL, stderr=log)
    url = f"http://127.0.0.1:{port}"
    wait_ready(url, process)
    count = where[where.index("--workers") + 1] if "--workers" in where else "1"
    if count != "1":  # /health answers once the writer is up; the readers start after it
        deadline = time.monotonic() + 120
        while f"{count} workers serving" not in Path(log.name).read_text():
            if time.monotonic() > deadline or process.poll() is not None:
                raise RuntimeError(f"the workers did not start: {Path(log.name).read_text()[-2000:]}")
            time.sleep(0.1)
    headers = {"Authorization": f"Bearer {token}"}
    for start in range(0, FACTS, 1000):
        body = "[" + ",".join(f"triple(s{i}, p, o{i})" for i in range(start, start + 1000)) + "]"
        httpx.post(url + "/tell", json={"query": body}, headers=headers, timeout=60).raise_for_status()
    return url, process


def start_floor(processes: int = 1, busy_poll_us: int | None = None) -> tuple[str, subprocess.Popen]:
    """The floor server in `processes` processes on one port; the first process is returned,
    and the others stop with it (they are in its process group).  With `busy_poll_us`, it
    polls after each reply as `tracekb serve --busy-poll-us` does."""
    port = free_port()
    poll = [] if busy_poll_us is None else [str(busy_poll_us)]
    first = subprocess.Popen([sys.executable, "-c", FLOOR_APP, str(port), *poll], stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL, process_group=0)
    for _ in range(processes - 1):
        subprocess.Popen([sys.executable, "-c", FLOOR_APP, str(port)], stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL, process_group=first.pid)
    url = f"http://127.0.0.1:{port}"
    wait_ready(url, first)
    return url, first


def stop_group(process: subprocess.Popen) -> None:
    """Stops a floor's processes, or a `tracekb serve` (which stops its own workers)."""
    try:
        if os.getpgid(process.pid) == process.pid:
            os.killpg(process.pid, 15)
        else:
            process.terminate()
    except ProcessLookupError:
        pass
    process.wait(timeout=120)


def wrk(url: str, token: str, connections: int, seconds: float, tell_every: int, run: str = "") -> dict[str, Any]:
    """One wrk run; its figures as printed by bench/load.lua.  The facts its tells add are named
    after `run`, so that those of several runs against one server are all distinct."""
    threads = min(2, connections)
    out = subprocess.run(
        ["wrk", "-t", str(threads), "-c", str(connections), "-d", f"{max(1, round(seconds))}s", "--timeout", "10s",
         "-s", str(LUA), url, "--", token, str(FACTS), str(tell_every), run],
        capture_output=True, text=True, timeout=seconds + 60, check=True).stdout
    line = next(l for l in out.splitlines() if l.startswith("WRK "))
    figures = json.loads(line[4:])
    figures["per_second"] = round(figures["requests"] / figures["seconds"], 1)
    return figures


def facts_present(url: str, token: str) -> int:
    query = "findall(X, triple(X, loadp, o), L), length(L, N)"
    reply = httpx.post(url + "/ask", json={"query": query}, headers={"Authorization": f"Bearer {token}"},
                       timeout=60).json()
    if "solutions" not in reply:
        raise RuntimeError(f"the count of facts failed: {reply}")
    return reply["solutions"][0]["N"]


def in_process_p50_ms() -> float:
    """p50 of the benchmark's ask in process, on what `tracekb serve --memory` holds."""
    import random

    from bench.core import call_samples, latency
    from tracekb.kb import KnowledgeBase
    from tracekb.service.server import BUNDLED_ONTOLOGIES, BUNDLED_RULES

    with KnowledgeBase(ontologies=BUNDLED_ONTOLOGIES, rules=BUNDLED_RULES) as kb:
        for start in range(0, FACTS, 1000):
            kb.tell("[" + ",".join(f"triple(s{i}, p, o{i})" for i in range(start, start + 1000)) + "]")
        rng = random.Random(21)
        asks = [f"triple(s{i}, p, o{i})" for i in (rng.randrange(FACTS) for _ in range(2000))]
        return latency(call_samples(kb.ask, asks)).p50_us / 1000


def python_client(url: str, token: str, seconds: float) -> dict[str, Any]:
    """Asks one after the other on one kept-alive httpx connection for `seconds`: what a Python
    client (`tracekb.client`'s transport) waits for each, p50, and how many it sent."""
    import random

    rng = random.Random(21)
    times, errors = [], 0
    headers = {"Authorization": f"Bearer {token}", "Content-Type": "application/json"}
    with httpx.Client(base_url=url, headers=headers, timeout=10) as client:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            i = rng.randrange(FACTS)
            body = b'{"query": "triple(s%d, p, o%d)"}' % (i, i)
            start = time.perf_counter()
            reply = client.post("/ask", content=body)
            times.append(time.perf_counter() - start)
            errors += reply.status_code != 200
    times.sort()
    return {"requests": len(times), "errors": errors, "p50_ms": round(times[len(times) // 2] * 1000, 4)}


LOADS = ("single", "python_client", "concurrent_ask", "mixed")


def run(seconds: float, connections: int, rounds: int) -> dict[str, Any]:
    """Each server's figures: TraceKB with and without busy polling, and the floor, under every
    load (`LOADS`); the floor polling as the service does (`service.busy_poll`) under one
    connection only.  A single connection is driven twice, by wrk and by a Python client, each
    with the server's CPU per request.  The servers are up at once and each load takes turns
    over them, `rounds` times for `seconds / rounds` each (the order reversed every other
    round), so that a busy spell of the machine hits every server of a round; the figures are
    the rounds' medians and sums (`combined`)."""
    from tracekb.service.busy_poll import DEFAULT_WINDOW_US

    token = secrets.token_urlsafe(16)
    results: dict[str, Any] = {"seconds": seconds, "connections": connections, "facts": FACTS, "rounds": rounds,
                               "busy_poll_us": DEFAULT_WINDOW_US}
    starters = {"tracekb": (lambda: start_tracekb(token), LOADS),
                "tracekb_no_busy_poll": (lambda: start_tracekb(token, "--memory", "--busy-poll-us", "0"), LOADS),
                "floor": (start_floor, LOADS),
                "floor_busy_poll": (lambda: start_floor(busy_poll_us=DEFAULT_WINDOW_US), LOADS[:2])}
    servers: dict[str, tuple[str, subprocess.Popen]] = {}
    share = seconds / rounds
    try:
        for name, (starter, _) in starters.items():
            servers[name] = starter()
        figures: dict[str, dict[str, list[dict[str, Any]]]] = {name: {} for name in servers}
        for r in range(rounds):
            order = list(servers) if r % 2 == 0 else list(servers)[::-1]
            for load in LOADS:
                for name in order:
                    if load not in starters[name][1]:
                        continue
                    url, process = servers[name]
                    if load == "single":
                        got = with_cpu([process.pid], lambda: wrk(url, token, 1, share, 0))
                    elif load == "python_client":
                        got = with_cpu([process.pid], lambda: python_client(url, token, share))
                    else:
                        got = wrk(url, token, connections, share, 10 if load == "mixed" else 0, run=f"r{r}")
                    figures[name].setdefault(load, []).append(got)
        for name, row in figures.items():
            results[name] = {load: combined(runs) for load, runs in row.items()}
            if name.startswith("tracekb"):
                results[name]["mixed"]["facts_present"] = facts_present(servers[name][0], token)
    finally:
        for _, process in servers.values():
            process.terminate()
            process.wait(timeout=30)
    results["in_process_p50_ms"] = round(in_process_p50_ms(), 4)
    return results


def combined(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """One load's rounds as one: counts summed, rates and latencies their medians."""
    import statistics

    summed = ("requests", "errors", "tells_sent", "tells_acknowledged", "server_cpu_seconds")
    return {key: sum(run[key] for run in runs) if key in summed else statistics.median(run[key] for run in runs)
            for key in runs[0]}


def cpu_seconds(pid: int) -> float:
    """User and system CPU seconds of process `pid` and its descendants (the workers) so far."""
    import psutil

    root = psutil.Process(pid)
    total = 0.0
    for process in [root, *root.children(recursive=True)]:
        try:
            times = process.cpu_times()
        except psutil.NoSuchProcess:
            continue
        total += times.user + times.system
    return total


def with_cpu(pids: list[int], load: Callable[[], dict[str, Any]]) -> dict[str, Any]:
    """The figures of `load`, with the CPU seconds the server's processes (`pids` and their
    children) spent meanwhile and the CPU microseconds per request."""
    before = sum(cpu_seconds(pid) for pid in pids)
    figures = load()
    spent = sum(cpu_seconds(pid) for pid in pids) - before
    figures["server_cpu_seconds"] = round(spent, 3)
    figures["server_cpu_us_per_request"] = round(1e6 * spent / max(figures["requests"], 1), 1)
    return figures


def run_workers(counts: list[int], seconds: float, connections: int) -> dict[str, Any]:
    """asks/s and the mixed load for each worker count, beside the floor in 1 and in max(counts) processes."""
    token = secrets.token_urlsafe(16)
    results: dict[str, Any] = {"seconds": seconds, "connections": connections, "facts": FACTS, "cpus": os.cpu_count(),
                               "rows": {}}
    floors = sorted({1, max(counts)})
    starters = [(f"floor x{n}", lambda n=n: start_floor(n)) for n in floors]
    for count in counts:
        def starter(count: int = count) -> tuple[str, subprocess.Popen]:
            scratch = tempfile.mkdtemp(prefix="bench-http-")
            atexit.register(shutil.rmtree, scratch, ignore_errors=True)  # runs had left 21 in /tmp
            return start_tracekb(token, "--data", str(Path(scratch) / "data"), "--workers", str(count))

        starters.append((f"tracekb --workers {count}", starter))
    for name, start in starters:
        url, process = start()
        try:
            pids = [process.pid, *(p.pid for p in _group(process))]
            row = {"concurrent_ask": with_cpu(pids, lambda: wrk(url, token, connections, seconds, 0)),
                   "mixed": with_cpu(pids, lambda: wrk(url, token, connections, seconds, 10))}
            if name.startswith("tracekb"):
                row["mixed"]["facts_present"] = facts_present(url, token)
            if name.startswith("tracekb") and not name.endswith(" 1"):
                row["per_worker_p50_ms"] = per_worker_latency(url, token)
            results["rows"][name] = row
        finally:
            stop_group(process)
    return results


def per_worker_latency(url: str, token: str, rounds: int = 200) -> dict[str, dict[str, float]]:
    """p50 in ms, per worker, on one kept-alive connection to each: a tell (on a reader it is
    relayed to the writer), an ask right after it (a reader catches up first), an ask alone.
    Each time is counted for the worker that answered (a connection the server closed while
    idle is opened again, maybe to another worker)."""
    headers = {"Authorization": f"Bearer {token}"}
    clients: dict[str, httpx.Client] = {}
    for _ in range(200):  # fresh connections until one reached each worker
        client = httpx.Client(base_url=url, headers=headers, timeout=60)
        worker = client.get("/health").headers["tracekb-worker"]
        if worker in clients:
            client.close()
        else:
            clients[worker] = client
    times: dict[str, dict[str, list[float]]] = {w: {"tell": [], "ask_after_tell": [], "ask": []} for w in clients}

    def timed(worker: str, kind: str, path: str, query: str) -> None:
        start = time.perf_counter()
        reply = clients[worker].post(path, json={"query": query})
        seconds = time.perf_counter() - start
        assert reply.status_code == 200, reply.text
        times[reply.headers["tracekb-worker"]][kind].append(seconds)

    try:
        for i in range(rounds):
            for worker in sorted(clients):  # in turns, so that both meet the same spells of load
                timed(worker, "tell", "/tell", f"triple(lat{worker}_{i}, p, o)")
                timed(worker, "ask_after_tell", "/ask", f"triple(lat{worker}_{i}, p, o)")
                timed(worker, "ask", "/ask", f"triple(s{i}, p, o{i})")
    finally:
        for client in clients.values():
            client.close()
    return {w: {k: round(sorted(v)[len(v) // 2] * 1000, 3) if v else float("nan") for k, v in kinds.items()}
            for w, kinds in times.items()}


def _group(process: subprocess.Popen) -> list[Any]:
    """The other processes of a floor's process group (a tracekb's workers are its children)."""
    import psutil

    if os.getpgid(process.pid) != process.pid:
        return []
    return [p for p in psutil.process_iter() if p.pid != process.pid and _pgid(p.pid) == process.pid]


def _pgid(pid: int) -> int | None:
    try:
        return os.getpgid(pid)
    except ProcessLookupError:
        return None


def report_workers(r: dict[str, Any]) -> str:
    rows = r["rows"]
    floor = rows["floor x1"]
    lines = [f"TraceKB with workers: {r['facts']:,} facts, {r['connections']} connections, {r['seconds']} s per load, "
             f"{r['cpus']} CPUs (wrk runs on them too)", "",
             f"{'':24}{'asks/s':>10}{'/ floor x1':>12}{'p99 ms':>9}{'asks/CPU-s':>12}"
             f"{'mixed req/s':>13}{'/ floor x1':>12}  lost"]
    for name, row in rows.items():
        ask, mixed = row["concurrent_ask"], row["mixed"]
        lost = "" if "facts_present" not in mixed else str(max(0, mixed["tells_acknowledged"] - mixed["facts_present"]))
        lines.append(f"{name:24}{ask['per_second']:>10,.0f}{ask['per_second'] / floor['concurrent_ask']['per_second']:>12.3f}"
                     f"{ask['p99_ms']:>9.2f}{ask['requests'] / max(ask['server_cpu_seconds'], 1e-9):>12,.0f}"
                     f"{mixed['per_second']:>13,.0f}"
                     f"{mixed['per_second'] / floor['mixed']['per_second']:>12.3f}  {lost}")
    errors = {name: row["concurrent_ask"]["errors"] + row["mixed"]["errors"] for name, row in rows.items()}
    lines.append(f"errors: {errors}; lost = acknowledged tells of the mixed load missing afterwards; asks/CPU-s = "
                 f"asks answered per CPU second the server's processes spent (user + system)")
    for name, row in rows.items():
        for worker, p50 in sorted(row.get("per_worker_p50_ms", {}).items()):
            role = "writer" if worker == "0" else "reader, tell relayed"
            lines.append(f"{name}, one connection to worker {worker} ({role}), p50: tell {p50['tell']:.3f} ms, "
                         f"ask right after it {p50['ask_after_tell']:.3f} ms, ask alone {p50['ask']:.3f} ms")
    return "\n".join(lines)


def report(r: dict[str, Any]) -> str:
    names = ("tracekb", "tracekb_no_busy_poll", "floor", "floor_busy_poll")
    heads = ("TraceKB", "TraceKB, no poll", "floor (constant)", "floor, polling")
    kb, floor = r["tracekb"], r["floor"]
    lines = [f"TraceKB HTTP benchmark: {r['facts']:,} facts, {r['connections']} connections, {r['seconds']} s per load "
             f"in {r['rounds']} rounds taken in turns (medians); busy polling {r['busy_poll_us']} us after each reply "
             f"(tracekb serve's default) unless 'no poll'",
             "", f"{'':36}" + "".join(f"{h:>19}" for h in heads)]

    def row(label: str, key: str, part: str, unit: str, digits: int = 3) -> None:
        cells = [r[n][key][part] if key in r[n] else None for n in names]
        lines.append(f"{label:36}" + "".join(f"{'-':>15}    " if c is None else f"{c:>15,.{digits}f} {unit:<3}"
                                              for c in cells))

    row("single connection (wrk) ask p50", "single", "p50_ms", "ms")
    row("single connection (wrk) ask p99", "single", "p99_ms", "ms")
    row("  server CPU per request", "single", "server_cpu_us_per_request", "us", 1)
    row("single connection (httpx) p50", "python_client", "p50_ms", "ms")
    row("  server CPU per request", "python_client", "server_cpu_us_per_request", "us", 1)
    row("concurrent asks/s", "concurrent_ask", "per_second", "/s", 0)
    row("concurrent ask p99", "concurrent_ask", "p99_ms", "ms")
    row("mixed 90/10 requests/s", "mixed", "per_second", "/s", 0)
    row("mixed p99", "mixed", "p99_ms", "ms")
    errors = {n: sum(r[n][k]["errors"] for k in ("single", "python_client", "concurrent_ask", "mixed") if k in r[n])
              for n in names}
    lines.append(f"errors: {errors}")
    for name, head in zip(names[:2], heads[:2]):
        mixed = r[name]["mixed"]
        lost = max(0, mixed["tells_acknowledged"] - mixed["facts_present"])
        lines.append(f"{head}: tells sent {mixed['tells_sent']}, acknowledged {mixed['tells_acknowledged']}, facts "
                     f"present {mixed['facts_present']} (acknowledged but missing: {lost})")
    share = kb["concurrent_ask"]["per_second"] / floor["concurrent_ask"]["per_second"]
    bound = floor["single"]["p50_ms"] + 2 * r["in_process_p50_ms"]
    lines += [f"in-process ask p50 {r['in_process_p50_ms']:.3f} ms; asks/s {share:.3f} of the floor's "
              f"(issue 21: >= 0.5, {'met' if share >= 0.5 else 'NOT met'}); single p50 "
              f"{kb['single']['p50_ms']:.3f} ms against the floor's plus twice in process, {bound:.3f} ms "
              f"({'met' if kb['single']['p50_ms'] <= bound else 'NOT met'}; without polling "
              f"{r['tracekb_no_busy_poll']['single']['p50_ms']:.3f} ms)"]
    lines += ["", "targets: single p50 <= 1 ms; >= 2,000 asks/s with p99 <= 50 ms and 0 errors; "
              "mixed >= 1,000 req/s, 0 errors, no acknowledged tell missing"]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m bench.http", description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--connections", type=int, default=32)
    parser.add_argument("--rounds", type=int, default=3, help="turns each load takes over the servers (default 3)")
    parser.add_argument("--workers", metavar="N,M", help="compare tracekb serve --workers N, M, ... instead")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    if args.workers:
        result = run_workers([int(n) for n in args.workers.split(",")], args.seconds, args.connections)
        print(json.dumps(result) if args.json else report_workers(result))
        return
    result = run(args.seconds, args.connections, args.rounds)
    print(json.dumps(result) if args.json else report(result))


if __name__ == "__main__":
    main()
