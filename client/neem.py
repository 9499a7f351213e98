"""The tells that record episodes, actions and verifications (pure functions, no I/O).

Every IRI in these tells is minted here, by the client, as
`http://www.semanticweb.org/smile/ontologies/2022/2/TraceBot#<Class>_<uuid4 hex>`, never by
the server's `new_iri`. That is what makes the outbox safe:

- A tell is self-contained: it needs no binding from an earlier reply, so the action's end can
  be queued while its start is still queued, and queued tells replay in order without anyone
  substituting IRIs afterwards.
- A tell is idempotent: telling the same facts twice merges them (the KB's projection rule), so
  a tell whose reply was lost (a timeout after the request left) can simply be sent again.
  With `new_iri` it might have created a second action under a second IRI.
- Online and offline use the same code path, so an action begun online and ended offline (or
  the reverse) needs no special case. Times are the robot's clock when things happened, not the
  server's when the outbox was flushed.

Vocabulary (DUL/SOMA through the query language's activity predicates, plus TraceBot terms):

| fact                                     | query                                                  |
|------------------------------------------|--------------------------------------------------------|
| episode                                  | `is_episode(E)`, `triple(E, rdfs:label, "name")`       |
| action, its type and label               | `has_type(A, dul:'Action')`, `triple(A, rdfs:label, "fn")` |
| task                                     | `has_type(T, dul:'Task')`, `has_type(T, Class)`, `executes_task(A, T)` |
| participants                             | `has_participant(A, P)`                                |
| hierarchy                                | `has_subevent(Parent, A)` (Parent: enclosing action or the episode) |
| begin, end                               | `event_interval(A, Begin, _)`, later `event_interval(A, _, End)` |
| input / output                           | `triple(A, tracebot:hasInputParameter, P)` / `tracebot:hasOutputParameter`, with `has_type(P, tracebot:'Parameter')`, `triple(P, tracebot:has_param_id, "name")`, `triple(P, dul:hasDataValue, Value)` |
| outcome                                  | `action_succeeded(A)`, or `action_failed(A)` and `triple(A, tracebot:hasException, "ValueError: ...")` |
| verification                             | an action also typed `tracebot:'Verify'`, with `tracebot:hasVerificationResult` (boolean), `tracebot:hasVerificationScore`, `tracebot:hasEvidence`; with `verifies=`, `isVerifiedBy(Step, V)` (closed) and `verifies(V, Step)` |
| the run's world state                    | `triple(E, tracebot:hasWorldState, S)`, `has_type(S, tracebot:'WorldState')`, `tracebot:hasBatch`/`hasLot`/`hasSample`/`hasOperator` strings, `closed(triple(S, tracebot:has_fluent, _))` |
| a fluent of it                           | `has_fluent(S, F)`, `about(F, X)` (closed), `has_fluent_type(F, "Free_graspable")`, `has_truth_value(F, Bool) since T` (the old value `until T`), `triple(F, tracebot:isObservedBy, V) since T` |
| objects the process rules read           | `triple(A, tracebot:has_parameter, X)`, closed, and `closed(triple(A, dul:executesTask, _))` |
| the feasibility asked before running     | `tracebot:feasibilityAnswer`, `feasibilityExplanation` (JSON), `feasibilityPolicy`, `feasibilityDecision` strings |
| a learned model's verdict                | `triple(V, tracebot:modelDigest, "hex")`, `tracebot:trainedOn "simulated"`, `tracebot:trainingDataDigest "hex"` (`provenance_facts`) |

Parameter values: `str`, `int`, `float`, `bool` and `IRI` are stored as the literal (or resource)
itself; anything else as a string, its JSON text when it has one, else its `repr()`. Strings
longer than `MAX_TEXT` characters are cut and end in `…`, so one huge argument (an image)
cannot make the whole action exceed the server's body limit.
"""

from __future__ import annotations

