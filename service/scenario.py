"""Feasibility scenarios: the YAML files `tracekb check` runs (docs/checks.md has the format).

A scenario names the ontologies and rule files it needs, then a list of steps: tells, untells
and asks, each ask with the truth value it expects.  Reading one validates it whole, so that a
mistake in the file is reported, with its line, before anything runs:

    name: Grasp feasibility in context (D4.2 §6.5.1)
    ontologies: [../../ontology/tracebot-process.ttl]
    rules: [../tracebot-process.swrl]
    steps:
      - tell: "has_type(tracebot:scn1FrG_Canister, tracebot:'Canister')"
        name: figure 6.7
      - ask: "is_feasible(tracebot:scn1FrG_Grab)"
        expect: unknown
        rules: [Precondition:Grasping]
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

TRUTHS = ("true", "false", "unknown")
_TOP_KEYS = {"name", "ontologies", "rules", "steps"}
_KINDS = ("tell", "untell", "ask")
_STEP_KEYS = {
    "tell": {"tell", "name", "id", "reason", "error"},
    "untell": {"untell", "name", "id", "reason", "error"},
    "ask": {"ask", "name", "id", "expect", "rules", "count", "as_of", "error"},
}


class ScenarioError(Exception):
    """A scenario file that cannot be run; `str()` is `FILE:LINE: what is wrong`."""

    def __init__(self, path: Path, line: int | None, message: str) -> None:
        super().__init__(f"{path}:{line}: {message}" if line else f"{path}: {message}")


@dataclass(frozen=True)
class After:
    """An `as_of` that means "just after step `step` was applied"."""

    step: str


@dataclass(frozen=True)
class Step:
    """One tell, untell or ask of a scenario, with what it expects.

    `error` expects the step to be refused with that error type; otherwise a tell must apply and
    an ask must answer `expect` (with `count` solutions and every rule of `rules` in its
    explanation, when given)."""

    line: int
    kind: str
    query: str
    name: str | None = None
    id: str | None = None
    reason: str | None = None
    expect: str | None = None
    rules: tuple[str, ...] = ()
    count: int | None = None
    as_of: float | str | After | None = None
    error: str | None = None


@dataclass(frozen=True)
class Scenario:
    path: Path
    name: str
    ontologies: tuple[Path, ...]
    rules: tuple[Path, ...]
    steps: tuple[Step, ...]


class _Mapping(dict):  # type: ignore[type-arg]
    """A YAML mapping that remembers the line it starts on."""

    line = 0


class _Loader(yaml.SafeLoader):
    pass


def _mapping(loader: _Loader, node: yaml.MappingNode) -> _Mapping:
    mapping = _Mapping(loader.construct_mapping(node, deep=True))
    mapping.line = node.start_mark.line + 1
    return mapping


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping)


def load(path: str | Path) -> Scenario:
    """Reads and validates the scenario in `path`; raises `ScenarioError` (or `OSError`)."""
    path = Path(path)
    text = path.read_text(encoding="utf-8")
    try:
        document = yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader with line numbers
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        raise ScenarioError(path, mark.line + 1 if mark else None, f"not YAML: {exc.problem or exc}") from None
    except yaml.YAMLError as exc:
        raise ScenarioError(path, None, f"not YAML: {exc}") from None
    if not isinstance(document, _Mapping):
        raise ScenarioError(path, 1, "a scenario is a mapping with name, ontologies, rules and steps")
    _no_unknown_keys(path, document, _TOP_KEYS, "scenario")
    steps = document.get("steps")
    if not isinstance(steps, list) or not steps:
        raise ScenarioError(path, document.line, "steps: a non-empty list of tell, untell and ask steps")
    parsed = tuple(_step(path, raw, index) for index, raw in enumerate(steps, 1))
    _check_references(path, parsed)
    return Scenario(path, _text(path, document, "name", path.stem), _files(path, document, "ontologies"),
                    _files(path, document, "rules"), parsed)


def _step(path: Path, raw: Any, index: int) -> Step:
    if not isinstance(raw, _Mapping):
        raise ScenarioError(path, None, f"step {index}: a mapping with one of tell, untell or ask")
    kinds = [kind for kind in _KINDS if kind in raw]
    if len(kinds) != 1:
        raise ScenarioError(path, raw.line, f"step {index}: exactly one of tell, untell or ask")
    kind = kinds[0]
    _no_unknown_keys(path, raw, _STEP_KEYS[kind], f"step {index} ({kind})")
    query = _text(path, raw, kind, None)
    if not query:
        raise ScenarioError(path, raw.line, f"step {index}: {kind} needs the query text")
    expect = _truth(path, raw, index)
    error = _text(path, raw, "error", None)
    if kind == "ask" and (expect is None) == (error is None):
        raise ScenarioError(path, raw.line, f"step {index}: an ask needs expect (true, false or unknown) or error")
    if expect is None and ("rules" in raw or "count" in raw):
        raise ScenarioError(path, raw.line, f"step {index}: rules and count go with expect")
    return Step(raw.line, kind, query, name=_text(path, raw, "name", None), id=_text(path, raw, "id", None),
                reason=_text(path, raw, "reason", None), expect=expect, rules=_labels(path, raw, index),
                count=_count(path, raw, index), as_of=_as_of(path, raw, index), error=error)


def _truth(path: Path, raw: _Mapping, index: int) -> str | None:
    if "expect" not in raw:
        return None
    value = raw["expect"]
    truth = ("true" if value else "false") if isinstance(value, bool) else value
    if truth not in TRUTHS:
        raise ScenarioError(path, raw.line, f"step {index}: expect is true, false or unknown, not {value!r}")
    return truth


def _labels(path: Path, raw: _Mapping, index: int) -> tuple[str, ...]:
    labels = raw.get("rules", [])
    if not isinstance(labels, list) or not all(isinstance(label, str) and label for label in labels):
        raise ScenarioError(path, raw.line, f"step {index}: rules is a list of rule labels")
    return tuple(labels)


def _count(path: Path, raw: _Mapping, index: int) -> int | None:
    count = raw.get("count")
    if count is not None and (isinstance(count, bool) or not isinstance(count, int) or count < 0):
        raise ScenarioError(path, raw.line, f"step {index}: count is a number of solutions, not {count!r}")
    return count


def _as_of(path: Path, raw: _Mapping, index: int) -> float | str | After | None:
    value = raw.get("as_of")
    if value is None:
        return None
    if isinstance(value, _Mapping) and set(value) == {"after"} and isinstance(value["after"], str):
        return After(value["after"])
    if isinstance(value, dt.datetime):  # YAML reads an unquoted date-time itself
        if value.utcoffset() is None:
            raise ScenarioError(path, raw.line, f"step {index}: as_of needs its UTC offset (…Z or …+01:00)")
        return value.timestamp()
    if isinstance(value, (int, float, str)) and not isinstance(value, bool):
        return value
    raise ScenarioError(path, raw.line, f"step {index}: as_of is a time or {{after: STEP_ID}}, not {value!r}")


def _check_references(path: Path, steps: tuple[Step, ...]) -> None:
    seen: set[str] = set()
    for index, step in enumerate(steps, 1):
        if isinstance(step.as_of, After) and step.as_of.step not in seen:
            raise ScenarioError(path, step.line, f"step {index}: as_of after {step.as_of.step!r}: "
                                                 f"no earlier step has that id")
        if step.id is not None:
            if step.id in seen:
                raise ScenarioError(path, step.line, f"step {index}: id {step.id!r} is taken by an earlier step")
            seen.add(step.id)


def _no_unknown_keys(path: Path, mapping: _Mapping, allowed: set[str], what: str) -> None:
    unknown = sorted(str(key) for key in mapping if key not in allowed)
    if unknown:
        raise ScenarioError(path, mapping.line, f"{what}: unknown key {unknown[0]!r} "
                                                f"(known: {', '.join(sorted(allowed))})")


def _text(path: Path, mapping: _Mapping, key: str, default: str | None) -> str | None:
    value = mapping.get(key, default)
    if value is not None and not isinstance(value, str):
        raise ScenarioError(path, mapping.line, f"{key} is text, not {value!r}")
    return value


def _files(path: Path, document: _Mapping, key: str) -> tuple[Path, ...]:
    """`key`'s files, relative to the scenario's folder; each must exist."""
    names = document.get(key, [])
    if not isinstance(names, list) or not all(isinstance(name, str) for name in names):
        raise ScenarioError(path, document.line, f"{key} is a list of file names")
    files = tuple((path.parent / name).resolve() for name in names)
    for name, file in zip(names, files):
        if not file.is_file():
            raise ScenarioError(path, document.line, f"{key}: no file {name} (looked for {file})")
    return files
