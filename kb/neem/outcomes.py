"""The one outcome vocabulary of episodes, actions and verifications.

Two questions, two sets of words, defined here and nowhere else:

- **Execution state** (did it run to its end?), for every action and for the episode itself,
  in SOMA's words (`soma:ExecutionState_*`): `succeeded`, `failed`, `cancelled`, `paused`,
  `pending`, `running` (SOMA's `Active`, or no end told yet), and `unknown` (ended, but no
  state told). A verification *action* is an action like any other: it ran, so it has
  `succeeded` even when it found the condition false.
- **Verdict** (did the verified condition hold?), for verification actions only, from
  `tracebot:hasVerificationResult`: `passed` (true), `failed` (false), `undecided` (no boolean
  result).

An episode's state is `running` without an end, `failed` when it ended with an exception or
one of its actions failed, else `succeeded`. A failed verdict does not make the episode
failed: verdicts are counted on their own (`verifications_failed`).

Every view derives from these functions: `GET /neems` (through `episodes.list_episodes`),
the episode tree (`episodes.tree`), the audit report, the exports, and so the REPL's
`:neems`, which prints what `GET /neems` answers.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

SOMA = "http://www.ease-crc.org/ont/SOMA.owl#"

SUCCEEDED = "succeeded"
FAILED = "failed"
CANCELLED = "cancelled"
PAUSED = "paused"
PENDING = "pending"
RUNNING = "running"
UNKNOWN = "unknown"

#: SOMA's execution-state individuals and the word each reads as.
SOMA_STATES: dict[str, str] = {
    SOMA + "ExecutionState_Succeeded": SUCCEEDED,
    SOMA + "ExecutionState_Failed": FAILED,
    SOMA + "ExecutionState_Cancelled": CANCELLED,
    SOMA + "ExecutionState_Paused": PAUSED,
    SOMA + "ExecutionState_Pending": PENDING,
    SOMA + "ExecutionState_Active": RUNNING,
}
#: Every execution state, in the order views list them.
STATES: tuple[str, ...] = (SUCCEEDED, FAILED, CANCELLED, PAUSED, PENDING, RUNNING, UNKNOWN)
#: What an episode's state can be.
EPISODE_STATES: tuple[str, ...] = (SUCCEEDED, FAILED, RUNNING)

PASSED = "passed"
UNDECIDED = "undecided"
#: Every verdict of a verification, in the order views list them.
VERDICTS: tuple[str, ...] = (PASSED, FAILED, UNDECIDED)


def action_state(state_iris: Iterable[str], end: float | None) -> str:
    """An action's execution state from its `soma:hasExecutionState` values and its end.

    The first told state SOMA names decides; a state of another vocabulary reads `unknown`."""
    for iri in state_iris:
        return SOMA_STATES.get(iri, UNKNOWN)
    return RUNNING if end is None else UNKNOWN


def episode_state(end: float | None, exception: Any, failed_actions: int) -> str:
    """`running` without an end; `failed` with an exception or a failed action; else `succeeded`."""
    if end is None:
        return RUNNING
    return FAILED if exception is not None or failed_actions else SUCCEEDED


def verdict(result: Any) -> str:
    """A verification's verdict from its `tracebot:hasVerificationResult` value (JSON-encoded:
    a boolean, or `{"@value", "@type"}` for a typed literal)."""
    if isinstance(result, dict) and "@value" in result:
        result = {"true": True, "1": True, "false": False, "0": False}.get(str(result["@value"]).strip())
    if result is True:
        return PASSED
    if result is False:
        return FAILED
    return UNDECIDED


def tally(nodes: Iterable[dict[str, Any]]) -> dict[str, Any]:
    """Counts over tree nodes (`episodes.tree`'s actions, the episode itself excluded).

    `actions`, `succeeded`, `failed`, `verifications`, `verifications_passed` and
    `verifications_failed`, the numbers
    `GET /neems` lists, plus `states` (every execution state: its count) and `verdicts`
    (every verdict: its count)."""
    states = dict.fromkeys(STATES, 0)
    verdicts = dict.fromkeys(VERDICTS, 0)
    for node in nodes:
        states[node["state"]] = states.get(node["state"], 0) + 1
        if node.get("verification") is not None:
            verdicts[node["verification"]["verdict"]] += 1
    return {"actions": sum(states.values()), "succeeded": states[SUCCEEDED], "failed": states[FAILED],
            "verifications": sum(verdicts.values()), "verifications_passed": verdicts[PASSED],
            "verifications_failed": verdicts[FAILED],
            "states": states, "verdicts": verdicts}


def describe(counts: dict[str, Any]) -> str:
    """The counts in words, as the report prints them:
    `5 actions: 4 succeeded, 1 failed; 2 verifications: 1 passed, 1 failed`."""
    def part(n: int, noun: str, by: dict[str, int]) -> str:
        words = ", ".join(f"{k} {w}" for w, k in by.items() if k)
        return f"{n} {noun}{'' if n == 1 else 's'}" + (f": {words}" if words else "")

    text = part(counts["actions"], "action", counts["states"])
    if counts["verifications"]:
        text += "; " + part(counts["verifications"], "verification", counts["verdicts"])
    return text
