"""Audit-trail benchmark: the cost of Merkle leaves and checkpoints, and offline verification.

Run as ``python -m bench.audit [--entries N] [--json]``.

What is measured, in one run
----------------------------
1. **Durable tell throughput** as ``bench.core`` measures it (a temporary data
   directory, sequential ``kb.tell`` calls, fsync before acknowledge):
   single-fact tells/s and facts/s in 100-fact tells, for
   (a) *audited*: the journal as shipped - canonical entry bytes and leaf hash
   per entry, the tree's right edge, and signed checkpoints (every 1000
   entries, plus the one at close);
   (b) *plain*: the journal of the core issue - the same rows without leaf
   hashes, frontier or checkpoints (the bench swaps the journal's append for
   that one; no switch in the product turns the trail off).
   Ratios are audited / plain (target >= 0.8).
2. **verify of N entries** (default 1,000,000): a journal of N single-fact
   tell entries is written directly through ``tracekb.kb.trail.journal`` (with a checkpoint
   every 1000 entries), then ``tracekb.kb.trail.audit.verify_store`` is timed, and the
   ``tracekb verify`` command as a whole process (target <= 10 s).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from bench.core import bench_durable_tells, log

TARGET_RATIO = 0.8
TARGET_VERIFY_S = 10.0


def plain_append(journal: Any) -> Any:
    """The core issue's append: one INSERT per entry, no leaf hash, no tree."""

    def append(entries: Any) -> None:
        rows = [(e.seq, e.time, e.row()[2], e.actor, e.role, e.op, e.reason, e.query, e.changes) for e in entries]
        with journal._lock:
            journal.store._db.execute("BEGIN IMMEDIATE")
            journal.store._db.executemany("INSERT INTO tx (seq, time, utc, actor, role, op, reason, query, changes) "
                                          "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)", rows)
            journal.store._db.execute("COMMIT")

    return append


def durable_tells(tmp: Path, audited: bool, single: int, batched: int, batch_size: int = 100) -> dict[str, Any]:
    """bench.core's durable tells, with the audit trail or with the core issue's plain journal."""

    def plain(kb: Any) -> None:
        kb._stopping.set()
        kb._checkpoint_timer.join()
        kb._checkpoints = None
        kb._journal.append = plain_append(kb._journal)

    return bench_durable_tells(tmp, single, batched, batch_size, prepare=None if audited else plain)


def build_journal(data: Path, n: int, every: int = 1000, store: str | None = None) -> None:
    """n single-fact tell entries written straight through tracekb.kb.trail.journal, checkpointed every
    `every`; into the PostgreSQL database `store` when given (bench.store)."""
    from tracekb.kb.trail.checkpoints import Checkpoints
    from tracekb.kb.trail.journal import Entry, Journal, open_store

    data.mkdir(parents=True)
    journal = Journal(open_store(data, store))
    checkpoints = Checkpoints(data, every=every, notes=journal.store.notes)
    try:
        t0 = 1_797_000_000.0
        for start in range(0, n, every):
            journal.append([
                Entry(seq, round(t0 + seq * 1e-3, 6), "robot-1", "project", None,
                      f"triple(tracebot:canister_{seq}, tracebot:hasColor, \"white\")",
                      f"[add(pos,'http://www.semanticweb.org/smile/ontologies/2022/2/TraceBot#canister_{seq}',"
                      f"'http://www.semanticweb.org/smile/ontologies/2022/2/TraceBot#hasColor',\"white\",0.0,1.0Inf)]",
                      "controller")
                for seq in range(start + 1, min(start + every, n) + 1)])
            checkpoints.write(*journal.tree_head())
    finally:
        journal.close()


def bench_verify(tmp: Path, n: int) -> dict[str, Any]:
    from tracekb.kb.trail import audit

    data = Path(tempfile.mkdtemp(prefix="tracekb-verify-", dir=tmp)) / "data"
    try:
        start = time.perf_counter()
        build_journal(data, n)
        build_s = time.perf_counter() - start
        start = time.perf_counter()
        report = audit.verify_store(data)
        verify_s = time.perf_counter() - start
        if not report.ok or report.size != n:
            raise SystemExit(f"bench: verify of the generated journal failed: {report.summary()}")
        start = time.perf_counter()
        done = subprocess.run([str(Path(sys.executable).with_name("tracekb")), "verify", "--data", str(data)],
                              capture_output=True, text=True)
        command_s = time.perf_counter() - start
        if done.returncode != 0:
            raise SystemExit(f"bench: tracekb verify failed: {done.stderr.strip()}")
        journal_bytes = (data / "journal.sqlite").stat().st_size
    finally:
        shutil.rmtree(data.parent, ignore_errors=True)
    return {"entries": n, "build_s": round(build_s, 2), "verify_s": round(verify_s, 2),
            "command_s": round(command_s, 2), "journal_mb": round(journal_bytes / 2**20, 1),
            "checkpoints": report.checkpoints}


