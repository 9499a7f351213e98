"""OWL loaders side by side: rdflib (TraceKB's reader) against owlready2, on the real ontologies.

    python -m bench.owl_loaders [--rounds 5] [--json]

For each file of ../shared/ontologies/external (and the bundled Turtle ontology) it times,
in turns within each round so that every loader meets the same spell of the machine:
- `rdflib parse`: `tracekb.kb.owl.rdf.parse_graph`, the parse TraceKB does;
- `TraceKB compile`: `tracekb.kb.owl.rdf.compile_terms`, that parse plus the facts, rules and class
  definitions the store loads (what a cold start pays per file);
- `TraceKB cached`: `tracekb.kb.owl.rdf.load_terms` with a warm compile cache (what a restart pays);
- `owlready2 load`: `World().get_ontology(...).load()`, imports resolved from the file's
  own folder (there is no network here).

It prints the p50 of each, and owlready2's time as a ratio of rdflib's parse and of
TraceKB's cached load.  `docs/decisions/` holds what the figures decided.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXTERNAL = ROOT.parent / "shared" / "ontologies" / "external"
FILES = [
    EXTERNAL / "soma" / "DUL.owl",
    EXTERNAL / "soma" / "SOMA.owl",
    EXTERNAL / "tracebot-naivphys4rp" / "TraceBotOntology.owl",
    EXTERNAL / "knowrob-test" / "swrl.owl",
    ROOT / "ontology" / "tracebot-process.ttl",
]


def owlready2_load(path: Path) -> Callable[[], object]:
    import owlready2

    def load() -> object:
        owlready2.onto_path[:] = [str(path.parent)]
        world = owlready2.World()
        world.get_ontology(path.resolve().as_uri()).load()
        return world

    return load


def timed(fn: Callable[[], object]) -> tuple[float | None, str | None]:
    start = time.perf_counter()
    try:
        fn()
    except Exception as exc:  # a loader that cannot read the file: reported, not fatal
        return None, f"{type(exc).__name__}: {str(exc).splitlines()[0][:120] if str(exc) else ''}"
    return time.perf_counter() - start, None


def measure(rounds: int) -> list[dict[str, object]]:
    from tracekb.kb.owl import rdf

    results = []
    with tempfile.TemporaryDirectory() as cache:
        for path in FILES:
            if not path.is_file():
                print(f"skipped {path}: not found (../shared beside the checkout?)", file=sys.stderr)
                continue
            data = path.read_bytes()
            os.environ[rdf.CACHE_ENV] = cache
            rdf.load_terms(data, path)  # warm the cache once
            loaders: dict[str, Callable[[], object]] = {
                "rdflib_parse": lambda: rdf.parse_graph(data, path),
                "tracekb_compile": lambda: rdf.compile_terms(data, path),
                "tracekb_cached": lambda: rdf.load_terms(data, path),
                "owlready2_load": owlready2_load(path),
            }
            times: dict[str, list[float]] = {name: [] for name in loaders}
            errors: dict[str, str] = {}
            for _ in range(rounds):
                for name, fn in loaders.items():
                    if name in errors:
                        continue
                    seconds, error = timed(fn)
                    if error is not None:
                        errors[name] = error
                    else:
                        times[name].append(seconds)
            row: dict[str, object] = {"file": path.name, "bytes": len(data)}
            for name, values in times.items():
                row[name] = statistics.median(values) if values else None
            row["errors"] = errors
            results.append(row)
    return results


def ratio(a: object, b: object) -> str:
    return f"{a / b:.2f}" if isinstance(a, float) and isinstance(b, float) and b > 0 else "-"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args()
    results = measure(args.rounds)
    if args.json:
        print(json.dumps(results, indent=2))
        return

    def ms(value: object) -> str:
        return f"{value * 1000:9.1f}" if isinstance(value, float) else "        -"

    print(f"p50 of {args.rounds} rounds, ms       rdflib  TraceKB  TraceKB  owlready2   owlready2/  owlready2/")
    print("file                            parse  compile   cached       load   rdflib      cached")
    for row in results:
        print(f"{row['file']:<28}{ms(row['rdflib_parse'])}{ms(row['tracekb_compile'])}{ms(row['tracekb_cached'])}"
              f"{ms(row['owlready2_load'])}   {ratio(row['owlready2_load'], row['rdflib_parse']):>6}"
              f"      {ratio(row['owlready2_load'], row['tracekb_cached']):>6}")
        for name, error in row["errors"].items():  # type: ignore[union-attr]
            print(f"    {name} cannot read it: {error}")


if __name__ == "__main__":
    main()
