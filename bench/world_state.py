"""World-state benchmark: a grasp's precondition read in its run's own state vs in one shared state.

`python -m bench.world_state [--runs N] [--rounds R] [--json]` builds, in one in-process engine
with the bundled process ontology and rules (as `tracekb serve` loads them), N runs, each with
a grasp (a `tracebot:PlanStep` executing `soma:Grasping` on its own canister) and the
`Free_graspable` fluent about that canister, twice:

- **run state**: the fluent in the run's own `tracebot:WorldState`, closed, the way the client
  tells it (`ep.tell_fluent`), and the grasp a sub-event of the run's episode;
- **shared state**: the fluent in the one open `tracebot:CurrentState`, the way the report's
  example tells it, and the grasp in no run.

Half the canisters are free (`is_feasible` true), half held (false). It prints p50/p99 of
`is_feasible` per kind and answer, through the Python API, the two layouts taking turns over
`--rounds` rounds, and their ratio. Every answer is checked.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

from tracekb.kb import KnowledgeBase

PROJECT = Path(__file__).resolve().parents[1]
TRUE, FALSE = "'true'^^xsd:boolean", "'false'^^xsd:boolean"


def tell_runs(kb: KnowledgeBase, runs: int) -> None:
    for i in range(runs):
        free = TRUE if i % 2 == 0 else FALSE
        for layout in ("run", "shared"):
            g, c, f = f"tracebot:{layout}_g{i}", f"tracebot:{layout}_c{i}", f"tracebot:{layout}_f{i}"
            if layout == "run":
                e, s = f"tracebot:e{i}", f"tracebot:s{i}"
                where = [f"is_episode({e})", f"has_type({s}, tracebot:'WorldState')",
                         f"triple({e}, tracebot:hasWorldState, {s})", f"closed(triple({s}, tracebot:has_fluent, _))",
                         f"has_subevent({e}, {g})"]
            else:
                s, where = "tracebot:'CurrentState'", []
            kb.tell("[" + ", ".join(where + [
                f"has_type({g}, tracebot:'PlanStep')", f"has_type({g}_t, soma:'Grasping')",
                f"triple({g}, dul:executesTask, {g}_t)", f"closed(triple({g}, dul:executesTask, _))",
                f"triple({g}, tracebot:has_parameter, {c})", f"closed(triple({g}, tracebot:has_parameter, _))",
                f"has_type({f}, tracebot:'StateFluent')", f"triple({s}, tracebot:has_fluent, {f})",
                f"triple({f}, tracebot:about, {c})", f"closed(triple({f}, tracebot:about, _))",
                f"triple({f}, tracebot:has_fluent_type, \"Free_graspable\")",
                f"triple({f}, tracebot:has_truth_value, {free})"]) + "]")


def measure(runs: int, rounds: int) -> dict[str, dict[str, float]]:
    with KnowledgeBase(ontologies=[PROJECT / "ontology" / "tracebot-process.ttl"],
                       rules=[PROJECT / "rules" / "tracebot-process.swrl"]) as kb:
        tell_runs(kb, runs)
        times: dict[str, list[float]] = {}
        for _ in range(rounds):
            for layout in ("run", "shared"):
                for i in range(runs):
                    expected = "true" if i % 2 == 0 else "false"
                    start = time.perf_counter()
                    truth = kb.ask(f"is_feasible(tracebot:{layout}_g{i})")["truth"]
                    times.setdefault(f"{layout} state, {expected}", []).append(time.perf_counter() - start)
                    if truth != expected:
                        raise SystemExit(f"{layout}_g{i}: is_feasible is {truth}, not {expected}")
    return {key: {"p50_us": statistics.median(ts) * 1e6,
                  "p99_us": sorted(ts)[max(0, int(len(ts) * 0.99) - 1)] * 1e6} for key, ts in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m bench.world_state", description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    figures = measure(args.runs, args.rounds)
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    print(f"is_feasible of a grasp, {args.runs} runs, {args.rounds} rounds (p50 / p99, µs)")
    for key, f in figures.items():
        print(f"  {key:22} {f['p50_us']:9.1f} / {f['p99_us']:9.1f}")
    for answer in ("true", "false"):
        ratio = figures[f"shared state, {answer}"]["p50_us"] / figures[f"run state, {answer}"]["p50_us"]
        print(f"  shared / run state, {answer}: {ratio:.2f}")


if __name__ == "__main__":
    main()
