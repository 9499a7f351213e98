"""Traced skill actions without ROS: the YAML configuration, and each goal's NEEM tells.

The tracer (`skill_node`) follows the goal, status and result topics of the robot's own
actionlib actions and records each goal as a NEEM action, with the tells `ep.traceable`
makes (`tracekb.client.neem`): the action and its task (typed with the configured class),
participants and input parameters from configured goal fields, its begin, and at its end the
output parameters from configured result fields and the outcome: succeeded; failed with
`"aborted: <status text>"` or `"rejected: <status text>"`; preempted, which is SOMA's
`ExecutionState_Cancelled` with `"preempted: <status text>"`.

```yaml
episode: sterility-test-42        # the episode the actions are sub-events of (default "ros skills")
actions:
  /pick:                          # the action's namespace: /pick/goal, /pick/status, /pick/result
    type: skill_msgs/Pick         # its ROS type (the .action's package/Name)
    task: soma:Grasping           # the class of each goal's task
    participants: [object]        # goal fields naming participants (IRIs, prefix:local or local names)
    parameters: [force]           # goal fields recorded as input parameters
    results: [grasped]            # result fields recorded as output parameters
    types: [tracebot:PlanStep]    # more classes of the action itself, which rules may read
    step_parameters: [object]     # goal fields told as tracebot:has_parameter (closed)
    gate: refuse                  # ask is_feasible first; for unknown: refuse, warn or run
```

A field is a name or a dotted path (`target.pose.position.x`).  A bad file is refused with
`ConfigError("<file>:<line>: <what>")`.  This module imports no ROS.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tracekb.client import neem
from tracekb.client.tracing import POLICIES
from tracekb.client.values import IRI, atom, resource, string, to_text

DEFAULT_EPISODE = "ros skills"
_KEYS = {"type", "task", "participants", "parameters", "results", "types", "step_parameters", "gate"}
_LISTS = ("participants", "parameters", "results", "types", "step_parameters")
# actionlib_msgs/GoalStatus
PREEMPTED, SUCCEEDED, ABORTED, REJECTED, RECALLED = 2, 3, 4, 5, 8
TERMINAL = {PREEMPTED: "preempted", SUCCEEDED: "succeeded", ABORTED: "aborted", REJECTED: "rejected",
            RECALLED: "preempted"}
CANCELLED = "soma:'ExecutionState_Cancelled'"


class ConfigError(ValueError):
    """A skill configuration that cannot be used: `<file>:<line>: <what>`."""


@dataclass(frozen=True)
class Skill:
    """One traced action namespace."""

    namespace: str
    type: str
    task: str
    line: int
    participants: tuple[str, ...] = ()
    parameters: tuple[str, ...] = ()
    results: tuple[str, ...] = ()
    types: tuple[str, ...] = ()
    step_parameters: tuple[str, ...] = ()
    gate: str | None = None  # the policy for unknown, or None: not gated


@dataclass(frozen=True)
class SkillConfig:
    path: str
    episode: str
    skills: tuple[Skill, ...]

    def error(self, skill: Skill, what: str) -> ConfigError:
        return ConfigError(f"{self.path}:{skill.line}: {what}")


def load_config(path: str | Path) -> SkillConfig:
    """The configuration in `path`; raises `ConfigError` naming the line of the first problem."""
    import yaml

    name = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{name}: cannot read it ({exc})") from None
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = mark.line + 1 if mark is not None else 1
        raise ConfigError(f"{name}:{line}: not YAML: {getattr(exc, 'problem', None) or exc}") from None

    def fail(node: Any, what: str) -> ConfigError:
        return ConfigError(f"{name}:{node.start_mark.line + 1}: {what}")

    def scalar(node: Any, what: str) -> str:
        if not isinstance(node, yaml.ScalarNode) or not str(node.value).strip():
            raise fail(node, f"{what} must be a non-empty string")
        return str(node.value).strip()

    def mapping(node: Any, what: str) -> list[tuple[Any, Any]]:
        if not isinstance(node, yaml.MappingNode):
            raise fail(node, f"{what} must be a mapping")
        keys = [scalar(k, "a key") for k, _ in node.value]
        for (k, _), key in zip(node.value, keys):
            if keys.count(key) > 1:
                raise fail(k, f"{key!r} is given twice")
        return node.value

    if root is None:
        raise ConfigError(f"{name}:1: the file is empty; it needs `actions:`")
    top = {scalar(k, "a key"): (k, v) for k, v in mapping(root, "the file")}
    for key, (k, _) in top.items():
        if key not in ("episode", "actions"):
            raise fail(k, f"unknown key {key!r} (episode, actions)")
    if "actions" not in top:
        raise fail(root, "the file needs `actions:`, a mapping of action namespaces")
    episode = scalar(top["episode"][1], "episode") if "episode" in top else DEFAULT_EPISODE
    skills = []
    for k, v in mapping(top["actions"][1], "actions"):
        namespace = "/" + scalar(k, "an action namespace").strip("/")
        if namespace == "/" or any(c.isspace() for c in namespace):
            raise fail(k, f"{k.value!r} is not an action namespace")
        entries = {scalar(ek, "a key"): ev for ek, ev in mapping(v, f"action {namespace}")}
        for ek, _ in v.value:
            if ek.value not in _KEYS:
                raise fail(ek, f"unknown key {ek.value!r} of action {namespace} ({', '.join(sorted(_KEYS))})")
        for required in ("type", "task"):
            if required not in entries:
                raise fail(k, f"action {namespace} needs `{required}:`")
        kind = scalar(entries["type"], "type")
        if kind.count("/") != 1 or not all(kind.split("/")):
            raise fail(entries["type"], f"type must be package/Name of an action, not {kind!r}")
        lists: dict[str, tuple[str, ...]] = {}
        for key in _LISTS:
            node = entries.get(key)
            if node is None:
                continue
            if not isinstance(node, yaml.SequenceNode):
                raise fail(node, f"{key} of action {namespace} must be a list of field names")
            lists[key] = tuple(scalar(item, f"an item of {key}") for item in node.value)
        gate = None
        if "gate" in entries:
            gate = scalar(entries["gate"], "gate")
            if gate not in POLICIES:
                raise fail(entries["gate"], f"gate must be the policy for unknown: {', '.join(POLICIES)}, not {gate!r}")
        skills.append(Skill(namespace, kind, scalar(entries["task"], "task"), k.start_mark.line + 1,
                            gate=gate, **lists))
    if not skills:
        raise fail(top["actions"][1], "actions lists no action")
    return SkillConfig(name, episode, tuple(skills))


def field_value(message: Any, path: str) -> Any:
    """The value of a dotted field of a ROS message, as plain values (messages as dicts,
    times and durations in seconds); raises `AttributeError` for a field it does not have."""
    value = message
    for part in path.split("."):
        if part not in getattr(value, "__slots__", ()):
            raise AttributeError(f"no field {path!r}")
        value = getattr(value, part)
    return plain(value)


def plain(value: Any) -> Any:
    if hasattr(value, "to_sec") and hasattr(value, "secs"):  # genpy Time and Duration
        return value.to_sec()
    if hasattr(value, "__slots__") and hasattr(value, "_type"):
        return {name: plain(getattr(value, name)) for name in value.__slots__}
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value


def has_field(cls: type, path: str) -> bool:
    """Whether a message class has the dotted field `path` (through its nested message types)."""
    message: Any = cls()
    for part in path.split("."):
        if part not in getattr(message, "__slots__", ()):
            return False
        message = getattr(message, part)
    return True


def _cut(text: str) -> str:
    """A status text as long as the client lets an exception's text be (`neem.MAX_TEXT`)."""
    return text if len(text) <= neem.MAX_TEXT else text[: neem.MAX_TEXT - 1] + "…"


