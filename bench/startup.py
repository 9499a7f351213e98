"""The journal's part of a restart, before and after issue 20's bounded startup (an A/B).

Run as ``python -m bench.startup [--entries 300000] [--before 1093ba4] [--stores sqlite,postgresql]
[--json]``.  A journal of ``--entries`` single-fact tell entries is written straight through the
journal (``bench.audit.build_journal``, a checkpoint every 1,000), into each store (PostgreSQL: a
throw-away cluster started as tests/postgres.py does).  Then, in this process, each journal class
opens it as a restarted writer does (the frontier saved with the newest checkpoint) and makes
what the first export after a start needs: the entries mentioning an IRI, then three inclusion
proofs; then the same for another IRI (what a second export costs).  Timed, with the resident
memory added (psutil RSS):

- **before**: ``kb/trail/journal.py`` of git revision ``--before`` (``bench.store.journal_of``),
  which counts the rows at open, builds its IRI index and its whole tree at the first call;
- **after, first open**: this checkout's journal on a data directory without its caches
  (``tree.tiles``, ``mentions.sqlite``): they are built then, reading the journal once;
- **after, restart**: the same after the caches were kept (the index extended, as the
  checkpoint thread of a serving knowledge base extends it).
"""

from __future__ import annotations

import argparse
import gc
import json
import shutil
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from bench.core import log

ROOT = Path(__file__).resolve().parents[1]
IRI = "http://www.semanticweb.org/smile/ontologies/2022/2/TraceBot#canister_{}"


def measure(open_journal: Callable[[], Any], n: int) -> dict[str, float]:
    """A restart's journal costs: open, the first IRI lookup, the first proofs, the next export's."""
    import psutil

    proc = psutil.Process()
    gc.collect()
    before = proc.memory_info().rss
    t = time.perf_counter()
    journal = open_journal()
    open_s = time.perf_counter() - t
    t = time.perf_counter()
    found = journal.mentioning({IRI.format(n // 2)})
    mentioning_s = time.perf_counter() - t
    t = time.perf_counter()
    journal.inclusion_proofs([1, n // 2, n], n)
    proofs_s = time.perf_counter() - t
    t = time.perf_counter()
    journal.mentioning({IRI.format(n // 3)})
    journal.inclusion_proofs([n // 3], n)
    next_s = time.perf_counter() - t
    gc.collect()
    grown = proc.memory_info().rss - before
    journal.close()
    if found != [n // 2]:
        raise SystemExit(f"bench.startup: the entries mentioning {IRI.format(n // 2)} are {found[:5]}")
    return {"open_s": round(open_s, 3), "first_mentioning_s": round(mentioning_s, 3),
            "first_proofs_s": round(proofs_s, 3), "next_export_s": round(next_s, 4), "rss_mb": round(grown / 2**20, 1)}


def run_store(n: int, url: str | None, before_rev: str, tmp: Path) -> dict[str, dict[str, float]]:
    from bench.audit import build_journal
    from bench.store import journal_of
    from tracekb.kb.trail.checkpoints import load_frontier
    from tracekb.kb.trail.journal import Journal, open_store

    data = Path(tempfile.mkdtemp(prefix="tracekb-startup-", dir=tmp)) / "data"
    build_journal(data, n, store=url)
    before = journal_of(before_rev)

    def old() -> Any:
        store = open_store(data, url)
        return before(store, frontier=load_frontier(store.notes))

    def new() -> Journal:
        store = open_store(data, url)
        return Journal(store, frontier=load_frontier(store.notes), cache_dir=data)

    result = {"before": measure(old, n), "after, first open": measure(new, n)}
    journal = new()
    journal.index_mentions()  # what the checkpoint thread does while the writer serves
    journal.close()
    result["after, restart"] = measure(new, n)
    shutil.rmtree(data.parent, ignore_errors=True)
    return result


def table(results: dict[str, dict[str, dict[str, float]]], n: int, before: str) -> str:
    rows = [("open (the journal's part of a start), s", "open_s"), ("first IRI lookup, s", "first_mentioning_s"),
            ("first 3 proofs, s", "first_proofs_s"), ("next export's lookup and proof, s", "next_export_s"),
            ("resident memory added, MB", "rss_mb")]
    head = [f"{n:,} entries"] + [f"{store}: {case}" for store, cases in results.items() for case in cases]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, field in rows:
        lines.append("| " + " | ".join([name] + [f"{case[field]:g}" for cases in results.values()
                                                   for case in cases.values()]) + " |")
    return "\n".join(lines) + f"\n\nbefore = kb/trail/journal.py of {before}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--entries", type=int, default=300_000, help="journal entries (default 300,000)")
    parser.add_argument("--before", default="1093ba4", help="the git revision of the journal before")
    parser.add_argument("--stores", default="sqlite,postgresql", help="sqlite, postgresql or both")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    args = parser.parse_args()
    stores = args.stores.split(",")
    if not set(stores) <= {"sqlite", "postgresql"} or args.entries < 1000:
        parser.error("--stores takes sqlite and postgresql; --entries at least 1000")
    tmp = Path(tempfile.mkdtemp(prefix="tracekb-startup-"))
    server = None
    results = {}
    try:
        for store in stores:
            url = None
            if store == "postgresql":
                sys.path.insert(0, str(ROOT / "tests"))
                from postgres import PostgresServer  # the tests' throw-away cluster

                server = PostgresServer().start()
                url = server.new_database()
            log(f"{store}: {args.entries:,} entries")
            results[store] = run_store(args.entries, url, args.before, tmp)
    finally:
        if server is not None:
            server.remove()
        shutil.rmtree(tmp, ignore_errors=True)
    print(json.dumps(results) if args.json else table(results, args.entries, args.before))


if __name__ == "__main__":
    main()
