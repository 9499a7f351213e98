"""bench.core runs end to end on a small data set and reports every figure it promises."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from bench.core import COMPARISONS, TARGETS

ROOT = Path(__file__).resolve().parents[1]


def test_bench_core_reports_every_engine_and_target_in_turns(tmp_path: Path) -> None:
    run = subprocess.run(
        [sys.executable, "-m", "bench.core", "--triples", "2000", "--iterations", "20", "--rounds", "2",
         "--startup-runs", "1", "--tmpdir", str(tmp_path), "--json"],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )
    assert run.returncode == 0, run.stderr
    report = json.loads(run.stdout)
    assert report["query_rounds"] == 2
    timed = {"tracekb": ["ground", "subject", "ground_prefixed", "subject_prefixed", "ground_prepared",
                         "subject_prepared", "ground_repeated"],
             "pyoxigraph": ["pattern_ground", "pattern_subject", "sparql_ground", "sparql_subject",
                            "sparql_ground_prefixed", "sparql_subject_prefixed", "sparql_ground_bound",
                            "sparql_subject_bound"],
             "rdflib": ["pattern_ground", "pattern_subject", "sparql_prepared_ground",
                        "sparql_prepared_subject", "sparql_string_ground", "sparql_string_subject"]}
    for engine, keys in timed.items():
        for key in keys:
            latency = report[engine][key]
            assert latency["n"] == 2 * 20, (engine, key)
            assert 0 < latency["p50_us"] <= latency["p99_us"], (engine, key)
    assert set(report["ratios"]["prepared_to_pyoxigraph_substitutions"]) == {"sparql_ground_bound",
                                                                           "sparql_subject_bound"}
    assert set(report["targets"]) == set(TARGETS)
    assert set(report["comparisons"]) == set(COMPARISONS)
    assert all(c["value"] > 0 for c in report["comparisons"].values())
    assert report["memory"]["bytes_per_fact"] > 0 and report["startup"]["startup_snapshot_s"] > 0