def run(n: int, tmp: Path, single: int, batched: int) -> dict[str, Any]:
    result: dict[str, Any] = {"python": sys.version.split()[0]}
    # Alternate the two so drift in the machine's load hits both alike.
    runs: dict[str, list[dict[str, Any]]] = {"audited": [], "plain": []}
    for _ in range(2):
        for name in ("plain", "audited"):
            log(f"durable tells, {name}")
            runs[name].append(durable_tells(tmp, name == "audited", single, batched))
    for name, measured in runs.items():
        result[name] = {key: max(m[key] for m in measured) for key in measured[0]}
    result["ratios"] = {key: round(result["audited"][key] / result["plain"][key], 3)
                        for key in ("single_tells_per_s", "batch_facts_per_s")}
    log(f"verify: building a journal of {n:,} entries")
    result["verify"] = bench_verify(tmp, n)
    result["targets"] = {
        "single_tells_ratio": {"value": result["ratios"]["single_tells_per_s"], "target": f">= {TARGET_RATIO}",
                               "met": result["ratios"]["single_tells_per_s"] >= TARGET_RATIO},
        "batch_facts_ratio": {"value": result["ratios"]["batch_facts_per_s"], "target": f">= {TARGET_RATIO}",
                              "met": result["ratios"]["batch_facts_per_s"] >= TARGET_RATIO},
        "verify_s": {"value": result["verify"]["verify_s"], "target": f"<= {TARGET_VERIFY_S}",
                     "met": result["verify"]["verify_s"] <= TARGET_VERIFY_S},
    }
    return result


def print_table(r: dict[str, Any]) -> None:
    a, p, ratio = r["audited"], r["plain"], r["ratios"]
    print(f"TraceKB audit-trail benchmark, python {r['python']} (best of 2 alternating runs each)")
    print(f"\n{'durable tells':<40}{'audited':>12}{'plain':>12}{'audited/plain':>16}")
    print(f"{'single-fact tells/s':<40}{a['single_tells_per_s']:>12,.0f}{p['single_tells_per_s']:>12,.0f}"
          f"{ratio['single_tells_per_s']:>16.3f}")
    print(f"{'facts/s in 100-fact tells':<40}{a['batch_facts_per_s']:>12,.0f}{p['batch_facts_per_s']:>12,.0f}"
          f"{ratio['batch_facts_per_s']:>16.3f}")
    print(f"{'checkpoints written':<40}{a['checkpoints']:>12}{p['checkpoints']:>12}")
    v = r["verify"]
    print(f"\nverify of {v['entries']:,} entries ({v['journal_mb']} MB journal, {v['checkpoints']} checkpoints): "
          f"{v['verify_s']} s in tracekb.kb.trail.audit.verify_store, {v['command_s']} s for the tracekb verify process "
          f"({v['verify_s'] / TARGET_VERIFY_S:.2f} of the 10 s budget); journal built in {v['build_s']} s")
    print(f"\n{'target':<28}{'value':>10}  {'target':<10}met")
    for name, t in r["targets"].items():
        print(f"{name:<28}{t['value']:>10}  {t['target']:<10}{'yes' if t['met'] else 'NO'}")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m bench.audit", description=__doc__.split("\n\n")[0])
    parser.add_argument("--entries", type=int, default=1_000_000, help="journal size for verify (default 1000000)")
    parser.add_argument("--single", type=int, default=2000, help="single-fact tells per run (default 2000)")
    parser.add_argument("--batched", type=int, default=200, help="100-fact tells per run (default 200)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--tmpdir", type=Path, default=Path(tempfile.gettempdir()))
    args = parser.parse_args(argv)
    result = run(args.entries, args.tmpdir, args.single, args.batched)
    print(json.dumps(result) if args.json else "", end="\n" if args.json else "")
    if not args.json:
        print_table(result)


if __name__ == "__main__":
    main()
