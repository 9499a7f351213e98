"""Core benchmark of TraceKB, measured in one run over the same generated data.

Run as ``python -m bench.core [--triples N] [--json]`` (``make bench``).  With
``--json`` exactly one JSON object is printed on stdout; progress messages go
to stderr either way.

What is measured
----------------
1. **Load**: N triples told to an in-memory ``KnowledgeBase`` in atomic tells
   of 1000 triples (facts/s).
2. **Ask latency** through the Python API (``kb.ask``), p50/p99 in µs over
   ``--iterations`` calls with random subjects (``time.perf_counter_ns``, after
   a warm-up, with the garbage collector paused as ``timeit`` does):
   (a) *ground*: ``triple(s, p0, o)`` that is stored, answer ``true``;
   (b) *subject pattern*: ``triple(s, p0, X)``, exactly 10 solutions.
   Each in three forms: full IRIs in the text (``ground``, ``subject``), prefixed
   names (``ex:s1``, the prefix ``ex`` declared by a loaded file: ``*_prefixed``),
   and a prepared ask with IRIs bound to its variables (``kb.prepare``,
   ``*_prepared``); and the ground ask of 100 texts asked over and over
   (``ground_repeated``, the engine's memo of compiled query texts).
   Query texts are built before timing; the texts of the first two forms are
   new in every round (``Rounds``), so that no round finds them in the memo.
3. **The same two queries** against pyoxigraph (in-memory ``Store``:
   ``quads_for_pattern`` and SPARQL ``ASK`` / ``SELECT`` via ``store.query``,
   with full IRIs, with ``PREFIX ex:`` and prefixed names, and with the IRIs
   given as ``substitutions`` of the variables)
   and rdflib (``Graph.triples``, SPARQL prepared with ``prepareQuery`` plus
   ``initBindings``, and unprepared query strings).  rdflib holds
   ``min(N, 200_000)`` triples (the first ones of the same layout, so every
   queried subject is complete); the field names say the size used.  Results
   are materialised (bound values read) for every engine.  Ratios are
   TraceKB p50 / alternative p50 (below 1 means TraceKB is faster).
   The three engines are loaded side by side and their queries take turns
   over ``--rounds`` rounds of ``--iterations`` calls each (p50/p99 over all
   rounds): this machine's speed drifts over minutes, and timed one after
   the other the engines met different spells of it.
4. **Durable tell throughput** in a temporary data directory (SQLite journal,
   fsync before acknowledge): single-fact tells/s and facts/s in 100-fact tells.
5. **Startup** with N journaled facts: a data directory is built with durable
   1000-fact tells and closed; its snapshot is deleted, then
   ``KnowledgeBase(data_dir)`` is timed in a fresh subprocess (journal replay;
   the engine writes a snapshot itself when it replays >= 200 000 changes, and
   that is part of the time).  The child then calls ``kb.snapshot()``/``close``
   and start-up from the snapshot is timed in further subprocesses (median).
   The journal files are warm in the page cache.
6. **Resident memory** per stored fact: in a subprocess, RSS (psutil) before
   opening the knowledge base vs. after telling the N facts, divided by N.

Data layout
-----------
All IRIs are under ``http://example.org/``.  Triple number t (0 <= t < N)
belongs to subject ``s{i}`` with i = t // 20 and slot m = t % 20:

- m < 10:  ``(s{i}, p0, o{10*i + m})`` -- every subject has exactly ten p0
  objects, so ``triple(s{i}, p0, X)`` has 10 solutions.  p0 carries half the
  data.
- m >= 10: ``(s{i}, p{1 + (10*i + m) % 99}, o{(7919 * (10*i + m)) % M})``
  with M = max(1, N // 2): ten further facts per subject over the other 99
  predicates (ten distinct ones per subject), with objects shared between
  subjects.

So there are N // 20 complete subjects, 100 predicates and about N // 2
objects; queries only pick complete subjects.  The triples are all distinct.
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import os
import random
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from tracekb.kb import KnowledgeBase

BASE = "http://example.org/"
PREDICATES = 100
OBJECTS_PER_SUBJECT = 10
TRIPLES_PER_SUBJECT = 20
TELL_CHUNK = 1000
RDFLIB_MAX_TRIPLES = 200_000
WARMUP = 200
PROJECT_ROOT = Path(__file__).resolve().parent.parent

Triple = tuple[int, int, int]

TARGETS: dict[str, tuple[str, str, float]] = {
    # key: (description, comparison, bound)
    "ground_p50_us": ("ground ask p50 (µs)", "<=", 50.0),
    "subject_p50_us": ("subject-pattern ask p50 (µs)", "<=", 100.0),
    "subject_vs_oxigraph_sparql": ("subject p50 / pyoxigraph SPARQL p50", "<=", 1.0),
    # Issue 21: at most 0.8x pyoxigraph's SPARQL, also as a new user writes the query.
    "ground_vs_oxigraph_sparql": ("ground p50 / pyoxigraph SPARQL ASK p50", "<=", 0.8),
    "subject_vs_oxigraph_sparql_08": ("subject p50 / pyoxigraph SPARQL SELECT p50", "<=", 0.8),
    "ground_prefixed_vs_oxigraph": ("prefixed ground / pyoxigraph prefixed ASK", "<=", 0.8),
    "subject_prefixed_vs_oxigraph": ("prefixed subject / pyoxigraph prefixed SELECT", "<=", 0.8),
    # "≥ 10× faster than rdflib's SPARQL (305 µs prepared, 1.8 ms unprepared)" is read as
    # rdflib's SPARQL strings: the issue's own design figure for this ask (54 µs) and its
    # 100 µs bound are 10× only against those.  Prepared queries are in COMPARISONS.
    "speedup_vs_rdflib_string_ground": ("rdflib string SPARQL p50 / TraceKB p50, ground", ">=", 10.0),
    "speedup_vs_rdflib_string_subject": ("rdflib string SPARQL p50 / TraceKB p50, subject", ">=", 10.0),
    "tell100_facts_per_s": ("durable facts/s in 100-fact tells", ">=", 20_000.0),
    "tell1_per_s": ("durable single-fact tells/s", ">=", 1_000.0),
    "startup_snapshot_s": ("startup from snapshot (s)", "<=", 3.0),
    "startup_journal_s": ("startup from journal (s)", "<=", 20.0),
    "bytes_per_fact": ("resident bytes per fact", "<=", 400.0),
}

# Printed beside the targets, with no bound.
COMPARISONS: dict[str, str] = {
    "speedup_vs_rdflib_prepared_ground": "rdflib prepared SPARQL p50 / TraceKB p50, ground",
    "speedup_vs_rdflib_prepared_subject": "rdflib prepared SPARQL p50 / TraceKB p50, subject",
}


# -- data -------------------------------------------------------------------


def iri(kind: str, n: int) -> str:
    """`http://example.org/{kind}{n}`, e.g. iri("s", 3)."""
    return f"{BASE}{kind}{n}"


def triple_at(t: int, n: int) -> Triple:
    """(subject, predicate, object) numbers of triple t in a data set of n."""
    i, m = divmod(t, TRIPLES_PER_SUBJECT)
    slot = OBJECTS_PER_SUBJECT * i + m
    if m < OBJECTS_PER_SUBJECT:
        return i, 0, slot
    return i, 1 + slot % (PREDICATES - 1), (7919 * slot) % max(1, n // 2)


def triples(n: int) -> Iterator[Triple]:
    """The n triples of the layout, in order."""
    return (triple_at(t, n) for t in range(n))


def complete_subjects(n: int) -> int:
    """Number of subjects that have all their triples in a data set of n."""
    return n // TRIPLES_PER_SUBJECT


def prolog_triple(t: Triple) -> str:
    s, p, o = t
    return f"triple('{iri('s', s)}','{iri('p', p)}','{iri('o', o)}')"


def tell_texts(n: int, chunk: int = TELL_CHUNK) -> Iterator[str]:
    """The n triples as atomic tells (Prolog lists) of `chunk` triples each."""
    for start in range(0, n, chunk):
        stop = min(start + chunk, n)
        yield "[" + ",".join(prolog_triple(triple_at(t, n)) for t in range(start, stop)) + "]"


def ntriples(n: int) -> bytes:
    """The data set as N-Triples."""
    return "".join(
        f"<{iri('s', s)}> <{iri('p', p)}> <{iri('o', o)}> .\n" for s, p, o in triples(n)
    ).encode()


@dataclass(frozen=True)
class Workload:
    """Random query arguments: (subject, object) pairs for ground, subjects for the pattern."""

    ground: list[tuple[int, int]]
    subjects: list[int]

    @classmethod
    def make(cls, n: int, count: int, seed: int) -> "Workload":
        rng = random.Random(seed)
        top = complete_subjects(n)
        ground = []
        for _ in range(count):
            s = rng.randrange(top)
            ground.append((s, OBJECTS_PER_SUBJECT * s + rng.randrange(OBJECTS_PER_SUBJECT)))
        return cls(ground, [rng.randrange(top) for _ in range(count)])


# -- timing ------------------------------------------------------------------


@dataclass(frozen=True)
class Latency:
    """Latency summary in microseconds."""

    p50_us: float
    p99_us: float
    mean_us: float
    n: int


def percentile(sorted_ns: Sequence[int], q: float) -> float:
    """Nearest-rank percentile of sorted nanosecond samples, in µs."""
    rank = min(len(sorted_ns), max(1, math.ceil(q * len(sorted_ns))))
    return sorted_ns[rank - 1] / 1000


def call_samples(call: Callable[[Any], object], args: Sequence[Any]) -> list[int]:
    """Nanoseconds of `call(arg)` once per arg, after a warm-up, with GC paused."""
    for arg in args[:WARMUP]:
        call(arg)
    samples: list[int] = []
    clock = time.perf_counter_ns
    gc.collect()
    gc.disable()
    try:
        for arg in args:
            start = clock()
            call(arg)
            samples.append(clock() - start)
    finally:
        gc.enable()
    return samples


def latency(samples: list[int]) -> Latency:
    samples = sorted(samples)
    return Latency(
        round(percentile(samples, 0.50), 1),
        round(percentile(samples, 0.99), 1),
        round(sum(samples) / len(samples) / 1000, 1),
        len(samples),
    )


class Rounds(list):
    """Arguments of their own for each round (a list of sequences), where a timer's calls must
    not repeat from one round to the next: TraceKB remembers compiled query texts."""


Timer = tuple[Callable[[Any], object], Sequence[Any]]


def time_in_turns(timers: dict[str, Timer], rounds: int) -> dict[str, Latency]:
    """Times every (call, args) `rounds` times, each taking its turn in every round.

    This machine's speed drifts by a third over minutes; timed in turns, every
    engine gets its share of the slow and the fast spells, so their ratios hold.
    """
    samples: dict[str, list[int]] = {name: [] for name in timers}
    for turn in range(rounds):
        for name, (call, args) in timers.items():
            samples[name] += call_samples(call, args[turn] if isinstance(args, Rounds) else args)
    return {name: latency(found) for name, found in samples.items()}


def rate(count: int, seconds: float) -> float:
    return round(count / seconds, 1) if seconds > 0 else float("inf")


def log(message: str) -> None:
    print(f"[bench] {message}", file=sys.stderr, flush=True)


def check(condition: bool, what: str) -> None:
    """Stops the benchmark when an engine returns a wrong answer."""
    if not condition:
        raise RuntimeError(f"wrong answer: {what}")


# -- TraceKB -----------------------------------------------------------------


def tell_all(kb: "KnowledgeBase", n: int) -> float:
    """Tells the n triples in 1000-triple tells; returns the seconds taken."""
    start = time.perf_counter()
    for text in tell_texts(n):
        kb.tell(text)
    return time.perf_counter() - start


def prefix_file(directory: Path) -> Path:
    """A Turtle file that declares the prefix `ex` for BASE and states nothing."""
    path = directory / "bench-prefix.ttl"
    path.write_text(f"@prefix ex: <{BASE}> .\n")
    return path


def prepare_tracekb(kb: "KnowledgeBase", n: int, work: Workload, rounds: int,
                    tmp: Path) -> tuple[dict[str, Any], dict[str, Timer]]:
    """Tells the n triples to kb; returns the load rate and the asks to time."""
    from tracekb.client.values import IRI

    seconds = tell_all(kb, n)
    kb.load_ontology(prefix_file(tmp))
    facts = kb.statistics()["facts"]
    check(facts == n, f"statistics() reports {facts} facts after telling {n}")
    turns = [Workload.make(n, len(work.subjects), seed) for seed in range(1000, 1000 + rounds)]
    ground = Rounds([f"triple('{iri('s', s)}','{iri('p', 0)}','{iri('o', o)}')" for s, o in w.ground] for w in turns)
    pattern = Rounds([f"triple('{iri('s', s)}','{iri('p', 0)}',X)" for s in w.subjects] for w in turns)
    ground_ex = Rounds([f"triple(ex:s{s}, ex:p0, ex:o{o})" for s, o in w.ground] for w in turns)
    pattern_ex = Rounds([f"triple(ex:s{s}, ex:p0, X)" for s in w.subjects] for w in turns)
    repeated = [ground[0][k % 100] for k in range(len(work.ground))]
    timers: dict[str, Timer] = {
        "ground": (kb.ask, ground), "subject": (kb.ask, pattern),
        "ground_prefixed": (kb.ask, ground_ex), "subject_prefixed": (kb.ask, pattern_ex),
        "ground_repeated": (kb.ask, repeated)}
    for text in (ground[0][0], ground_ex[0][0]):
        reply = kb.ask(text)
        check(reply["truth"] == "true" and reply["solutions"] == [{}], f"{text} -> {reply}")
    for text in (pattern[0][0], pattern_ex[0][0]):
        reply = kb.ask(text)
        check(len(reply["solutions"]) == OBJECTS_PER_SUBJECT, f"{text} -> {reply}")
    info = {"load_seconds": round(seconds, 2), "load_facts_per_s": rate(n, seconds)}
    if not hasattr(kb, "prepare"):  # an older engine, in an A/B
        return info, timers
    prepared = kb.prepare(f"triple(S, '{iri('p', 0)}', O)")
    ground_bound = [{"S": IRI(iri("s", s)), "O": IRI(iri("o", o))} for s, o in work.ground]
    pattern_bound = [{"S": IRI(iri("s", s))} for s in work.subjects]
    reply = prepared.ask(ground_bound[0])
    check(reply["truth"] == "true" and reply["solutions"] == [{}], f"prepared {ground_bound[0]} -> {reply}")
    reply = prepared.ask(pattern_bound[0])
    check(len(reply["solutions"]) == OBJECTS_PER_SUBJECT, f"prepared {pattern_bound[0]} -> {reply}")
    timers |= {"ground_prepared": (prepared.ask, ground_bound), "subject_prepared": (prepared.ask, pattern_bound)}
    return info, timers


# -- pyoxigraph --------------------------------------------------------------


def prepare_oxigraph(n: int, work: Workload) -> tuple[dict[str, Any], dict[str, Timer]]:
    """Loads an in-memory pyoxigraph store; returns its load time and the queries to time."""
    import pyoxigraph as ox

    data = ntriples(n)
    store = ox.Store()
    start = time.perf_counter()
    store.bulk_load(input=data, format=ox.RdfFormat.N_TRIPLES)
    seconds = time.perf_counter() - start
    del data
    p0 = ox.NamedNode(iri("p", 0))
    ground = [(ox.NamedNode(iri("s", s)), ox.NamedNode(iri("o", o))) for s, o in work.ground]
    subjects = [ox.NamedNode(iri("s", s)) for s in work.subjects]
    ask = [f"ASK {{ <{iri('s', s)}> <{iri('p', 0)}> <{iri('o', o)}> }}" for s, o in work.ground]
    select = [f"SELECT ?o WHERE {{ <{iri('s', s)}> <{iri('p', 0)}> ?o }}" for s in work.subjects]

    def quad_ground(so: tuple[Any, Any]) -> bool:
        return any(True for _ in store.quads_for_pattern(so[0], p0, so[1], None))

    def quad_subject(s: Any) -> list[Any]:
        return [q.object for q in store.quads_for_pattern(s, p0, None, None)]

    def sparql_ask(q: str) -> bool:
        return bool(store.query(q))

    def sparql_select(q: str) -> list[Any]:
        return [row[0] for row in store.query(q)]

    prefix = f"PREFIX ex: <{BASE}> "
    ask_ex = [f"{prefix}ASK {{ ex:s{s} ex:p0 ex:o{o} }}" for s, o in work.ground]
    select_ex = [f"{prefix}SELECT ?o WHERE {{ ex:s{s} ex:p0 ?o }}" for s in work.subjects]
    vs, vo = ox.Variable("s"), ox.Variable("o")
    ask_vars = f"ASK {{ ?s <{iri('p', 0)}> ?o }}"
    select_vars = f"SELECT ?s ?o WHERE {{ ?s <{iri('p', 0)}> ?o }}"  # SEP-0007: ?s must be projected

    def bound_ask(so: tuple[Any, Any]) -> bool:
        return bool(store.query(ask_vars, substitutions={vs: so[0], vo: so[1]}))

    def bound_select(s: Any) -> list[Any]:
        return [row[1] for row in store.query(select_vars, substitutions={vs: s})]

    check(quad_ground(ground[0]) and sparql_ask(ask[0]) and sparql_ask(ask_ex[0]) and bound_ask(ground[0]),
          "pyoxigraph ground pattern is not true")
    check(not bound_ask((ground[0][0], ox.NamedNode(iri("o", -1)))), "pyoxigraph bound ASK is true for a missing triple")
    check(len(quad_subject(subjects[0])) == len(sparql_select(select[0])) == len(sparql_select(select_ex[0]))
          == len(bound_select(subjects[0])) == OBJECTS_PER_SUBJECT,
          "pyoxigraph subject pattern does not have 10 solutions")
    info = {"triples": n, "load_seconds": round(seconds, 2)}
    return info, {
        "pattern_ground": (quad_ground, ground),
        "pattern_subject": (quad_subject, subjects),
        "sparql_ground": (sparql_ask, ask),
        "sparql_subject": (sparql_select, select),
        "sparql_ground_prefixed": (sparql_ask, ask_ex),
        "sparql_subject_prefixed": (sparql_select, select_ex),
        "sparql_ground_bound": (bound_ask, ground),
        "sparql_subject_bound": (bound_select, subjects),
    }


# -- rdflib ------------------------------------------------------------------


def prepare_rdflib(n: int, iterations: int, seed: int) -> tuple[dict[str, Any], dict[str, Timer]]:
    """Loads an rdflib Graph of `n` triples; returns its load time and the queries to time."""
    from rdflib import Graph, URIRef, Variable
    from rdflib.plugins.sparql import prepareQuery

    work = Workload.make(n, iterations, seed)
    graph = Graph()
    start = time.perf_counter()
    for s, p, o in triples(n):
        graph.add((URIRef(iri("s", s)), URIRef(iri("p", p)), URIRef(iri("o", o))))
    seconds = time.perf_counter() - start
    p0 = URIRef(iri("p", 0))
    ground = [(URIRef(iri("s", s)), URIRef(iri("o", o))) for s, o in work.ground]
    subjects = [URIRef(iri("s", s)) for s in work.subjects]
    prepared_ask = prepareQuery("ASK { ?s ?p ?o }")
    prepared_select = prepareQuery("SELECT ?o WHERE { ?s ?p ?o }")
    vs, vp, vo = Variable("s"), Variable("p"), Variable("o")
    ask = [f"ASK {{ <{iri('s', s)}> <{iri('p', 0)}> <{iri('o', o)}> }}" for s, o in work.ground]
    select = [f"SELECT ?o WHERE {{ <{iri('s', s)}> <{iri('p', 0)}> ?o }}" for s in work.subjects]

    def triples_ground(so: tuple[Any, Any]) -> bool:
        return any(True for _ in graph.triples((so[0], p0, so[1])))

    def triples_subject(s: Any) -> list[Any]:
        return [o for _, _, o in graph.triples((s, p0, None))]

    def prepared_ground(so: tuple[Any, Any]) -> bool:
        return bool(graph.query(prepared_ask, initBindings={vs: so[0], vp: p0, vo: so[1]}).askAnswer)

    def prepared_subject(s: Any) -> list[Any]:
        return [row[0] for row in graph.query(prepared_select, initBindings={vs: s, vp: p0})]

    def string_ground(q: str) -> bool:
        return bool(graph.query(q).askAnswer)

    def string_subject(q: str) -> list[Any]:
        return [row[0] for row in graph.query(q)]

    missing = (ground[0][0], URIRef(iri("o", -1)))
    check(triples_ground(ground[0]) and prepared_ground(ground[0]) and string_ground(ask[0]),
          "rdflib ground pattern is not true")
    check(not prepared_ground(missing), "rdflib prepared ASK is true for a missing triple")
    check(len(triples_subject(subjects[0])) == len(prepared_subject(subjects[0]))
          == len(string_subject(select[0])) == OBJECTS_PER_SUBJECT,
          "rdflib subject pattern does not have 10 solutions")
    info = {"triples": n, "load_seconds": round(seconds, 2)}
    return info, {
        "pattern_ground": (triples_ground, ground),
        "pattern_subject": (triples_subject, subjects),
        "sparql_prepared_ground": (prepared_ground, ground),
        "sparql_prepared_subject": (prepared_subject, subjects),
        "sparql_string_ground": (string_ground, ask),
        "sparql_string_subject": (string_subject, select),
    }


# -- durability ----------------------------------------------------------------


def distinct_fact(k: int) -> str:
    """A fact outside the generated layout (its own subject namespace)."""
    return f"triple('{iri('d', k)}','{iri('p', k % PREDICATES)}','{iri('o', k)}')"


def bench_durable_tells(tmp: Path, single: int, batched: int, batch_size: int = 100,
                        prepare: Callable[["KnowledgeBase"], None] | None = None) -> dict[str, Any]:
    """Durable single-fact tells/s and facts/s in `batch_size`-fact tells.

    `prepare` is called on the new knowledge base before the first tell (bench.audit uses it to
    measure the journal without its audit trail)."""
    from tracekb.kb import KnowledgeBase

    data_dir = Path(tempfile.mkdtemp(prefix="tracekb-tells-", dir=tmp))
    try:
        kb = KnowledgeBase(data_dir=data_dir)
        if prepare is not None:
            prepare(kb)
        try:
            texts = [distinct_fact(k) for k in range(single)]
            start = time.perf_counter()
            for text in texts:
                kb.tell(text)
            single_s = time.perf_counter() - start
            base = single
            texts = [
                "[" + ",".join(distinct_fact(base + b * batch_size + j) for j in range(batch_size)) + "]"
                for b in range(batched)
            ]
            start = time.perf_counter()
            for text in texts:
                kb.tell(text)
            batched_s = time.perf_counter() - start
            facts = kb.statistics()["facts"]
            check(facts == single + batched * batch_size, f"{facts} facts after the durable tells")
        finally:
            kb.close()
        checkpoints = len(list((data_dir / "checkpoints").glob("*.note")))
    finally:
        shutil.rmtree(data_dir, ignore_errors=True)
    return {
        "directory": str(tmp),
        "single_tells": single,
        "single_tells_per_s": rate(single, single_s),
        "batch_size": batch_size,
        "batch_tells": batched,
        "batch_facts_per_s": rate(batched * batch_size, batched_s),
        "batch_tells_per_s": rate(batched, batched_s),
        "checkpoints": checkpoints,
    }


# -- subprocess children -----------------------------------------------------


def child_startup(data_dir: str, make_snapshot: bool) -> None:
    """Child process: times KnowledgeBase(data_dir), prints one JSON line."""
    from tracekb.kb import KnowledgeBase

    snapshot = Path(data_dir) / "data" / "snapshot.kbs"
    had_snapshot = snapshot.is_file()
    start = time.perf_counter()
    kb = KnowledgeBase(data_dir=Path(data_dir) / "data")
    seconds = time.perf_counter() - start
    report = {
        "open_seconds": seconds,
        "facts": kb.statistics()["facts"],
        "had_snapshot": had_snapshot,
        "wrote_snapshot": not had_snapshot and snapshot.is_file(),
    }
    if make_snapshot:
        start = time.perf_counter()
        kb.snapshot()
        report["snapshot_seconds"] = time.perf_counter() - start
        report["snapshot_bytes"] = snapshot.stat().st_size
    kb.close()
    print(json.dumps(report), flush=True)


def child_memory(n: int) -> None:
    """Child process: RSS before opening vs. after telling n facts; one JSON line."""
    import psutil

    from tracekb.kb import KnowledgeBase

    proc = psutil.Process()
    gc.collect()
    before = proc.memory_info().rss
    kb = KnowledgeBase()
    opened = proc.memory_info().rss
    tell_all(kb, n)
    gc.collect()
    loaded = proc.memory_info().rss
    facts = kb.statistics()["facts"]
    print(json.dumps({"rss_before": before, "rss_open": opened, "rss_loaded": loaded, "facts": facts}),
          flush=True)
    kb.close()


def run_child(call: str) -> tuple[dict[str, Any], float]:
    """Runs `from bench.core import ...; <call>` in a fresh Python; returns (report, wall seconds)."""
    code = f"from bench.core import child_startup, child_memory; {call}"
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code], cwd=PROJECT_ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - start
    lines = [line for line in proc.stdout.splitlines() if line.startswith("{")]
    if proc.returncode != 0 or not lines:
        raise RuntimeError(f"child `{call}` failed (exit {proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
    return json.loads(lines[-1]), wall


# -- startup and memory --------------------------------------------------------


def build_journal(root: Path, n: int) -> dict[str, Any]:
    """Tells n facts durably into root/data, closes, deletes the snapshot."""
    from tracekb.kb import KnowledgeBase

    data = root / "data"
    kb = KnowledgeBase(data_dir=data)
    try:
        seconds = tell_all(kb, n)
    finally:
        start = time.perf_counter()
        kb.close()
        close_s = time.perf_counter() - start
    (data / "snapshot.kbs").unlink(missing_ok=True)
    return {
        "durable_load_seconds": round(seconds, 2),
        "durable_load_facts_per_s": rate(n, seconds),
        "close_with_snapshot_seconds": round(close_s, 2),
        "journal_bytes": sum(f.stat().st_size for f in data.glob("journal.sqlite*")),
    }


def bench_startup(tmp: Path, n: int, runs: int) -> dict[str, Any]:
    """Startup from the journal alone, then from a snapshot, in subprocesses."""
    root = Path(tempfile.mkdtemp(prefix="tracekb-startup-", dir=tmp))
    try:
        result = build_journal(root, n)
        log(f"journal built ({result['durable_load_facts_per_s']:.0f} facts/s); timing startup from journal")
        journal, wall = run_child(f"child_startup({str(root)!r}, True)")
        check(journal["facts"] == n, f"startup from journal found {journal['facts']} facts, expected {n}")
        result.update(
            startup_journal_s=round(journal["open_seconds"], 3),
            startup_journal_process_s=round(wall, 3),
            startup_journal_wrote_snapshot=journal["wrote_snapshot"],
            snapshot_write_s=round(journal["snapshot_seconds"], 3),
            snapshot_bytes=journal["snapshot_bytes"],
        )
        log("timing startup from snapshot")
        opens, walls = [], []
        for _ in range(runs):
            snap, wall = run_child(f"child_startup({str(root)!r}, False)")
            check(snap["had_snapshot"] and snap["facts"] == n, f"startup from snapshot: {snap}")
            opens.append(snap["open_seconds"])
            walls.append(wall)
        result.update(
            startup_snapshot_s=round(sorted(opens)[len(opens) // 2], 3),
            startup_snapshot_process_s=round(sorted(walls)[len(walls) // 2], 3),
            startup_snapshot_runs=runs,
        )
        return result
    finally:
        shutil.rmtree(root, ignore_errors=True)


def bench_memory(n: int) -> dict[str, Any]:
    """Resident bytes per fact, measured in a subprocess."""
    report, _ = run_child(f"child_memory({n})")
    check(report["facts"] == n, f"memory child stored {report['facts']} facts, expected {n}")
    return {
        "rss_before_open_mb": round(report["rss_before"] / 2**20, 1),
        "rss_empty_kb_mb": round(report["rss_open"] / 2**20, 1),
        "rss_loaded_mb": round(report["rss_loaded"] / 2**20, 1),
        "bytes_per_fact": round((report["rss_loaded"] - report["rss_before"]) / n, 1),
        "bytes_per_fact_excluding_runtime": round((report["rss_loaded"] - report["rss_open"]) / n, 1),
    }


# -- report --------------------------------------------------------------------


def ratios(tracekb: dict[str, Any], alt: dict[str, Any], keys: dict[str, str]) -> dict[str, float]:
    """TraceKB p50 / alternative p50 for each alternative measurement."""
    out: dict[str, float] = {}
    for alt_key, kb_key in keys.items():
        out[alt_key] = round(tracekb[kb_key]["p50_us"] / alt[alt_key]["p50_us"], 3)
    return out


def prepared_ratios(tracekb: dict[str, Any], oxigraph: dict[str, Any]) -> dict[str, float]:
    """TraceKB's prepared asks against pyoxigraph's SPARQL with substitutions, when it has them."""
    if "ground_prepared" not in tracekb:
        return {}
    return ratios(tracekb, oxigraph, {"sparql_ground_bound": "ground_prepared",
                                      "sparql_subject_bound": "subject_prepared"})


def summary_values(r: dict[str, Any]) -> dict[str, float]:
    """The values of TARGETS and COMPARISONS."""
    kb, rl = r["tracekb"], r["rdflib"]
    return {
        "ground_p50_us": kb["ground"]["p50_us"],
        "subject_p50_us": kb["subject"]["p50_us"],
        "subject_vs_oxigraph_sparql": r["ratios"]["pyoxigraph"]["sparql_subject"],
        "ground_vs_oxigraph_sparql": r["ratios"]["pyoxigraph"]["sparql_ground"],
        "subject_vs_oxigraph_sparql_08": r["ratios"]["pyoxigraph"]["sparql_subject"],
        "ground_prefixed_vs_oxigraph": r["ratios"]["pyoxigraph"]["sparql_ground_prefixed"],
        "subject_prefixed_vs_oxigraph": r["ratios"]["pyoxigraph"]["sparql_subject_prefixed"],
        "speedup_vs_rdflib_prepared_ground": round(rl["sparql_prepared_ground"]["p50_us"] / kb["ground"]["p50_us"], 1),
        "speedup_vs_rdflib_prepared_subject": round(rl["sparql_prepared_subject"]["p50_us"] / kb["subject"]["p50_us"], 1),
        "speedup_vs_rdflib_string_ground": round(rl["sparql_string_ground"]["p50_us"] / kb["ground"]["p50_us"], 1),
        "speedup_vs_rdflib_string_subject": round(rl["sparql_string_subject"]["p50_us"] / kb["subject"]["p50_us"], 1),
        "tell100_facts_per_s": r["durable_tells"]["batch_facts_per_s"],
        "tell1_per_s": r["durable_tells"]["single_tells_per_s"],
        "startup_snapshot_s": r["startup"]["startup_snapshot_s"],
        "startup_journal_s": r["startup"]["startup_journal_s"],
        "bytes_per_fact": r["memory"]["bytes_per_fact"],
    }


def evaluate_targets(r: dict[str, Any]) -> dict[str, dict[str, Any]]:
    values = summary_values(r)
    out = {}
    for key, (label, op, bound) in TARGETS.items():
        value = values[key]
        met = value <= bound if op == "<=" else value >= bound
        out[key] = {"label": label, "value": value, "target": f"{op} {bound:g}", "met": met}
    return out


def comparison_values(r: dict[str, Any]) -> dict[str, dict[str, Any]]:
    values = summary_values(r)
    return {key: {"label": label, "value": values[key]} for key, label in COMPARISONS.items()}


def number(value: float) -> str:
    """Compact display: thousands separators for large values, 3 decimals for small ones."""
    return f"{value:,.0f}" if abs(value) >= 1000 else f"{value:.3f}".rstrip("0").rstrip(".")


def print_table(r: dict[str, Any]) -> None:
    """The human-readable report."""
    kb, ox, rl = r["tracekb"], r["pyoxigraph"], r["rdflib"]
    print(f"TraceKB core benchmark: {r['triples']:,} triples, {r['iterations']} iterations per query "
          f"in each of {r['query_rounds']} rounds, "
          f"python {r['python']}, {r['cpus']} CPUs")
    print(f"\nLoad (in memory, {TELL_CHUNK}-triple tells): {kb['load_facts_per_s']:,.0f} facts/s "
          f"({kb['load_seconds']} s); pyoxigraph bulk_load {ox['load_seconds']} s; "
          f"rdflib Graph.add of {rl['triples']:,} triples {rl['load_seconds']} s")
    print(f"\n{'ask latency (µs)':<52}{'p50':>10}{'p99':>10}{'TraceKB/alt p50':>18}")
    rows: list[tuple[str, dict[str, Any], float | None]] = [
        (f"TraceKB {label}", kb[key], None)
        for key, label in [("ground", "ground  kb.ask"), ("subject", "subject kb.ask (10 solutions)"),
                           ("ground_prefixed", "ground  kb.ask, prefixed names"),
                           ("subject_prefixed", "subject kb.ask, prefixed names"),
                           ("ground_prepared", "ground  prepared ask, IRIs bound"),
                           ("subject_prepared", "subject prepared ask, IRIs bound"),
                           ("ground_repeated", "ground  kb.ask, 100 texts repeated")]
        if key in kb
    ]
    size = f"{ox['triples']:,}"
    both = r["ratios"]["pyoxigraph"] | r["ratios"]["prepared_to_pyoxigraph_substitutions"]
    for key, label in [("pattern_ground", "quads_for_pattern ground"), ("pattern_subject", "quads_for_pattern subject"),
                       ("sparql_ground", "SPARQL ASK"), ("sparql_subject", "SPARQL SELECT subject"),
                       ("sparql_ground_prefixed", "SPARQL ASK, PREFIX ex:"),
                       ("sparql_subject_prefixed", "SPARQL SELECT, PREFIX ex:"),
                       ("sparql_ground_bound", "SPARQL ASK, substitutions"),
                       ("sparql_subject_bound", "SPARQL SELECT, substitutions")]:
        rows.append((f"pyoxigraph [{size}] {label}", ox[key], both.get(key)))
    size = f"{rl['triples']:,}"
    for key, label in [("pattern_ground", "triples() ground"), ("pattern_subject", "triples() subject"),
                       ("sparql_prepared_ground", "prepared ASK"), ("sparql_prepared_subject", "prepared SELECT"),
                       ("sparql_string_ground", "string ASK"), ("sparql_string_subject", "string SELECT")]:
        rows.append((f"rdflib [{size}] {label}", rl[key], r["ratios"]["rdflib"][key]))
    for label, lat, ratio in rows:
        print(f"{label:<52}{lat['p50_us']:>10,.1f}{lat['p99_us']:>10,.1f}{'' if ratio is None else f'{ratio:>18.3f}'}")
    d = r["durable_tells"]
    print(f"\nDurable tells ({d['directory']}): {d['single_tells_per_s']:,.0f} single-fact tells/s; "
          f"{d['batch_facts_per_s']:,.0f} facts/s in {d['batch_size']}-fact tells")
    s = r["startup"]
    print(f"Durable load for startup: {s['durable_load_facts_per_s']:,.0f} facts/s in {TELL_CHUNK}-fact tells; "
          f"journal {s['journal_bytes'] / 2**20:,.1f} MB; snapshot {s['snapshot_bytes'] / 2**20:,.1f} MB "
          f"written in {s['snapshot_write_s']} s")
    print(f"Startup from journal: {s['startup_journal_s']} s in KnowledgeBase() "
          f"({s['startup_journal_process_s']} s whole process"
          f"{', includes its automatic snapshot' if s['startup_journal_wrote_snapshot'] else ''})")
    print(f"Startup from snapshot: {s['startup_snapshot_s']} s in KnowledgeBase() "
          f"({s['startup_snapshot_process_s']} s whole process, median of {s['startup_snapshot_runs']})")
    m = r["memory"]
    print(f"Memory: RSS {m['rss_before_open_mb']} MB before open, {m['rss_empty_kb_mb']} MB empty, "
          f"{m['rss_loaded_mb']} MB loaded -> {m['bytes_per_fact']} bytes/fact "
          f"({m['bytes_per_fact_excluding_runtime']} excluding the empty runtime)")
    print(f"\n{'target':<56}{'value':>12}  {'target':<12}met")
    for t in r["targets"].values():
        print(f"{t['label']:<56}{number(t['value']):>12}  {t['target']:<12}{'yes' if t['met'] else 'NO'}")
    for c in r["comparisons"].values():
        print(f"{c['label']:<56}{number(c['value']):>12}  (no target)")


def bench_queries(n: int, work: Workload, iterations: int, seed: int, rounds: int, tmp: Path) -> dict[str, Any]:
    """Loads the three engines side by side and times their queries in turns."""
    from tracekb.kb import KnowledgeBase

    kb = KnowledgeBase()
    try:
        log(f"TraceKB: loading {n:,} triples in memory")
        tracekb, tracekb_timers = prepare_tracekb(kb, n, work, rounds, tmp)
        log("pyoxigraph: loading")
        oxigraph, oxigraph_timers = prepare_oxigraph(n, work)
        rdflib_n = min(n, RDFLIB_MAX_TRIPLES)
        log(f"rdflib: loading {rdflib_n:,} triples")
        rdflib, rdflib_timers = prepare_rdflib(rdflib_n, iterations, seed)
        log(f"timing the queries of all three in turns, {rounds} rounds")
        timers = {("tracekb", key): timer for key, timer in tracekb_timers.items()}
        timers |= {("pyoxigraph", key): timer for key, timer in oxigraph_timers.items()}
        timers |= {("rdflib", key): timer for key, timer in rdflib_timers.items()}
        for (engine, key), measured in time_in_turns(timers, rounds).items():
            {"tracekb": tracekb, "pyoxigraph": oxigraph, "rdflib": rdflib}[engine][key] = asdict(measured)
    finally:
        kb.close()
    return {"tracekb": tracekb, "pyoxigraph": oxigraph, "rdflib": rdflib, "rdflib_triples_used": rdflib_n,
            "query_rounds": rounds}


def run(n: int, iterations: int, seed: int, tmp: Path, startup_runs: int, rounds: int) -> dict[str, Any]:
    """Runs every measurement and returns the report."""
    work = Workload.make(n, iterations, seed)
    result: dict[str, Any] = {
        "triples": n,
        "iterations": iterations,
        "python": sys.version.split()[0],
        "cpus": os.cpu_count(),
        "layout": "subject s{i} has 10 p0 objects + 10 facts over p1..p99; see module docstring",
    }
    result.update(bench_queries(n, work, iterations, seed, rounds, tmp))
    result["ratios"] = {
        "pyoxigraph": ratios(result["tracekb"], result["pyoxigraph"], {
            "pattern_ground": "ground", "pattern_subject": "subject",
            "sparql_ground": "ground", "sparql_subject": "subject",
            "sparql_ground_prefixed": "ground_prefixed", "sparql_subject_prefixed": "subject_prefixed"}),
        "rdflib": ratios(result["tracekb"], result["rdflib"], {
            "pattern_ground": "ground", "pattern_subject": "subject",
            "sparql_prepared_ground": "ground", "sparql_prepared_subject": "subject",
            "sparql_string_ground": "ground", "sparql_string_subject": "subject"}),
        "prepared_to_pyoxigraph_substitutions": prepared_ratios(result["tracekb"], result["pyoxigraph"]),
    }
    log("durable tells")
    result["durable_tells"] = bench_durable_tells(tmp, single=2000, batched=200)
    log(f"startup: building a journal of {n:,} facts")
    result["startup"] = bench_startup(tmp, n, startup_runs)
    log("memory")
    result["memory"] = bench_memory(n)
    result["targets"] = evaluate_targets(result)
    result["comparisons"] = comparison_values(result)
    return result


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m bench.core", description=__doc__.split("\n\n")[0])
    parser.add_argument("--triples", type=int, default=1_000_000, help="data set size N (default 1000000)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--iterations", type=int, default=2000, help="timed calls per query (default 2000)")
    parser.add_argument("--seed", type=int, default=42)
    parser.add_argument("--startup-runs", type=int, default=3, help="startups from the snapshot (median)")
    parser.add_argument("--rounds", type=int, default=3,
                        help="rounds in which every engine's queries take turns (default 3)")
    parser.add_argument("--tmpdir", type=Path, default=Path(tempfile.gettempdir()),
                        help="where temporary data directories go (should be a real disk)")
    args = parser.parse_args(argv)
    if args.triples < TRIPLES_PER_SUBJECT:
        parser.error(f"--triples must be at least {TRIPLES_PER_SUBJECT}")
    if args.iterations < 1 or args.startup_runs < 1 or args.rounds < 1:
        parser.error("--iterations, --startup-runs and --rounds must be positive")
    return args


def main(argv: Sequence[str] | None = None) -> None:
    args = parse_args(argv)
    result = run(args.triples, args.iterations, args.seed, args.tmpdir, args.startup_runs, args.rounds)
    if args.json:
        print(json.dumps(result))
    else:
        print_table(result)
    sys.stdout.flush()


if __name__ == "__main__":
    main()
