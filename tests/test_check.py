"""`tracekb check`: scenario files run against a real store, a report, JUnit XML, exit codes.

The shipped scenarios (rules/scenarios/) must pass on the shipped rules; a wrong expectation
must fail with its line; a broken file must be refused, with its line, before anything runs.
"""

from __future__ import annotations

import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from server import TRACEKB, Server

from tracekb.client import KBClient

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted((ROOT / "rules" / "scenarios").glob("*.yaml"))
HEAD = f"""name: a test scenario
ontologies: [{ROOT / "ontology" / "tracebot-process.ttl"}]
rules: [{ROOT / "rules" / "tracebot-process.swrl"}]
steps:
"""
TRUE = "'true'^^xsd:boolean"


def check(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(TRACEKB), "check", *args], capture_output=True, text=True, timeout=300)


def scenario(tmp_path: Path, steps: str, name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.write_text(HEAD + steps)
    return path


VERIFIED_OPEN_PACK = f"""  - tell: "[has_type(tracebot:p, tracebot:'OpenPack'), has_type(tracebot:v, tracebot:'VerifyFoilRemoved'),
             triple(tracebot:p, tracebot:isVerifiedBy, tracebot:v), closed(triple(tracebot:p, tracebot:isVerifiedBy, _)),
             triple(tracebot:v, tracebot:hasVerificationResult, {TRUE})]"
"""


def test_the_shipped_scenarios_pass_on_the_shipped_rules() -> None:
    assert {path.name for path in SHIPPED} >= {"figures-6.7-6.13.yaml", "table-3.1.yaml"}
    result = check(*map(str, SHIPPED))
    assert result.returncode == 0, result.stdout + result.stderr
    assert "FAIL" not in result.stdout
    last = result.stdout.strip().splitlines()[-1]
    assert last.startswith(f"{len(SHIPPED)} scenarios, ") and last.endswith(" 0 failed"), last


def test_a_wrong_expectation_fails_with_its_line_and_junit_counts_it(tmp_path: Path) -> None:
    path = scenario(tmp_path, VERIFIED_OPEN_PACK + """  - name: the pack is open
    ask: "is_successful(tracebot:p)"
    expect: true
    rules: ["Success:OpenPack"]
  - name: wrongly expected
    ask: "is_successful(tracebot:p)"
    expect: false
  - name: a rule that did not apply
    ask: "is_successful(tracebot:p)"
    expect: true
    rules: ["Success:RemoveKit"]
""")
    junit = tmp_path / "results.xml"
    result = check(str(path), "--junit", str(junit))
    assert result.returncode == 1, result.stdout + result.stderr
    lines = result.stdout.splitlines()
    assert any(line.startswith("  ok") and "the pack is open: true" in line for line in lines), result.stdout
    assert any("FAIL  line 12" in line and "expected false, got true" in line for line in lines), result.stdout
    assert any("FAIL  line 15" in line and "rule Success:RemoveKit not in the explanation" in line
               for line in lines), result.stdout
    assert lines[-1] == "1 scenario, 4 steps: 2 passed, 2 failed"
    suite = ET.parse(junit).getroot().find("testsuite")
    assert suite is not None and (suite.get("tests"), suite.get("failures")) == ("4", "2")
    failures = [case.get("name") for case in suite.iter("testcase") if case.find("failure") is not None]
    assert failures == ["line 12: ask wrongly expected", "line 15: ask a rule that did not apply"]


def test_bindings_expected_errors_and_as_of(tmp_path: Path) -> None:
    # The report's §6.4 dialogue: the id new_iri made is used by the steps after it.
    path = scenario(tmp_path, """  - tell: "[new_iri(Action, soma:'Grasping'), is_action(Action)]"
  - tell: "[new_iri(Object, tracebot:'Canister'), is_object(Object), has_parameter($Action, Object)]"
    id: told
  - ask: "has_parameter($Action, $Object)"
    expect: true
  - untell: "has_parameter($Action, $Object)"
  - ask: "has_parameter($Action, $Object)"
    expect: unknown
  - ask: "has_parameter($Action, $Object)"
    as_of: {after: told}
    expect: true
  - name: the sandbox refuses it
    tell: "assert(owned)"
    error: existence_error
  - ask: "is_action($Nobody)"
    expect: true
""")
    result = check(str(path))
    assert result.returncode == 1, result.stdout + result.stderr
    lines = result.stdout.splitlines()
    assert sum(line.startswith("  ok") for line in lines) == 7, result.stdout
    assert "the sandbox refuses it: refused as expected: existence_error" in result.stdout
    assert "FAIL  line 19" in result.stdout and "$Nobody is bound by no earlier tell" in result.stdout


@pytest.mark.parametrize("text, line, message", [
    ("  - ask: \"is_action(x)\"\n    expect: [true\n", 7, "not YAML"),
    ("  - ask: \"is_action(x)\"\n    expcet: true\n", 5, "unknown key 'expcet'"),
    ("  - ask: \"is_action(x)\"\n", 5, "an ask needs expect"),
    ("  - ask: \"is_action(x)\"\n    expect: maybe\n", 5, "expect is true, false or unknown, not 'maybe'"),
    ("  - tell: \"is_action(x)\"\n    ask: \"is_action(x)\"\n", 5, "exactly one of tell, untell or ask"),
    ("  - ask: \"is_action(x)\"\n    expect: true\n    as_of: {after: nowhere}\n", 5, "no earlier step has that id"),
    ("  - ask: \"is_action(x)\"\n    expect: true\n    as_of: 2026-12-24T10:00:00\n", 5, "needs its UTC offset"),
    ("  - ask: \"is_action(x)\"\n    expect: true\n    count: -1\n", 5, "count is a number of solutions"),
])
def test_a_broken_scenario_is_one_line_with_its_line_and_nothing_runs(tmp_path: Path, text: str, line: int,
                                                                      message: str) -> None:
    good = scenario(tmp_path, VERIFIED_OPEN_PACK + "  - ask: \"is_successful(tracebot:p)\"\n    expect: true\n",
                    "good.yaml")
    bad = scenario(tmp_path, text, "bad.yaml")
    result = check(str(good), str(bad))
    assert result.returncode == 2, result.stdout + result.stderr
    assert result.stdout == ""  # the good file did not run either
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"tracekb: check: {bad}:{line}: "), result.stderr
    assert message in lines[0], lines[0]


