"""A read replica's start with and without its snapshot cache (issue 20, bounded start-up).

Run as ``python -m bench.replica_start [--facts 200000] [--tail 1000] [--rounds 3]``.

One run, real components: a throw-away PostgreSQL cluster on loopback (tests/postgres.py), a
journal of ``--facts`` distinct facts written into it by a writer (1000-fact tells,
``bench.core.tell_all``), then ``--tail`` more facts after the replica's cache was made.  Each
start is a fresh Python process that opens the replica's store as ``tracekb serve
--replica-of`` does (``KnowledgeBase(read_only=True, store=URL, snapshot_cache=...)``) and
catches up once: the seconds of that, and the entries it replayed (``replayed_at_start``).
``without`` has no cache (the whole journal is replayed, as every replica start was before);
``with`` loads the cache made at the end of the first ``--facts`` and replays the tail.  The
two alternate for ``--rounds`` rounds (medians), with the floor of a start (a fresh process's
imports and Prolog, an in-memory store) measured in the same rounds.  A replica's start without the cache grows
with the journal; with it, with the working set and the entries since its last stop.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from bench.core import log, prolog_triple, triple_at

ROOT = Path(__file__).resolve().parents[1]

#: One replica start in a fresh process: open, catch up, close (which writes the cache when it changed).
CHILD = r"""
import json, sys, time
start = time.perf_counter()
from tracekb.kb import KnowledgeBase
data, url, cache, keep = sys.argv[1], sys.argv[2], sys.argv[3] or None, sys.argv[4] == "1"
kb = KnowledgeBase(data_dir=data, store=url, read_only=True, snapshot_cache=cache)
kb.catch_up()
seconds = time.perf_counter() - start
report = {"seconds": seconds, "replayed": kb.replayed_at_start, "position": kb.tx,
          "records": kb.statistics().get("facts")}
if keep:
    kb.close()
print(json.dumps(report), flush=True)
import os; os._exit(0)  # without a close, the cache is left as it was
"""


#: The floor of a start in a fresh process: the interpreter, the imports and Prolog, no store.
FLOOR = r"""
import json, time
start = time.perf_counter()
from tracekb.kb import KnowledgeBase
kb = KnowledgeBase()
print(json.dumps({"seconds": time.perf_counter() - start}), flush=True)
import os; os._exit(0)
"""


def floor() -> float:
    done = subprocess.run([sys.executable, "-c", FLOOR], cwd=ROOT, capture_output=True, text=True, timeout=600)
    return json.loads(done.stdout.splitlines()[-1])["seconds"]


def start(data: Path, url: str, cache: Path | None, keep: bool = False) -> dict[str, Any]:
    done = subprocess.run([sys.executable, "-c", CHILD, str(data), url, str(cache or ""), "1" if keep else "0"],
                          cwd=ROOT, capture_output=True, text=True, timeout=3600)
    lines = [line for line in done.stdout.splitlines() if line.startswith("{")]
    if done.returncode != 0 or not lines:
        raise RuntimeError(f"a replica start failed (exit {done.returncode}): {done.stderr[-2000:]}")
    return json.loads(lines[-1])


def tell_facts(kb: Any, first: int, count: int, total: int) -> None:
    for begin in range(first, first + count, 1000):
        kb.tell("[" + ",".join(prolog_triple(triple_at(t, total)) for t in range(begin, min(begin + 1000,
                                                                                          first + count))) + "]")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--facts", type=int, default=200_000, help="facts in the journal (default 200000)")
    parser.add_argument("--tail", type=int, default=1000, help="facts told after the cache was made (default 1000)")
    parser.add_argument("--rounds", type=int, default=3, help="starts of each kind, alternating (default 3)")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args(argv)

    sys.path.insert(0, str(ROOT / "tests"))
    from postgres import PostgresServer  # the tests' throw-away cluster

    from tracekb.kb import KnowledgeBase

    tmp = Path(tempfile.mkdtemp(prefix="tracekb-bench-replica-start-"))
    cluster = PostgresServer().start()
    try:
        url = cluster.new_database()
        total = args.facts + args.tail
        began = time.perf_counter()
        kb = KnowledgeBase(data_dir=tmp / "primary", store=url)
        tell_facts(kb, 0, args.facts, total)
        kb.close()
        log(f"{args.facts} facts told in {time.perf_counter() - began:.0f} s")
        replica, cache = tmp / "replica", tmp / "cache"
        replica.mkdir()
        shutil.copy(tmp / "primary" / "audit.pub", replica / "audit.pub")
        made = start(replica, url, cache, keep=True)  # its clean stop writes the cache
        kb = KnowledgeBase(data_dir=tmp / "primary", store=url)
        tell_facts(kb, args.facts, args.tail, total)
        kb.close()
        runs: dict[str, list[dict[str, Any]]] = {"without": [], "with": []}
        floors = []
        for _ in range(args.rounds):
            runs["without"].append(start(replica, url, None))
            runs["with"].append(start(replica, url, cache))
            floors.append(floor())
        figures = {"facts": args.facts, "tail": args.tail, "cache_made_at_entry": made["position"],
                   "rounds": args.rounds}
        for name, reports in runs.items():
            figures[name] = {"seconds": round(statistics.median(r["seconds"] for r in reports), 2),
                             "replayed_entries": reports[0]["replayed"], "position": reports[0]["position"],
                             "records": reports[0]["records"]}
        figures["floor_seconds"] = round(statistics.median(floors), 2)
        figures["ratio"] = round(figures["with"]["seconds"] / figures["without"]["seconds"], 3)
    finally:
        cluster.remove()
        shutil.rmtree(tmp, ignore_errors=True)
    if args.json:
        print(json.dumps(figures, indent=2))
    else:
        print(f"replica start on a journal of {args.facts} + {args.tail} facts (PostgreSQL), median of "
              f"{args.rounds}:")
        for name in ("without", "with"):
            f = figures[name]
            print(f"  {name:7} cache: {f['seconds']:7.2f} s, {f['replayed_entries']} entries replayed "
                  f"(position {f['position']}, {f['records']} records)")
        print(f"  floor (a fresh process's imports and Prolog, no store): {figures['floor_seconds']:.2f} s")
        print(f"  with / without: {figures['ratio']:.3f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
