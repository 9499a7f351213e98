"""Archive benchmark: resident memory and start-up with closed episodes archived or all in memory,
and the two ways to read an archived episode.

Run as ``python -m bench.archive [--episodes 20,80,320] [--actions 50] [--open 3] [--json]``.

Data: synthetic NEEMs in the shape `tracekb.client.neem` tells them (an episode with its own
world state and a fluent; per action its task, a parameter, its interval, an outcome, a
verification every fifth action with evidence), ``--actions`` actions an episode, on one
SQLite data directory per history size; ``--open`` episodes stay open (the working set), the
rest have ended.  Each history is copied: one copy keeps everything in memory, the other
archives every ended episode (``kb.archive()``); both are closed (a snapshot each).

Measured, each start in a fresh process (so resident memory is the process's own):

- **start-up**: seconds to open the data directory (snapshot load and journal replay after it)
  and the **resident memory** it adds (VmRSS after the open minus before), with the number of
  records in memory, for each history size: all in memory beside archived;
- **reading an archived episode** (the largest history), the choice of the decision record
  (each archived read is first checked equal to the all-in-memory one):
  ``GET /neems/{id}``'s read (`episodes.facts` and `episodes.tree`) of an episode in memory,
  of an archived one loaded on demand (cold: its rows read from the facts table and loaded;
  warm: in the cache), and the SQL a push-down would issue for the same read: one indexed
  lookup per owned node for its facts and one per event and owned property for the tree
  walk (a lower bound: the sub-class and sub-property closure and the participants' facts,
  which a push-down would also need, are left out); an ask as of a time that names the
  episode, in memory, cold and warm; and the list of episodes (`GET /neems`), whose archived
  entries come from the `archives` table, and again once a fact is told about one archived
  episode (its entry then computed with it loaded).  Medians of ``--rounds``.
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

from tracekb.client import neem
from tracekb.client.values import atom

#: Episodes take place after now, so the archive timer leaves them to the explicit `archive`.
FUTURE = 2_000_000_000.0

WORLD = ("kb_project([has_type(tracebot:canister_1, tracebot:'Canister'), has_type(tracebot:pump_1, "
         "tracebot:'Pump'), triple(tracebot:pump_1, tracebot:hasSerial, \"P-11\")])")


def episode_tells(n: int, actions: int, begin: float, ended: bool) -> list[str]:
    """The tells of one synthetic episode, ten actions a tell."""
    e, s = neem.mint("Episode"), neem.mint("WorldState")
    tells = [neem.episode_start(e, f"run-{n}", begin, s, {"batch": f"B-{n}"}),
             neem.fluent_change(s, "Free_graspable", "tracebot:canister_1", True, begin)]
    facts: list[str] = []
    for i in range(actions):
        a, t, p = neem.mint("Grasping"), neem.mint("Grasping"), neem.mint("Parameter")
        at = begin + i
        facts += neem.action_facts(a, t, "soma:Grasping", e, f"grasp {i}", ["tracebot:canister_1"],
                                   [(p, "force", 3.0 + i)])
        facts += [f"event_interval({atom(a)}, {at!r}, {at + 0.5!r})", f"action_succeeded({atom(a)})"]
        if i % 5 == 4:
            v, vt = neem.mint("Verify"), neem.mint("Checking")
            facts += neem.action_facts(v, vt, "tracebot:Checking", a, "check", ["tracebot:canister_1"], [],
                                       extra_types=("tracebot:Verify",))
            facts += [f"triple({atom(v)}, tracebot:hasVerificationResult, true)",
                      f"triple({atom(v)}, tracebot:hasEvidence, \"sha256:{'b' * 64}\")"]
        if i % 10 == 9:
            tells.append(neem.project(facts))
            facts = []
    if facts:
        tells.append(neem.project(facts))
    if ended:
        tells.append(neem.episode_end(e, begin + actions + 1))
    return tells


def build(data: Path, episodes: int, actions: int, open_: int) -> list[str]:
    """A data directory with `episodes` ended episodes and `open_` open ones; the ended IRIs."""
    from tracekb.kb import KnowledgeBase
    from tracekb.kb.neem.episodes import list_episodes

    with KnowledgeBase(data, checkpoint_every=100_000) as kb:
        kb.tell(WORLD)
        for n in range(episodes + open_):
            for text in episode_tells(n, actions, FUTURE + n * 10_000, n < episodes):
                kb.tell(text)
        return [e["iri"] for e in list_episodes(kb) if e["end"] is not None]


def archive(data: Path) -> int:
    from tracekb.kb import KnowledgeBase

    with KnowledgeBase(data, archive_after=0, checkpoint_every=100_000) as kb:
        return kb.archive(FUTURE * 2)


def rss() -> int:
    """This process's resident bytes."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    return 0