import hashlib
import json
import uuid
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from .values import IRI, TRACEBOT, TypedLiteral, atom, resource, string, to_text

MAX_TEXT = 10_000


def mint(class_name: str) -> IRI:
    """A fresh IRI in the TraceBot namespace named after a class: `...TraceBot#Grasping_<uuid>`."""
    local = IRI(class_name).local_name if ("#" in class_name or "/" in class_name) else class_name
    local = local.split(":")[-1] or "Entity"
    return IRI(f"{TRACEBOT}{local}_{uuid.uuid4().hex}")


def _cut(text: str) -> str:
    return text if len(text) <= MAX_TEXT else text[: MAX_TEXT - 1] + "…"


def literal(value: Any) -> str:
    """Query text storing `value` as a parameter value (see the module docstring)."""
    if isinstance(value, IRI):
        return atom(value)
    if isinstance(value, str):
        return string(_cut(value))
    if isinstance(value, (bool, int, float, TypedLiteral)):
        return to_text(value)
    try:
        text = json.dumps(value, ensure_ascii=False, allow_nan=False)
    except (TypeError, ValueError):
        text = repr(value)
    return string(_cut(text))


def failure_text(exc: BaseException) -> str:
    """How an exception is recorded: `"ValueError: message"` (just the type when there is no message)."""
    message = str(exc)
    name = type(exc).__qualname__
    return _cut(f"{name}: {message}" if message else name)


def project(facts: Iterable[str]) -> str:
    return "kb_project([" + ", ".join(facts) + "])"


def _parameters(action: IRI, prop: str, params: Sequence[tuple[IRI, str, Any]]) -> list[str]:
    facts = []
    for iri, name, value in params:
        p = atom(iri)
        facts += [
            f"triple({atom(action)}, {prop}, {p})",
            f"has_type({p}, tracebot:'Parameter')",
            f"triple({p}, tracebot:has_param_id, {string(name)})",
            f"triple({p}, dul:hasDataValue, {literal(value)})",
        ]
    return facts


#: The context a lab records with a run, and the properties of its world state that hold it.
CONTEXT = {"batch": "tracebot:hasBatch", "lot": "tracebot:hasLot", "sample": "tracebot:hasSample",
           "operator": "tracebot:hasOperator"}


def episode_start(episode: IRI, name: str, begin: float, state: IRI | None = None,
                  context: Mapping[str, str] | None = None) -> str:
    """The episode, its name and its begin; with `state`, its own world state and context
    (`CONTEXT` keys). Its fluents are closed: those the episode tells are all it has (a fluent
    whose value is not known is told with none, see `fluent_change`)."""
    e = atom(episode)
    facts = [f"is_episode({e})", f"triple({e}, rdfs:label, {string(name)})",
             f"event_interval({e}, {to_text(begin)}, _)"]
    if state is not None:
        s = atom(state)
        facts += [f"has_type({s}, tracebot:'WorldState')", f"triple({e}, tracebot:hasWorldState, {s})",
                  f"closed(triple({s}, tracebot:has_fluent, _))"]
        facts += [f"triple({s}, {CONTEXT[key]}, {string(str(value))})" for key, value in (context or {}).items()]
    return project(facts)


def fluent(state: IRI, fluent_type: str, about: str) -> IRI:
    """The one fluent of `state` of this type about this object (the same IRI every time, so a
    change needs no lookup): `...TraceBot#Fluent_<digest>`."""
    digest = hashlib.sha256(f"{state}\n{fluent_type}\n{resource(about)}".encode()).hexdigest()[:32]
    return IRI(f"{TRACEBOT}Fluent_{digest}")


