"""Reasoning benchmark: verification questions over SOMA + DUL + TraceBot.

`python -m bench.rules [--json]` measures, in one run, with SOMA.owl, DUL.owl and
TraceBotOntology.owl from ../shared/ontologies/external plus the project's own process
ontology and rule base (ontology/, rules/, as `tracekb serve` loads them):

- cold start: a new data directory, SOMA.owl + DUL.owl + TraceBotOntology.owl
  parsed, compiled and journaled (a fresh process, an empty compile cache);
- new store, compiled: another new data directory, the compiled ontologies
  read from the compile cache (tracekb.kb.owl.rdf) and journaled;
- warm start: the same data directory opened again (snapshot, ontologies
  recognised by digest; a fresh process);
- `is_feasible/1` of the report's grasp action (true) and of an action whose
  fluent is missing (unknown), and `is_successful/1` of a clamp-closing step whose
  verification was told true, told false, or not told (unknown), with 10,000 other
  facts told: p50/p99 through the Python API;
- explanations of two undecided atoms, without one, focused (`explain: true`, the decisive
  atoms) and full (`explain: "all"`), p50/p99 and the number of entries, side by side: the
  report's section 6.4 dialogue (`is_successful` of an action nothing has typed, with a canister
  as its parameter) and the process rules' grasp (`is_feasible` of a plan step executing a
  `soma:Grasping`, a canister as its parameter, no fluent told);
- composed OWL property entailment (holds/3) over DUL + SOMA with two told links `a P b`,
  `b P c` per named object property and one path per property chain (the data of
  tests/test_owl_property_closure.py): p50/p99 of three ground asks that need the rules
  composed (the issue-16 examples: `c associatedWith a` over a sub-property's links, `c follows
  a` over `precedes` links, a chain's conclusion read through its inverse) with their truth, and
  the time to enumerate `holds(S, P, O)` for every object property.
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
# The report's section 6.4 dialogue (its second tell names the action the first one printed), and
# the process rules' grasp: a plan step executing a Grasping with a canister, no fluent told.
EXPLAINED_SCENARIO = [
    "[new_iri(Object, tracebot:'Canister'), is_object(Object), has_parameter(tracebot:'GraspingX1GH07', Object)]",
    "[has_type(tracebot:plan_canister, tracebot:'Canister'), has_type(tracebot:plan_grasp, tracebot:'PlanStep'),"
    " has_type(tracebot:plan_task, soma:'Grasping'), triple(tracebot:plan_grasp, dul:executesTask, tracebot:plan_task),"
    " triple(tracebot:plan_grasp, tracebot:has_parameter, tracebot:plan_canister)]",
]
EXPLAINED = {"dialogue": "is_successful(tracebot:'GraspingX1GH07')", "plan_grasp": "is_feasible(tracebot:plan_grasp)"}
EXPLAIN_MODES = {"none": False, "focused": True, "all": "all"}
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
from tracekb.kb import KnowledgeBase
kb = KnowledgeBase(data_dir=sys.argv[1], ontologies=sys.argv[2:-1], rules=sys.argv[-1:])
print(time.perf_counter() - t)
kb.close()
"""


def timed_open(data: Path, cache: Path) -> float:
    env = {**os.environ, "TRACEKB_CACHE_DIR": str(cache)}
    out = subprocess.run([sys.executable, "-c", OPEN, str(data), *map(str, ONTOLOGIES), *map(str, RULES)],
                         capture_output=True, text=True, check=True, env=env).stdout
    return round(float(out.strip().splitlines()[-1]), 3)


CLOSURE = "http://example.org/closure#"


def closure_links(ontology: Any) -> tuple[list[Any], list[tuple[Any, Any, Any]], list[tuple[Any, tuple[Any, ...]]]]:
    """The named object properties of an rdflib graph, sorted, the links told about them (`a P b`,
    `b P c` per property, individuals `p<n>_a` ...; a path `chain<n>_0 P1 chain<n>_1 ...` per
    property chain) and the chains."""
    from rdflib import OWL, RDF, BNode, URIRef
    from rdflib.collection import Collection

    properties = sorted(p for p in ontology.subjects(RDF.type, OWL.ObjectProperty) if isinstance(p, URIRef))
    links = []
    for n, p in enumerate(properties):
        a, b, c = (URIRef(f"{CLOSURE}p{n}_{x}") for x in "abc")
        links += [(a, p, b), (b, p, c)]
    chains = sorted((p, tuple(Collection(ontology, items)))
                    for p, items in ontology.subject_objects(OWL.propertyChainAxiom) if isinstance(p, URIRef))
    for n, (_, chain) in enumerate(chains):
        nodes = [URIRef(f"{CLOSURE}chain{n}_{i}") for i in range(len(chain) + 1)]
        for i, q in enumerate(chain):
            # A step `inverse(Q)` (a blank node, named differently in the KB) is told as a Q-link back.
            inverse = ontology.value(q, OWL.inverseOf) if isinstance(q, BNode) else None
            links.append((nodes[i], q, nodes[i + 1]) if inverse is None else (nodes[i + 1], inverse, nodes[i]))
    return properties, links, chains


def tell_links(kb: Any, links: list[tuple[Any, Any, Any]]) -> None:
    for start in range(0, len(links), 500):
        kb.tell("[" + ", ".join(f"triple('{s}', '{p}', '{o}')" for s, p, o in links[start:start + 500]) + "]")