def test_a_missing_file_is_one_line(tmp_path: Path) -> None:
    result = check(str(tmp_path / "nowhere.yaml"))
    assert result.returncode == 2 and result.stderr.count("\n") == 1
    assert "cannot read" in result.stderr and "nowhere.yaml" in result.stderr
    path = tmp_path / "s.yaml"
    path.write_text("ontologies: [missing.ttl]\nsteps:\n  - ask: \"is_action(x)\"\n    expect: true\n")
    result = check(str(path))
    assert result.returncode == 2 and "ontologies: no file missing.ttl" in result.stderr


def test_a_data_directory_keeps_what_the_scenario_told(tmp_path: Path) -> None:
    path = scenario(tmp_path, VERIFIED_OPEN_PACK + "  - ask: \"is_successful(tracebot:p)\"\n    expect: true\n")
    data = tmp_path / "data"
    assert check(str(path), "--data", str(data)).returncode == 0
    asked = subprocess.run([str(TRACEKB), "ask", "has_type(tracebot:p, tracebot:'OpenPack')", "--data", str(data)],
                           capture_output=True, text=True, timeout=60)
    assert '"truth": "true"' in asked.stdout, asked.stdout + asked.stderr


def test_against_a_running_service(tmp_path: Path) -> None:
    figures = ROOT / "rules" / "scenarios" / "figures-6.7-6.13.yaml"
    with Server("--data", str(tmp_path / "data"), admin="check-admin-secret") as srv:
        with KBClient(srv.url, "check-admin-secret") as admin:
            controller = admin.create_token("lab-ci", "controller").token
            auditor = admin.create_token("reader", "auditor").token
        result = check(str(figures), "--url", srv.url, "--token", controller)
        assert result.returncode == 0, result.stdout + result.stderr
        assert "note: the service's own ontologies and rules answer" in result.stdout
        # An auditor may not tell: each tell fails with the error type, and so does the check.
        result = check(str(figures), "--url", srv.url, "--token", auditor)
        assert result.returncode == 1 and "permission_error" in result.stdout, result.stdout
    assert check(str(figures), "--url", srv.url).returncode == 2  # no token
    gone = check(str(figures), "--url", srv.url, "--token", controller)  # the service has stopped
    assert gone.returncode == 1 and gone.stdout == "", gone.stdout
    assert gone.stderr.startswith("tracekb: check: connection_error: ") and gone.stderr.count("\n") == 1


def test_a_postgresql_store_keeps_what_the_scenario_told(tmp_path: Path, pg_url: str) -> None:
    path = scenario(tmp_path, VERIFIED_OPEN_PACK + "  - ask: \"is_successful(tracebot:p)\"\n    expect: true\n")
    data = tmp_path / "data"
    result = check(str(path), "--data", str(data), "--store", pg_url)
    assert result.returncode == 0, result.stdout + result.stderr
    assert not (data / "journal.sqlite").exists()  # the journal went to PostgreSQL
    asked = subprocess.run([str(TRACEKB), "ask", "has_type(tracebot:p, tracebot:'OpenPack')", "--data", str(data),
                            "--store", pg_url], capture_output=True, text=True, timeout=60)
    assert '"truth": "true"' in asked.stdout, asked.stdout + asked.stderr


def test_a_store_without_a_data_directory_is_refused(tmp_path: Path) -> None:
    path = scenario(tmp_path, VERIFIED_OPEN_PACK)
    result = check(str(path), "--store", "postgresql://nobody@127.0.0.1:1/none")
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and "give --data" in result.stderr, result.stderr
