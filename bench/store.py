"""Journal store benchmark: durable tells on the embedded SQLite journal and on PostgreSQL.

Run as ``python -m bench.store [--store URL] [--before REV] [--json]``.

What is measured, in one run, the stores taking turns for ``--rounds`` rounds, in the opposite
order every other round (medians):

- **single tells/s**: sequential ``kb.tell`` of one fact each, each acknowledged only once
  its journal commit is durable (SQLite: WAL, ``synchronous=FULL``; PostgreSQL:
  ``synchronous_commit=on``);
- **100-fact tells, facts/s**: the same with 100 facts a tell;
- **concurrent tells/s**: 8 threads telling single facts at once, which group commit
  combines into fewer commits;
- with ``--verify N``, **verify of N entries**: a journal of N single-fact tell entries written
  straight through the journal (``bench.audit.build_journal``, a checkpoint every 1000) into each
  store, then ``verify_store`` timed on it.

Stores: ``sqlite`` (this checkout), ``postgresql`` (the database ``--store`` names, or a
throw-away cluster started like the tests' one, tests/postgres.py, on loopback, on the same
disk), and with ``--before REV`` ``sqlite@REV``: the SQLite journal of git revision REV
(``kb/trail/journal.py`` read with ``git show``, put in place of this checkout's journal in
the same knowledge base), for the A/B of a change to the journal.  The ratios are against
``sqlite``.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from bench.core import distinct_fact, log, rate

ROOT = Path(__file__).resolve().parents[1]
THREADS = 8


def journal_of(rev: str) -> type:
    """The `Journal` class of `kb/trail/journal.py` at git revision `rev`, as a module of the trail
    package (its relative imports resolve to this checkout's merkle and files)."""
    source = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:kb/trail/journal.py"], check=True,
                            capture_output=True, text=True).stdout
    with tempfile.TemporaryDirectory(prefix="tracekb-journal-") as scratch:  # runs had left 13 in /tmp
        path = Path(scratch) / "journal_before.py"
        path.write_text(source)
        spec = importlib.util.spec_from_file_location("tracekb.kb.trail.journal_before", path)
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module
        spec.loader.exec_module(module)

    class Before(module.Journal):  # type: ignore[name-defined,misc]
        store = None

        def settle(self) -> list[Any]:  # what the writer asks of a journal since issue 20
            return []

    return Before


def open_kb(data: Path, store: str, before: type | None) -> Any:
    from tracekb.kb import KnowledgeBase
    from tracekb.kb.trail.checkpoints import load_frontier

    kb = KnowledgeBase(data_dir=data, store=store if store.startswith("postgres") else None)
    if store.startswith("sqlite@"):
        assert before is not None
        with kb._commit_lock:
            kb._journal.close()
            kb._journal = before(data / "journal.sqlite", frontier=load_frontier(kb._checkpoints.notes))
    return kb


def measure(store: str, url: str | None, before: type | None, tmp: Path, single: int, batched: int,
            concurrent: int, fresh_database: Callable[[], str] | None) -> dict[str, float]:
    data = Path(tempfile.mkdtemp(prefix="tracekb-store-", dir=tmp))
    target = (fresh_database() if fresh_database else url) if store == "postgresql" else store
    assert target is not None
    kb = open_kb(data, target, before)
    try:
        start = time.perf_counter()
        for k in range(single):
            kb.tell(distinct_fact(k))
        single_s = time.perf_counter() - start
        texts = ["[" + ",".join(distinct_fact(single + b * 100 + j) for j in range(100)) + "]" for b in range(batched)]
        start = time.perf_counter()
        for text in texts:
            kb.tell(text)
        batched_s = time.perf_counter() - start
        base = single + batched * 100
        per_thread = concurrent // THREADS

        def teller(t: int) -> None:
            for k in range(per_thread):
                kb.tell(distinct_fact(base + t * per_thread + k))

        threads = [threading.Thread(target=teller, args=(t,)) for t in range(THREADS)]
        start = time.perf_counter()
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        concurrent_s = time.perf_counter() - start
        facts = kb.statistics()["facts"]
        if facts != base + per_thread * THREADS:
            raise SystemExit(f"bench.store: {facts} facts after the tells on {store}")
    finally:
        kb.close()
        shutil.rmtree(data, ignore_errors=True)
    return {"single_tells_per_s": rate(single, single_s), "batch_facts_per_s": rate(batched * 100, batched_s),
            "concurrent_tells_per_s": rate(per_thread * THREADS, concurrent_s)}


