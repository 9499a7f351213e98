"""Export benchmark: a 10k-action NEEM to every format (target: at most 5 s each).

`python -m bench.export [--actions N] [--per-tell K] [--json]` records an episode of N actions
(default 10,000; every tenth a verification with an evidence digest, every seventh a failure)
into a journaled knowledge base on a temporary data directory, K actions per tell (default
20, so the episode has N/K*2 journal entries to prove), and times `tracekb.kb.neem.exports.export` for each
format: the facts read out of the store, the audit bundle (a fresh signed checkpoint and an
inclusion proof per entry), and writing the format with its export signature; and times
`tracekb.kb.neem.exports.verify_file` on each export (proofs, content digest, signature). Alongside, the
named alternative for the RDF formats: building an rdflib graph of the same facts and
serialising it as Turtle.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from tracekb.client import neem
from tracekb.kb import KnowledgeBase
from tracekb.kb.neem import episodes, exports

TARGET_S = 5.0


def _body(query: str) -> str:
    """The facts of a `kb_project([...])` tell, to batch several in one."""
    return query[len("kb_project(["):-2]


def record(kb: KnowledgeBase, actions: int, per_tell: int) -> str:
    """Records the episode; returns its id."""
    e = neem.mint("Episode")
    t0 = 1_700_000_000.0
    kb.tell(neem.episode_start(e, "bench", t0))
    starts: list[str] = []
    ends: list[str] = []

    def flush() -> None:
        for batch in (starts, ends):  # an action's end after its start, as a robot tells them
            if batch:
                kb.tell("kb_project([" + ", ".join(batch) + "])", actor="robot-1")
                batch.clear()

    for i in range(actions):
        begin = t0 + i
        if i % 10 == 9:
            starts.append(_body(neem.verification(
                neem.mint("Action"), neem.mint("VerificationTask"), "tracebot:VerificationTask", e,
                "check", i % 20 != 9, 0.9, [f"sha256:{i:064x}"], ["canister_1"], [], begin, begin + 0.5)))
        else:
            a = neem.mint("Action")
            starts.append(_body(neem.action_start(a, neem.mint("Grasping"), "tracebot:Grasping", e, "grasp",
                                                  ["canister_1"], [(neem.mint("Parameter"), "force", 3.0)], begin)))
            ends.append(_body(neem.action_end(a, [], begin + 0.8, "ValueError: slipped" if i % 7 == 6 else None)))
        if len(starts) >= per_tell:
            flush()
    flush()
    kb.tell(neem.episode_end(e, t0 + actions + 1))
    return episodes.episode_id(e)


def rdflib_turtle(data: episodes.EpisodeFacts) -> int:
    """The alternative: an rdflib graph of the facts, serialised as Turtle; bytes written."""
    from rdflib import Graph, Literal, URIRef
    from rdflib.namespace import XSD

    def term(value: Any) -> Any:
        if isinstance(value, dict):
            if "@id" in value:
                return URIRef(value["@id"])
            return Literal(value["@value"], datatype=URIRef(value["@type"]))
        if isinstance(value, float):
            return Literal(value, datatype=XSD.double)
        return Literal(value)

    g = Graph()
    g.addN((URIRef(s), URIRef(p), term(o), g) for s, p, o, _, _ in data.facts)
    return len(g.serialize(format="turtle").encode())


def timed(fn: Any, *args: Any) -> tuple[Any, float]:
    t = time.perf_counter()
    out = fn(*args)
    return out, time.perf_counter() - t


def run(actions: int, per_tell: int) -> dict[str, Any]:
    with tempfile.TemporaryDirectory(prefix="tracekb-bench-export-") as tmp:
        kb = KnowledgeBase(data_dir=tmp)
        try:
            _, record_s = timed(record, kb, actions, per_tell)
            id = episodes.list_episodes(kb)[0]["id"]
            data, facts_s = timed(episodes.facts, kb, episodes.resolve(kb, id))
            bundle, bundle_s = timed(episodes.audit_bundle, kb, data)
            result: dict[str, Any] = {
                "actions": actions, "facts": len(data.facts), "journal_entries": kb.tx,
                "bundle_entries": len(bundle["entries"]), "record_s": record_s, "facts_s": facts_s,
                "bundle_s": bundle_s, "formats": {},
            }
            for fmt in exports.FORMATS:
                done, seconds = timed(exports.export, kb, id, fmt)
                path = Path(tmp) / done.filename
                path.write_bytes(done.content)
                (_, problems), verify_s = timed(exports.verify_file, path)
                assert not problems, problems
                result["formats"][fmt] = {"seconds": seconds, "bytes": len(done.content), "verify_s": verify_s}
            size, seconds = timed(rdflib_turtle, data)
            result["rdflib_turtle"] = {"seconds": seconds, "bytes": size}
        finally:
            kb.close()
    return result


def report(r: dict[str, Any]) -> str:
    lines = [f"NEEM of {r['actions']:,} actions: {r['facts']:,} facts, {r['journal_entries']:,} journal entries "
             f"({r['bundle_entries']:,} in its audit bundle); recorded in {r['record_s']:.1f} s",
             f"  parts of every export: facts out of the store {r['facts_s']:.2f} s, audit bundle {r['bundle_s']:.2f} s",
             f"  {'format':<10} {'seconds':>8} {'MB':>8}  target <= {TARGET_S:.0f} s  verify s"]
    for fmt, f in r["formats"].items():
        ok = "ok    " if f["seconds"] <= TARGET_S else "MISSED"
        lines.append(f"  {fmt:<10} {f['seconds']:>8.2f} {f['bytes'] / 1e6:>8.1f}  {ok}{f['verify_s']:>17.2f}")
    alt, ours = r["rdflib_turtle"], r["formats"]["turtle"]
    writing = max(ours["seconds"] - r["facts_s"] - r["bundle_s"], 1e-9)
    lines.append(f"  alternative: rdflib graph + Turtle serialiser {alt['seconds']:.2f} s for the writing alone, "
                 f"vs {writing:.2f} s here ({alt['seconds'] / writing:.0f}x)")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m bench.export", description=__doc__.splitlines()[0])
    parser.add_argument("--actions", type=int, default=10_000)
    parser.add_argument("--per-tell", type=int, default=20, help="actions per tell (default 20)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    result = run(args.actions, args.per_tell)
    print(json.dumps(result) if args.json else report(result))
    sys.stdout.flush()


if __name__ == "__main__":
    main()