def fluent_change(state: IRI, fluent_type: str, about: str, value: bool | None, at: float, *,
                  previous: bool | None = None, observed_by: IRI | None = None,
                  previous_observer: IRI | None = None, new: bool = True) -> str:
    """A fluent of `state` takes `value` at `at` (None: unknown from then on): the previous
    value and observer end at `at`, the new ones begin there. `new` tells the fluent itself too."""
    f, t = atom(fluent(state, fluent_type, about)), to_text(at)
    facts = []
    if new:
        facts += [f"has_type({f}, tracebot:'StateFluent')", f"triple({atom(state)}, tracebot:has_fluent, {f})",
                  f"triple({f}, tracebot:about, {resource(about)})", f"closed(triple({f}, tracebot:about, _))",
                  f"triple({f}, tracebot:has_fluent_type, {string(fluent_type)})"]
    if previous is not None:
        facts.append(f"triple({f}, tracebot:has_truth_value, {to_text(previous)}) until {t}")
    if previous_observer is not None:
        facts.append(f"triple({f}, tracebot:isObservedBy, {atom(previous_observer)}) until {t}")
    if value is not None:
        facts.append(f"triple({f}, tracebot:has_truth_value, {to_text(value)}) since {t}")
    if observed_by is not None:
        facts.append(f"triple({f}, tracebot:isObservedBy, {atom(observed_by)}) since {t}")
    return project(facts)


def explanation_text(explanation: Mapping[str, Any]) -> str:
    """An explanation as JSON text of at most `MAX_TEXT` characters: whole when it fits, else
    without its `fact` items (the rules, gaps, refutations and conflicts stay), marked `"cut"`."""
    text = json.dumps(dict(explanation), ensure_ascii=False, separators=(",", ":"))
    if len(text) <= MAX_TEXT:
        return text
    kept = [item for item in explanation.get("because", []) if "fact" not in item]
    text = json.dumps({"truth": explanation.get("truth"), "because": kept, "cut": True}, ensure_ascii=False,
                      separators=(",", ":"))
    return text if len(text) <= MAX_TEXT else json.dumps({"truth": explanation.get("truth"), "cut": True})


def feasibility(action: IRI, truth: str, explanation: Mapping[str, Any], policy: str, decision: str) -> str:
    """What `check_feasible` asked before the action ran (`truth`, its explanation), the policy
    for unknown, and what it did: `"ran"`, `"warned"` or `"refused"`."""
    a = atom(action)
    return project([f"triple({a}, tracebot:feasibilityAnswer, {string(truth)})",
                    f"triple({a}, tracebot:feasibilityExplanation, {string(explanation_text(explanation))})",
                    f"triple({a}, tracebot:feasibilityPolicy, {string(policy)})",
                    f"triple({a}, tracebot:feasibilityDecision, {string(decision)})"])


def episode_end(episode: IRI, end: float, failure: str | None = None) -> str:
    """The episode's end, and the exception that ended it, if any."""
    e = atom(episode)
    facts = [f"event_interval({e}, _, {to_text(end)})"]
    if failure is not None:
        facts.append(f"triple({e}, tracebot:hasException, {string(failure)})")
    return project(facts)


def action_facts(action: IRI, task: IRI, task_class: str, parent: IRI, label: str,
                 participants: Sequence[str], inputs: Sequence[tuple[IRI, str, Any]],
                 extra_types: Sequence[str] = (), objects: Sequence[str] = ()) -> list[str]:
    """The facts that exist as soon as the action begins (everything but times and outcome).

    `objects` are what the process rules read as its parameters (`tracebot:has_parameter`);
    with them, its parameters and its task are closed, so that a rule body can be refuted."""
    a, t = atom(action), atom(task)
    facts = [f"has_type({a}, dul:'Action')"]
    facts += [f"has_type({a}, {resource(c)})" for c in extra_types]
    facts += [f"triple({a}, rdfs:label, {string(label)})",
              f"has_type({t}, dul:'Task')", f"has_type({t}, {resource(task_class)})",
              f"executes_task({a}, {t})", f"has_subevent({atom(parent)}, {a})"]
    facts += [f"has_participant({a}, {resource(p)})" for p in participants]
    facts += _parameters(action, "tracebot:hasInputParameter", inputs)
    if objects:
        facts += [f"triple({a}, tracebot:has_parameter, {resource(o)})" for o in objects]
        facts += [f"closed(triple({a}, tracebot:has_parameter, _))", f"closed(triple({a}, dul:executesTask, _))"]
    return facts


