"""The exception and warning types of the client."""

from __future__ import annotations

from typing import Any

#: `KBError.type` when no HTTP reply arrived (refused, reset, DNS, ...).
CONNECTION_ERROR = "connection_error"
#: `KBError.type` when the client's own timeout expired.
TIMEOUT = "timeout"


class KBError(Exception):
    """Any failed call: a non-2xx reply, or no reply at all.

    - `status`: the HTTP status, or `None` when no reply arrived (then `type` is
      `"connection_error"` or `"timeout"`).
    - `type`: the server's error type from `{"error": {"type", "message"}}`
      (`syntax_error`, `existence_error`, `authentication_error`, `permission_error`,
      `time_limit_exceeded`, ...), or `"http_error"` when the reply had no such body.
    - `message`: the server's message (or a description of the transport failure).
    """

    def __init__(self, status: int | None, type: str, message: str) -> None:
        super().__init__(f"{type}: {message}" if status is None else f"{status} {type}: {message}")
        self.status = status
        self.type = type
        self.message = message

    def __reduce__(self) -> tuple[type[KBError], tuple[int | None, str, str]]:
        return (type(self), (self.status, self.type, self.message))

    @property
    def unreachable(self) -> bool:
        """True when no reply arrived: the KB may be down, the network broken, or slow."""
        return self.status is None

    @property
    def transient(self) -> bool:
        """True when the same request may succeed later without being changed.

        No reply, 5xx, 408 (time limit), 429, and 401/403 (a token an operator can fix).
        A 400 or 413 is the request's own fault and stays so.
        """
        return self.status is None or self.status >= 500 or self.status in (401, 403, 408, 429)


class UnknownClassWarning(UserWarning):
    """A traced action names a class the service's loaded ontology does not define
    (`is_class` is not true): likely a typo. The action is recorded with it all the same,
    since the knowledge base is open-world."""


class UnknownClassError(ValueError):
    """The same, refused: the service runs with `--gmp`. Raised before anything of the action
    is told. `cls` is the class as given, `suggestion` the nearest known class (or None)."""

    def __init__(self, message: str, cls: str, suggestion: str | None) -> None:
        super().__init__(message)
        self.cls = cls
        self.suggestion = suggestion


class ActionNotFeasible(Exception):
    """`ep.traceable(..., check_feasible=True)` refused to run an action: `is_feasible` was
    false, or unknown under `on_unknown="refuse"`. Raised before the robot's function runs, after
    the refusal is recorded in the episode's NEEM.

    - `action`: the refused action's IRI (a `values.IRI`); `label`: its label.
    - `truth`: `"false"` or `"unknown"`; `explanation`: the KB's explanation (`{"truth",
      "because": [...]}`), which names the rules and facts, e.g. the verdict that set a fluent.
    - `policy`: the `on_unknown` policy in force.
    """

    def __init__(self, action: str, label: str, truth: str, explanation: dict[str, Any], policy: str) -> None:
        rules = sorted({str(item["rule"]) for item in explanation.get("because", []) if "rule" in item})
        why = f" (rules: {', '.join(rules)})" if rules else ""
        super().__init__(f"{label}: is_feasible({action}) is {truth}{why}; not run"
                         + (f" (on_unknown={policy!r})" if truth == "unknown" else ""))
        self.action = action
        self.label = label
        self.truth = truth
        self.explanation = explanation
        self.policy = policy

    def __reduce__(self) -> tuple[type[ActionNotFeasible], tuple[str, str, str, dict[str, Any], str]]:
        return (type(self), (self.action, self.label, self.truth, self.explanation, self.policy))


class FeasibilityWarning(UserWarning):
    """`check_feasible=True, on_unknown="warn"`: `is_feasible` was unknown and the action ran anyway."""
