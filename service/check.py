"""`tracekb check`: runs feasibility scenarios against a store and reports on every step.

A lab validates its rule base in its own CI with it: exit 0 when every step did what its
scenario expects, 1 when one did not, 2 when a scenario file is not valid (one line, with the
file and line).  The store is a fresh one in memory per scenario, a data directory, or a running
service (`--url`), through the same backends the ROS node uses.
"""

from __future__ import annotations

import re
import sys
import time
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from tracekb.client.values import from_json, to_text

from .ros.backends import Backend, BackendError
from .scenario import After, Scenario, Step

_VARIABLE = re.compile(r"\$([A-Z_][A-Za-z0-9_]*)")


@dataclass
class StepResult:
    step: Step
    ok: bool
    detail: str
    seconds: float


@dataclass
class ScenarioResult:
    scenario: Scenario
    note: str | None = None
    steps: list[StepResult] = field(default_factory=list)

    @property
    def failed(self) -> int:
        return sum(not result.ok for result in self.steps)


def run(scenario: Scenario, backend: Backend, note: str | None = None) -> ScenarioResult:
    """Runs every step of `scenario` in order, each on what the steps before it told.

    `$Name` in a query is replaced by the value an earlier tell bound to `Name` (as `new_iri`
    binds it), so a scenario can follow the report's dialogues as written."""
    result = ScenarioResult(scenario, note)
    bindings: dict[str, str] = {}
    applied: dict[str, float] = {}
    for step in scenario.steps:
        started = time.monotonic()
        ok, detail = _run_step(step, backend, bindings, applied)
        result.steps.append(StepResult(step, ok, detail, time.monotonic() - started))
        if step.id is not None:
            applied[step.id] = time.time()
            time.sleep(0.002)  # so that what the next step tells is stamped strictly later
    return result


def _run_step(step: Step, backend: Backend, bindings: dict[str, str],
              applied: dict[str, float]) -> tuple[bool, str]:
    unbound = [name for name in _VARIABLE.findall(step.query) if name not in bindings]
    if unbound:
        return False, f"${unbound[0]} is bound by no earlier tell"
    query = _VARIABLE.sub(lambda match: bindings[match.group(1)], step.query)
    try:
        if step.kind == "ask":
            as_of = applied[step.as_of.step] if isinstance(step.as_of, After) else step.as_of
            answer = backend.ask(query, limit=max(step.count or 0, 100), explain=True,
                                 as_of=None if as_of is None else str(as_of))
        else:
            change = backend.tell if step.kind == "tell" else backend.untell
            answer = change(query, step.reason or f"tracekb check: {step.name or step.kind}")
    except BackendError as exc:
        if exc.type == "connection_error":  # nothing more can run: the whole check fails, in one line
            raise
        if step.error == exc.type:
            return True, f"refused as expected: {exc.type}"
        return False, f"{exc.type}: {exc.message}"
    if step.error is not None:
        return False, f"expected {step.error}, but it was {'answered' if step.kind == 'ask' else 'applied'}"
    if step.kind != "ask":
        bindings.update((name, to_text(from_json(value))) for name, value in answer.get("bindings", {}).items())
        return True, f"applied (tx {answer.get('tx')})"
    return _judge(step, answer)


def _judge(step: Step, answer: dict[str, Any]) -> tuple[bool, str]:
    truth, solutions = answer["truth"], answer.get("solutions", [])
    rules = _rules(answer.get("explanation"))
    because = f" (rules: {', '.join(sorted(rules))})" if rules else " (no rule applied)"
    problems = []
    if truth != step.expect:
        problems.append(f"expected {step.expect}, got {truth}")
    if step.count is not None and len(solutions) != step.count:
        problems.append(f"expected {step.count} solutions, got {len(solutions)}")
    missing = [label for label in step.rules if label not in rules]
    if missing:
        problems.append(f"rule {', '.join(missing)} not in the explanation")
    if problems:
        return False, "; ".join(problems) + because
    return True, truth


def _rules(explanation: Any) -> set[str]:
    """The labels of the rules an explanation names, at any depth."""
    found: set[str] = set()
    if isinstance(explanation, dict):
        if isinstance(explanation.get("rule"), str):
            found.add(explanation["rule"])
        for value in explanation.values():
            found |= _rules(value)
    elif isinstance(explanation, list):
        for item in explanation:
            found |= _rules(item)
    return found


def report(results: Iterable[ScenarioResult], out: TextIO = sys.stdout) -> None:
    """The readable report: a line per step, then the totals."""
    results = list(results)
    for result in results:
        print(f"{result.scenario.path}: {result.scenario.name}", file=out)
        if result.note:
            print(f"  note: {result.note}", file=out)
        for step_result in result.steps:
            step = step_result.step
            print(f"  {'ok  ' if step_result.ok else 'FAIL'}  line {step.line:<4} {step.kind:<6} "
                  f"{step.name or _short(step.query)}: {step_result.detail}", file=out)
            if not step_result.ok and step.name:
                print(f"        {step.kind}: {_short(step.query, 200)}", file=out)
    steps = sum(len(result.steps) for result in results)
    failed = sum(result.failed for result in results)
    print(f"{len(results)} scenario{'s' * (len(results) != 1)}, {steps} steps: "
          f"{steps - failed} passed, {failed} failed", file=out)


def junit(results: Iterable[ScenarioResult], path: Path) -> None:
    """Writes the results as JUnit XML, a test case per step, for a CI's test view."""
    suites = ET.Element("testsuites")
    for result in results:
        suite = ET.SubElement(suites, "testsuite", name=result.scenario.name, tests=str(len(result.steps)),
                              failures=str(result.failed), errors="0",
                              time=f"{sum(r.seconds for r in result.steps):.3f}")
        for step_result in result.steps:
            step = step_result.step
            case = ET.SubElement(suite, "testcase", classname=str(result.scenario.path),
                                 name=f"line {step.line}: {step.kind} {step.name or _short(step.query)}",
                                 time=f"{step_result.seconds:.3f}")
            if not step_result.ok:
                ET.SubElement(case, "failure", message=step_result.detail).text = step.query
    ET.ElementTree(suites).write(path, encoding="utf-8", xml_declaration=True)


def _short(query: str, width: int = 72) -> str:
    flat = " ".join(query.split())
    return flat if len(flat) <= width else flat[:width - 1] + "…"


def run_all(scenarios: list[Scenario], open_backend: Callable[[Scenario], tuple[Backend, str | None]]
            ) -> list[ScenarioResult]:
    """Runs each scenario on the backend `open_backend` gives it (with a note for the report)."""
    results = []
    for scenario in scenarios:
        backend, note = open_backend(scenario)
        try:
            results.append(run(scenario, backend, note))
        finally:
            backend.close()
    return results