def verify_seconds(tmp: Path, n: int, url: str | None) -> float:
    """Seconds `verify_store` takes over a journal of `n` entries built in the store `url` (None: SQLite)."""
    from bench.audit import build_journal
    from tracekb.kb.trail import audit

    data = Path(tempfile.mkdtemp(prefix="tracekb-verify-", dir=tmp)) / "data"
    try:
        build_journal(data, n, store=url)
        start = time.perf_counter()
        report = audit.verify_store(data, store=url)
        seconds = time.perf_counter() - start
        if not report.ok or report.size != n:
            raise SystemExit(f"bench.store: verify of the generated journal failed: {report.summary()}")
    finally:
        shutil.rmtree(data.parent, ignore_errors=True)
    return round(seconds, 2)


def run(args: argparse.Namespace) -> dict[str, Any]:
    server = None
    fresh: Callable[[], str] | None = None
    if args.store is None and not args.sqlite_only:
        sys.path.insert(0, str(ROOT / "tests"))
        from postgres import PostgresServer  # the tests' throw-away cluster

        server = PostgresServer().start()
        fresh = server.new_database
    before = journal_of(args.before) if args.before else None
    stores = ["sqlite"] + ([] if args.sqlite_only else ["postgresql"]) + ([f"sqlite@{args.before}"] if args.before else [])
    samples: dict[str, list[dict[str, float]]] = {s: [] for s in stores}
    verify: dict[str, float] = {}
    try:
        for r in range(args.rounds):
            for store in stores if r % 2 == 0 else stores[::-1]:  # no store always goes first
                log(f"round {r + 1}: {store}")
                samples[store].append(measure(store, args.store, before, args.tmpdir, args.single, args.batched,
                                              args.concurrent, fresh))
        if args.verify:
            for store in ("sqlite", "postgresql"):
                if store == "postgresql" and args.sqlite_only:
                    continue
                log(f"verify: building a journal of {args.verify:,} entries in {store}")
                url = (fresh() if fresh else args.store) if store == "postgresql" else None
                verify[store] = verify_seconds(args.tmpdir, args.verify, url)
    finally:
        if server is not None:
            server.remove()
    keys = ["single_tells_per_s", "batch_facts_per_s", "concurrent_tells_per_s"]
    medians = {s: {k: round(statistics.median(x[k] for x in samples[s]), 1) for k in keys} for s in stores}
    return {"rounds": args.rounds, "single": args.single, "batched": args.batched, "concurrent": args.concurrent,
            "threads": THREADS, "medians": medians, "verify_s": verify,
            "ratios_to_sqlite": {s: {k: round(medians[s][k] / medians["sqlite"][k], 2) for k in keys}
                                 for s in stores if s != "sqlite"}}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m bench.store", description=__doc__.split("\n\n")[0])
    parser.add_argument("--store", metavar="URL", help="an empty PostgreSQL database (default: a throw-away cluster)")
    parser.add_argument("--before", metavar="REV", help="also the SQLite journal of this git revision (A/B)")
    parser.add_argument("--single", type=int, default=1000, help="single-fact tells a round (default 1000)")
    parser.add_argument("--batched", type=int, default=100, help="100-fact tells a round (default 100)")
    parser.add_argument("--concurrent", type=int, default=1600, help="tells by 8 threads a round (default 1600)")
    parser.add_argument("--sqlite-only", action="store_true", help="leave PostgreSQL out (an A/B of the SQLite journal)")
    parser.add_argument("--verify", type=int, default=0, metavar="N", help="also time verify of N entries in each store")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--tmpdir", type=Path, default=Path(tempfile.gettempdir()))
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    result = run(args)
    if args.json:
        print(json.dumps(result))
        return
    print(f"durable tells, medians of {args.rounds} rounds ({args.single} single, {args.batched} x 100 facts, "
          f"{args.concurrent} by {THREADS} threads a round)")
    print(f"{'store':<22}{'single tells/s':>16}{'100-fact facts/s':>18}{'concurrent tells/s':>20}")
    for store, m in result["medians"].items():
        ratio = result["ratios_to_sqlite"].get(store)
        note = "" if ratio is None else "  (x " + " / ".join(f"{v:.2f}" for v in ratio.values()) + " of sqlite)"
        print(f"{store:<22}{m['single_tells_per_s']:>16,.0f}{m['batch_facts_per_s']:>18,.0f}"
              f"{m['concurrent_tells_per_s']:>20,.0f}{note}")
    for store, seconds in result["verify_s"].items():
        print(f"verify of {args.verify:,} entries in {store}: {seconds:.2f} s")


if __name__ == "__main__":
    main()
