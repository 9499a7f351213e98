"""Reasoning benchmark: verification questions over SOMA + DUL + TraceBot.

`python -m bench.rules [--json]` measures, in one run, with SOMA.owl, DUL.owl and
TraceBotOntology.owl from ../shared/ontologies/external plus the project's own process
ontology and rule base (ontology/, rules/, as `tracekb serve` loads them):

- cold start: a new data directory, SOMA.owl + DUL.owl + TraceBotOntology.owl
  parsed, compiled and journaled (a fresh process, an empty compile cache);
- new store, compiled: another new data directory, the compiled ontologies
  read from the compile cache (kb.rdf) and journaled;
- warm start: the same data directory opened again (snapshot, ontologies
  recognised by digest; a fresh process);
- `is_feasible/1` of the report's grasp action (true) and of an action whose
  fluent is missing (unknown), and `is_successful/1` of a clamp-closing step whose
  verification was told true, told false, or not told (unknown), with 10,000 other
  facts told: p50/p99 through the Python API.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

EXTERNAL = Path(__file__).resolve().parents[2] / "shared" / "ontologies" / "external"
PROJECT = Path(__file__).resolve().parents[1]
ONTOLOGIES = [EXTERNAL / "soma" / "DUL.owl", EXTERNAL / "soma" / "SOMA.owl",
              EXTERNAL / "tracebot-naivphys4rp" / "TraceBotOntology.owl",
              PROJECT / "ontology" / "tracebot-process.ttl"]
RULES = [PROJECT / "rules" / "tracebot-process.swrl"]
SCENARIO = [
    "[has_type(tracebot:scn1FrG_Canister, tracebot:'Canister'),"
    " triple(tracebot:scn1FrG_Canister, tracebot:is_graspable, 'true'^^xsd:boolean),"
    " triple(tracebot:scn1FrG_Canister, tracebot:has_param_id, 0)]",
    "[triple(tracebot:scn1FrG_Fluent, tracebot:about, tracebot:scn1FrG_Canister),"
    " closed(triple(tracebot:scn1FrG_Fluent, tracebot:about, _)),"
    " triple(tracebot:scn1FrG_Fluent, tracebot:has_fluent_type, \"Free_graspable\"),"
    " triple(tracebot:scn1FrG_Fluent, tracebot:has_truth_value, 'true'^^xsd:boolean)]",
    "[has_type(tracebot:'CurrentState', tracebot:'State'),"
    " triple(tracebot:'CurrentState', tracebot:has_fluent, tracebot:scn1FrG_Fluent)]",
    "[has_type(tracebot:scn1FrG_Grab, tracebot:'Grab'),"
    " triple(tracebot:scn1FrG_Grab, tracebot:has_parameter, tracebot:scn1FrG_Canister)]",
    "[has_type(tracebot:lonely_Grab, tracebot:'Grab'),"
    " triple(tracebot:lonely_Grab, tracebot:has_parameter, tracebot:lonely_Canister)]",
]
# A clamp-closing step per outcome, each with its (closed) verification link; `None` = not reported.
CLAMPS = {"true": "true", "false": "false", "unknown": None}
CLAMP_SCENARIO = [
    f"[has_type(tracebot:clamp_{name}, tracebot:'CloseClamp'),"
    f" has_type(tracebot:click_{name}, tracebot:'DetectClampClosure'),"
    f" triple(tracebot:clamp_{name}, tracebot:isVerifiedBy, tracebot:click_{name}),"
    f" closed(triple(tracebot:clamp_{name}, tracebot:isVerifiedBy, _))"
    + ("" if result is None else
       f", triple(tracebot:click_{name}, tracebot:hasVerificationResult, '{result}'^^xsd:boolean),"
       f" triple(tracebot:click_{name}, tracebot:hasVerificationScore, 0.93)")
    + "]"
    for name, result in CLAMPS.items()
]
OPEN = """
import sys, time
t = time.perf_counter()
from kb import KnowledgeBase
kb = KnowledgeBase(data_dir=sys.argv[1], ontologies=sys.argv[2:-1], rules=sys.argv[-1:])
print(time.perf_counter() - t)
kb.close()
"""


def timed_open(data: Path, cache: Path) -> float:
    env = {**os.environ, "TRACEKB_CACHE_DIR": str(cache)}
    out = subprocess.run([sys.executable, "-c", OPEN, str(data), *map(str, ONTOLOGIES), *map(str, RULES)],
                         capture_output=True, text=True, check=True, env=env).stdout
    return round(float(out.strip().splitlines()[-1]), 3)


def latency(kb: Any, query: str, truth: str, n: int) -> dict[str, float]:
    assert kb.ask(query)["truth"] == truth, (query, kb.ask(query))
    for _ in range(20):
        kb.ask(query)
    times = []
    for _ in range(n):
        t = time.perf_counter_ns()
        kb.ask(query)
        times.append((time.perf_counter_ns() - t) / 1000)
    times.sort()
    return {"p50_us": round(statistics.median(times), 1), "p99_us": round(times[int(n * 0.99) - 1], 1)}


def run(n: int) -> dict[str, Any]:
    from kb import KnowledgeBase

    with tempfile.TemporaryDirectory() as tmp:
        data, cache = Path(tmp) / "data", Path(tmp) / "cache"
        cold = timed_open(data, cache)
        compiled = timed_open(Path(tmp) / "data2", cache)
        warm = timed_open(data, cache)
        with KnowledgeBase(data_dir=data, ontologies=ONTOLOGIES, rules=RULES) as kb:
            for start in range(0, 10_000, 1000):
                kb.tell("[" + ",".join(f"triple(other{i}, p, o{i})" for i in range(start, start + 1000)) + "]")
            for told in SCENARIO + CLAMP_SCENARIO:
                kb.tell(told)
            result = {
                "cold_start_s": cold,
                "compiled_start_s": compiled,
                "warm_start_s": warm,
                "feasible_true": latency(kb, "is_feasible(tracebot:scn1FrG_Grab)", "true", n),
                "feasible_unknown": latency(kb, "is_feasible(tracebot:lonely_Grab)", "unknown", max(20, n // 20)),
                **{f"successful_{name}": latency(kb, f"is_successful(tracebot:clamp_{name})", name, max(20, n // 5))
                   for name in CLAMPS},
            }
    return result


def report(r: dict[str, Any]) -> str:
    return "\n".join([
        "TraceKB reasoning benchmark: SOMA + DUL + TraceBotOntology.owl + the process ontology and rules,"
        " 10,000 other facts",
        f"cold start (parse, compile, journal)   {r['cold_start_s']:8.3f} s   target <= 2 s",
        f"new store, compile cache (journal)     {r['compiled_start_s']:8.3f} s",
        f"warm start (snapshot, digests known)   {r['warm_start_s']:8.3f} s   target <= 0.5 s",
        f"is_feasible, true     p50 {r['feasible_true']['p50_us']:9.1f} µs  p99 {r['feasible_true']['p99_us']:9.1f} µs"
        "   target p50 <= 1 ms",
        f"is_feasible, unknown  p50 {r['feasible_unknown']['p50_us']:9.1f} µs  p99 {r['feasible_unknown']['p99_us']:9.1f} µs"
        "   target p50 <= 1 ms",
        *(f"is_successful, {name:<8}p50 {r['successful_' + name]['p50_us']:9.1f} µs"
          f"  p99 {r['successful_' + name]['p99_us']:9.1f} µs   target p50 <= 1 ms" for name in CLAMPS),
    ])


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m bench.rules", description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=1000)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    missing = [str(p) for p in ONTOLOGIES + RULES if not p.is_file()]
    if missing:
        sys.exit(f"bench.rules: ontologies not found: {', '.join(missing)}")
    result = run(args.iterations)
    print(json.dumps(result) if args.json else report(result))


if __name__ == "__main__":
    main()