def composed_entailment(kb: Any, n: int) -> dict[str, Any]:
    """The composed-entailment figures (see the module's docstring)."""
    import rdflib
    from rdflib import OWL

    ontology = rdflib.Graph()
    for path in ONTOLOGIES[:2]:
        ontology.parse(path)
    properties, links, chains = closure_links(ontology)
    tell_links(kb, links)
    index = {str(p): i for i, p in enumerate(properties)}
    dul = "http://www.ontologydesignpatterns.org/ont/dul/DUL.owl#"
    part = index[dul + "hasParticipant"]
    precedes = index[dul + "precedes"]
    chain, (head, steps) = next((i, c) for i, c in enumerate(chains) if ontology.value(c[0], OWL.inverseOf))
    inverse = ontology.value(head, OWL.inverseOf)
    asks = {
        "associated_with": f"holds('{CLOSURE}p{part}_c', '{dul}associatedWith', '{CLOSURE}p{part}_a')",
        "follows": f"holds('{CLOSURE}p{precedes}_c', '{dul}follows', '{CLOSURE}p{precedes}_a')",
        "chain_inverse": f"holds('{CLOSURE}chain{chain}_{len(steps)}', '{inverse}', '{CLOSURE}chain{chain}_0')",
    }
    result: dict[str, Any] = {name: {"truth": kb.ask(q)["truth"], **latency(kb, q, None, n)} for name, q in asks.items()}
    from tracekb.kb import Ask

    t = time.perf_counter()
    solutions, errors = 0, []
    for p in properties:
        reply = kb.ask_each([Ask(f"holds(S, '{p}', O)", limit=10000)])[0]
        if isinstance(reply, Exception):
            errors.append(f"{p}: {reply}")
        else:
            solutions += len(reply["solutions"])
    result["enumerate_s"] = round(time.perf_counter() - t, 3)
    result["enumerate_solutions"] = solutions
    result["enumerate_errors"] = errors
    result["properties"], result["links"] = len(properties), len(links)
    return result


def latency(kb: Any, query: str, truth: str | None, n: int, explain: bool | str = False) -> dict[str, float]:
    assert truth is None or kb.ask(query)["truth"] == truth, (query, kb.ask(query))
    for _ in range(20):
        kb.ask(query, explain=explain)
    times = []
    for _ in range(n):
        t = time.perf_counter_ns()
        kb.ask(query, explain=explain)
        times.append((time.perf_counter_ns() - t) / 1000)
    times.sort()
    return {"p50_us": round(statistics.median(times), 1), "p99_us": round(times[int(n * 0.99) - 1], 1)}


def explanations(kb: Any, n: int) -> dict[str, Any]:
    """The explanation figures (see the module's docstring), the modes timed in turns per atom."""
    result: dict[str, Any] = {}
    for name, query in EXPLAINED.items():
        result[name] = {}
        for mode, explain in EXPLAIN_MODES.items():
            entries = len(kb.ask(query, explain=explain).get("explanation", {}).get("because", []))
            result[name][mode] = {**latency(kb, query, "unknown", n, explain), "entries": entries}
    return result


def run(n: int) -> dict[str, Any]:
    from tracekb.kb import KnowledgeBase

    with tempfile.TemporaryDirectory() as tmp:
        data, cache = Path(tmp) / "data", Path(tmp) / "cache"
        cold = timed_open(data, cache)
        compiled = timed_open(Path(tmp) / "data2", cache)
        warm = timed_open(data, cache)
        with KnowledgeBase(data_dir=data, ontologies=ONTOLOGIES, rules=RULES) as kb:
            for start in range(0, 10_000, 1000):
                kb.tell("[" + ",".join(f"triple(other{i}, p, o{i})" for i in range(start, start + 1000)) + "]")
            for told in SCENARIO + CLAMP_SCENARIO + EXPLAINED_SCENARIO:
                kb.tell(told)
            result = {
                "cold_start_s": cold,
                "compiled_start_s": compiled,
                "warm_start_s": warm,
                "feasible_true": latency(kb, "is_feasible(tracebot:scn1FrG_Grab)", "true", n),
                "feasible_unknown": latency(kb, "is_feasible(tracebot:lonely_Grab)", "unknown", max(20, n // 20)),
                **{f"successful_{name}": latency(kb, f"is_successful(tracebot:clamp_{name})", name, max(20, n // 5))
                   for name in CLAMPS},
                "explain": explanations(kb, max(20, n // 5)),
                "composed": composed_entailment(kb, max(20, n // 5)),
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
        "explanations of an unknown atom, without / focused (explain: true) / full (explain: \"all\"):",
        *(f"  {name:<11}" + "  ".join(f"{mode} p50 {r['explain'][name][mode]['p50_us']:8.1f} µs"
                                      f" ({r['explain'][name][mode]['entries']} entries)" for mode in EXPLAIN_MODES)
          + f"   focused/full p50 {r['explain'][name]['focused']['p50_us'] / r['explain'][name]['all']['p50_us']:.2f}"
          for name in EXPLAINED),
        f"composed OWL property entailment, DUL + SOMA, {r['composed']['links']} links over"
        f" {r['composed']['properties']} object properties:",
        *(f"  holds/3 {name:<16}p50 {r['composed'][name]['p50_us']:9.1f} µs"
          f"  p99 {r['composed'][name]['p99_us']:9.1f} µs   {r['composed'][name]['truth']}"
          for name in ("associated_with", "follows", "chain_inverse")),
        f"  holds(S, P, O) for every property  {r['composed']['enumerate_s']:8.3f} s"
        f"   {r['composed']['enumerate_solutions']} solutions, {len(r['composed']['enumerate_errors'])} errors",
        *(f"    {e}" for e in r['composed']['enumerate_errors'][:3]),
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