def _names(value: Any) -> list[str]:
    items = value if isinstance(value, list) else [value]
    return [str(v) for v in items if str(v).strip()]


@dataclass
class GoalRecord:
    """One goal of a traced action, from its start tell to its end tell."""

    skill: Skill
    goal_id: str
    episode: IRI
    begin: float
    participants: list[str]
    inputs: list[tuple[str, Any]]
    step_parameters: list[str]
    action: IRI = field(default_factory=lambda: neem.mint("Action"))
    outputs: list[tuple[IRI, str, Any]] = field(default_factory=list)
    last_status: tuple[int, str] | None = None  # (status, text) last seen in the status list

    @classmethod
    def of_goal(cls, skill: Skill, goal_id: str, goal: Any, episode: IRI, begin: float) -> GoalRecord:
        participants = [p for f in skill.participants for p in _names(field_value(goal, f))]
        steps = [p for f in skill.step_parameters for p in _names(field_value(goal, f))]
        inputs = [(f, field_value(goal, f)) for f in skill.parameters]
        return cls(skill, goal_id, episode, begin, participants, inputs, steps)

    def output(self, name: str, value: Any) -> None:
        self.outputs.append((neem.mint("Parameter"), name, value))

    def start_query(self) -> str:
        """The tell of `ep.traceable`'s start, with the configured extra types and step parameters."""
        task = neem.mint(self.skill.task)
        facts = neem.action_facts(self.action, task, self.skill.task, self.episode, self.skill.namespace,
                                  self.participants,
                                  [(neem.mint("Parameter"), name, value) for name, value in self.inputs],
                                  extra_types=self.skill.types)
        a = atom(self.action)
        facts += [f"triple({a}, tracebot:has_parameter, {resource(p)})" for p in self.step_parameters]
        if self.skill.gate is not None or self.step_parameters:
            # What the precondition rules read is all there is: one task, these parameters.
            facts += [f"closed(triple({a}, dul:executesTask, _))", f"closed(triple({a}, tracebot:has_parameter, _))"]
        facts.append(f"event_interval({a}, {to_text(self.begin)}, _)")
        return neem.project(facts)

    def end_query(self, status: int, text: str, end: float) -> str:
        """The end tell for a terminal actionlib status (see the module docstring); -1 is lost."""
        outcome = TERMINAL.get(status, "lost")
        if outcome == "succeeded":
            if text:
                self.output("status_text", text)
            return neem.action_end(self.action, self.outputs, end)
        failure = _cut(f"{outcome}: {text}" if text else outcome)
        if outcome != "preempted":
            return neem.action_end(self.action, self.outputs, end, failure)
        a = atom(self.action)
        # action_end's output facts (the client's own vocabulary), with SOMA's cancelled state.
        facts = neem._parameters(self.action, "tracebot:hasOutputParameter", self.outputs)
        facts += [f"event_interval({a}, _, {to_text(end)})", f"triple({a}, soma:hasExecutionState, {CANCELLED})",
                  f"triple({a}, tracebot:hasException, {string(failure)})"]
        return neem.project(facts)

    def refused_query(self, truth: str, policy: str, end: float) -> str:
        """The end tell of a goal the gate refused: failed, `"refused: ..."`."""
        return neem.action_end(self.action, self.outputs, end, refusal_text(self.action, truth, policy))

    def feasibility_query(self, truth: str, policy: str, decision: str, explanation: Any) -> str:
        """What the gate asked and did, recorded as `ep.traceable(check_feasible=True)` records it
        (`tracebot:feasibilityAnswer`, `…Explanation`, `…Policy`, `…Decision`)."""
        return neem.feasibility(self.action, truth, explanation or {}, policy, decision)


def feasibility_query(action: IRI) -> str:
    return f"is_feasible({atom(action)})"


def decide(truth: str, policy: str) -> str:
    """The gate's decision, in `ep.traceable`'s words: `ran` (true, or unknown under `run`),
    `refused` (false, or unknown under `refuse`) or `warned` (unknown under `warn`: runs, with a
    warning)."""
    if truth == "true":
        return "ran"
    if truth == "unknown" and policy != "refuse":
        return "warned" if policy == "warn" else "ran"
    return "refused"


def refusal_text(action: IRI, truth: str, policy: str) -> str:
    if truth == "false":
        return f"refused: {feasibility_query(action)} is false"
    return f"refused: {feasibility_query(action)} is {truth} and the gate's policy for unknown is {policy}"