def measure_start(data: Path) -> dict[str, Any]:
    """In this (fresh) process: open the data directory; seconds, resident bytes added, records."""
    from tracekb.kb import KnowledgeBase
    from tracekb.kb.engine.bridge import PrologBridge

    PrologBridge()  # libswipl loaded before the baseline, as in every start
    before = rss()
    started = time.perf_counter()
    kb = KnowledgeBase(data, checkpoint_every=100_000)
    seconds = time.perf_counter() - started
    added = rss() - before
    stats = kb.statistics()
    kb.close()
    return {"seconds": seconds, "rss": added, "records": stats["current_facts"] + stats["ended"],
            "archived_episodes": stats["archived_episodes"]}


def measure_reads(memory: Path, archived: Path, iri: str, others: list[str], rounds: int) -> dict[str, Any]:
    """The read of one episode, in memory and archived (cold, warm), and the SQL of a push-down."""
    from tracekb.kb import KnowledgeBase
    from tracekb.kb.neem import episodes
    from tracekb.kb.trail import archive_table

    out: dict[str, list[float]] = {"memory": [], "cold": [], "warm": [], "push-down SQL": [],
                                   "ask memory": [], "ask cold": [], "ask warm": [],
                                   "list memory": [], "list archived": [], "list one changed": []}
    question = f"has_subevent({atom(iri)}, A), executes_task(A, T), instance_of(T, soma:'Grasping')"

    def read(kb: KnowledgeBase) -> Any:
        return episodes.tree(episodes.facts(kb, iri))

    def timed(name: str, fn: Any) -> Any:
        t = time.perf_counter()
        value = fn()
        out[name].append(time.perf_counter() - t)
        return value

    with KnowledgeBase(memory, checkpoint_every=100_000) as kb:
        expected = read(kb)
        as_of = time.time()
        answer = kb.ask(question, limit=1000, as_of=as_of)
        listed = episodes.list_episodes(kb)
        for _ in range(rounds):
            timed("memory", lambda: read(kb))
            timed("ask memory", lambda: kb.ask(question, limit=1000, as_of=as_of))
            timed("list memory", lambda: episodes.list_episodes(kb))
    with KnowledgeBase(archived, checkpoint_every=100_000, archive_cache=1) as kb:
        assert read(kb) == expected, "an archived read differs from the all-in-memory one"
        assert kb.ask(question, limit=1000, as_of=as_of) == answer, "an archived ask differs"
        assert episodes.list_episodes(kb) == listed, "the archived list differs"
        store = kb._journal.store
        for r in range(rounds):
            episodes.facts(kb, others[r % len(others)])  # evicts `iri` (a cache of one)
            timed("cold", lambda: read(kb))
            timed("warm", lambda: read(kb))
            episodes.facts(kb, others[r % len(others)])
            timed("ask cold", lambda: kb.ask(question, limit=1000, as_of=as_of))
            timed("ask warm", lambda: kb.ask(question, limit=1000, as_of=as_of))
            timed("list archived", lambda: episodes.list_episodes(kb))
        # A fact told about the archived episode since: the list computes its entry (loading it,
        # cold: the cache of one holds another), the others' stay rows of `archives`.
        kb.tell(f"kb_project(triple({atom(iri)}, tracebot:hasNote, \"reviewed later\"))")
        for r in range(rounds):
            kb.tell(f"kb_project(triple(tracebot:bench_node_{r}, tracebot:hasNote, \"new\"))")  # a new node to look up
            episodes.facts(kb, others[r % len(others)])
            timed("list one changed", lambda: episodes.list_episodes(kb))
        rows = archive_table.rows(store, iri)
        nodes = sorted({r[0] for r in rows})
        events = sorted({r[0] for r in rows if r[1].endswith("#hasConstituent")} | {iri})
        owned = 6  # kb_neem:owned_property/1
        for _ in range(rounds):
            t = time.perf_counter()
            for s in nodes:
                list(store.query("SELECT s, p, o, o_iri, kind, valid_since, valid_until, told, ended FROM facts "
                                 "WHERE s = ?", (s,)))
            for s in events:
                for k in range(owned):
                    list(store.query("SELECT o FROM facts WHERE s = ? AND p = ?", (s, f"p{k}")))
            out["push-down SQL"].append(time.perf_counter() - t)
    medians = {k: statistics.median(v) for k, v in out.items()}
    return {"seconds": medians, "rows": len(rows), "nodes": len(nodes), "events": len(events)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", default="20,80,320", help="history sizes: ended episodes (comma-separated)")
    parser.add_argument("--actions", type=int, default=50)
    parser.add_argument("--open", type=int, default=3, help="episodes left open: the working set")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--measure-start", metavar="DIR", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.measure_start:
        print(json.dumps(measure_start(Path(args.measure_start))))
        return 0
    results: dict[str, Any] = {"actions": args.actions, "open": args.open, "starts": []}
    root = Path(tempfile.mkdtemp(prefix="tracekb-bench-archive-"))
    try:
        last = None
        for n in (int(x) for x in args.episodes.split(",")):
            memory, archived = root / f"memory-{n}", root / f"archived-{n}"
            ended = build(memory, n, args.actions, args.open)
            shutil.copytree(memory, archived)
            count = archive(archived)
            assert count == n, (count, n)
            row = {"episodes": n}
            for name, data in (("memory", memory), ("archived", archived)):
                done = subprocess.run([sys.executable, "-m", "bench.archive", "--measure-start", str(data)],
                                      capture_output=True, text=True, check=True)
                row[name] = json.loads(done.stdout.strip().splitlines()[-1])
            results["starts"].append(row)
            if not args.json:
                m, a = row["memory"], row["archived"]
                print(f"{n:5d} ended episodes: start {m['seconds']:.2f} s all in memory, {a['seconds']:.2f} s "
                      f"archived ({a['seconds'] / m['seconds']:.2f}x); resident +{m['rss'] / 1e6:.1f} MB vs "
                      f"+{a['rss'] / 1e6:.1f} MB; records {m['records']} vs {a['records']}", flush=True)
            last = (memory, archived, ended)
        assert last is not None
        memory, archived, ended = last
        reads = measure_reads(memory, archived, ended[len(ended) // 2], ended[:3], args.rounds)
        results["reads"] = reads
        if not args.json:
            s = reads["seconds"]
            print(f"read of one episode ({reads['rows']} rows, {reads['nodes']} nodes): in memory "
                  f"{s['memory'] * 1e3:.1f} ms; archived cold {s['cold'] * 1e3:.1f} ms "
                  f"({s['cold'] / s['memory']:.2f}x), warm {s['warm'] * 1e3:.1f} ms "
                  f"({s['warm'] / s['memory']:.2f}x); push-down SQL alone {s['push-down SQL'] * 1e3:.1f} ms "
                  f"({s['push-down SQL'] / s['memory']:.2f}x)")
            print(f"ask as of a time naming the episode: in memory {s['ask memory'] * 1e3:.1f} ms; archived cold "
                  f"{s['ask cold'] * 1e3:.1f} ms ({s['ask cold'] / s['ask memory']:.2f}x), warm "
                  f"{s['ask warm'] * 1e3:.1f} ms ({s['ask warm'] / s['ask memory']:.2f}x)")
            print(f"GET /neems's list: in memory {s['list memory'] * 1e3:.1f} ms, archived "
                  f"{s['list archived'] * 1e3:.1f} ms ({s['list archived'] / s['list memory']:.2f}x), archived with "
                  f"one told about since {s['list one changed'] * 1e3:.1f} ms "
                  f"({s['list one changed'] / s['list memory']:.2f}x)")
        else:
            print(json.dumps(results, indent=1))
    finally:
        shutil.rmtree(root, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