def action_start(action: IRI, task: IRI, task_class: str, parent: IRI, label: str,
                 participants: Sequence[str], inputs: Sequence[tuple[IRI, str, Any]], begin: float,
                 types: Sequence[str] = (), objects: Sequence[str] = ()) -> str:
    """The action, its task, participants, inputs, place in the hierarchy and begin; `types` are
    more classes of it (e.g. `tracebot:PlanStep`), `objects` its parameters (see `action_facts`)."""
    facts = action_facts(action, task, task_class, parent, label, participants, inputs, types, objects)
    facts.append(f"event_interval({atom(action)}, {to_text(begin)}, _)")
    return project(facts)


def action_end(action: IRI, outputs: Sequence[tuple[IRI, str, Any]], end: float,
               failure: str | None = None) -> str:
    """The action's outputs, end and outcome (failed with `failure`, or succeeded)."""
    a = atom(action)
    facts = _parameters(action, "tracebot:hasOutputParameter", outputs)
    facts.append(f"event_interval({a}, _, {to_text(end)})")
    if failure is None:
        facts.append(f"action_succeeded({a})")
    else:
        facts += [f"action_failed({a})", f"triple({a}, tracebot:hasException, {string(failure)})"]
    return project(facts)


def verification(action: IRI, task: IRI, task_class: str, parent: IRI, name: str, result: bool,
                 score: float | None, evidence: Sequence[Any], participants: Sequence[str],
                 inputs: Sequence[tuple[IRI, str, Any]], begin: float, end: float,
                 verifies: str | None = None, types: Sequence[str] = ()) -> str:
    """A whole verification action in one tell: it ran (succeeded) and found `result`.

    With `verifies`, it is *the* verification of that action (`isVerifiedBy`, closed), which
    is what the process rules read to decide the action's success."""
    a = atom(action)
    facts = action_facts(action, task, task_class, parent, name, participants, inputs,
                         extra_types=("tracebot:Verify", *types))
    facts.append(f"triple({a}, tracebot:hasVerificationResult, {to_text(bool(result))})")
    if score is not None:
        facts.append(f"triple({a}, tracebot:hasVerificationScore, {to_text(float(score))})")
    facts += [f"triple({a}, tracebot:hasEvidence, {literal(item)})" for item in evidence]
    facts += [f"event_interval({a}, {to_text(begin)}, {to_text(end)})", f"action_succeeded({a})"]
    if verifies is not None:
        facts += verification_link(verifies, action)
    return project(facts)


def verification_link(verifies: str, verification: IRI) -> list[str]:
    """The facts making `verification` *the* verification of `verifies` (closed)."""
    v, a = resource(verifies), atom(verification)
    return [f"triple({v}, tracebot:isVerifiedBy, {a})", f"triple({a}, tracebot:verifies, {v})",
            f"closed(triple({v}, tracebot:isVerifiedBy, _))"]


PROVENANCE_PROPERTIES = {"model_digest": "tracebot:modelDigest", "trained_on": "tracebot:trainedOn",
                         "dataset_digest": "tracebot:trainingDataDigest"}


def provenance_facts(verification: IRI, provenance: dict[str, str]) -> list[str]:
    """A learned model's provenance on its verdict: `tracebot:modelDigest`, `tracebot:trainedOn`
    ("simulated", "recorded", "mixed", "unknown") and `tracebot:trainingDataDigest`."""
    a = atom(verification)
    return [f"triple({a}, {PROVENANCE_PROPERTIES[k]}, {string(str(v))})"
            for k, v in provenance.items() if k in PROVENANCE_PROPERTIES]

