"""Traceable actions: episodes, actions as decorators or context managers, verifications.

```python
with client.episode("sterility-test-42") as ep:
    @ep.traceable(task=soma.Grasping, participants=["canister_1"])
    def grasp(obj, force=3.0): ...

    grasp("canister_1")            # one action in the KB, a sub-event of the episode
```

Calling a traced function (or entering `with ep.traceable(...) as action:`) records, in two
tells (see `client.neem` for the exact facts):

- at the start: the action (`dul:Action`, labelled with the function's qualified name), a new
  task individual typed with `task`, the participants, every argument as an input parameter
  (defaults applied; `self`/`cls` skipped; `*args` items as `args[0]`, `args[1]`, ...;
  `**kwargs` items by their keys), the begin time, and `has_subevent(Parent, Action)`, where
  Parent is the enclosing traced action of the same episode (found through `contextvars`, so
  it follows threads started with `contextvars.copy_context()`, asyncio tasks and nesting), or
  the episode itself at top level;
- at the end: the return value as the output parameter `return` (unless it is `None`; in the
  context-manager form, whatever `action.output(name, value)` added), the end time, and
  `action_succeeded`, or `action_failed` with the exception (`"ValueError: message"`), which is
  then re-raised unchanged.

Classes are checked (`Episode.check_classes`): each episode asks `is_class` once per class
its traced actions and verifications name; an unknown one warns `UnknownClassWarning` with
the nearest known class, or raises `UnknownClassError` before anything is told when the
service runs with `--gmp`. An unreachable KB skips the check with one warning.

Names: `task` and `participants` are IRIs (`soma.Grasping`, `"http://..."`), prefixed names
(`"soma:Grasping"`, `"tracebot:canister_1"`) or bare local names, which mean the TraceBot
namespace (`"canister_1"` is `tracebot:canister_1`); see `values.resource`.

Nothing here waits for the network longer than the client's `record` does: every tell goes
through the client's durable outbox, in order, and is delivered when the KB answers.

World state: each episode has its own `tracebot:WorldState` (`ep.state`), with the run's
context (`client.episode(name, batch=..., lot=..., sample=..., operator=...)`); the process
rules read the fluents of the state of the run an action belongs to. `ep.tell_fluent` sets a
fluent; `ep.verify(..., kind="grasp")` (and the tactile and vision `tell_verdict`) sets the
fluents its verdict speaks about (`VERDICT_FLUENTS`), each naming the verification
(`tracebot:isObservedBy`), so the next grasp's `is_feasible` follows from the sensors.

Ask before acting: `ep.traceable(..., check_feasible=True, on_unknown="refuse")` tells the
action's start, asks `is_feasible` (with its explanation) before the function runs, records the
answer, the policy and the decision in the NEEM, and then runs it (true), refuses it (false:
the action ends failed and `ActionNotFeasible` is raised), or, when unknown, follows the
policy: `"refuse"` as false, `"warn"` runs it after a `FeasibilityWarning`, `"run"` runs it. A
KB that cannot be asked answers unknown. `objects=` and `types=` make the action one the process
rules judge (a `tracebot:PlanStep` with `tracebot:has_parameter` objects).

Sync or async: `KBClient.episode` gives an `Episode` (`with`), `AsyncKBClient.episode` an
`AsyncEpisode` (`async with`). Both trace sync and async functions. In an `Episode`, an async
traced function hands each tell to a worker thread, so the event loop keeps running. In an
`AsyncEpisode`, a sync traced function only queues its tells (a local SQLite write); the next
awaited tell of the episode, `await ep.flush()`, or the episode's end delivers them.
"""

from __future__ import annotations

import asyncio
import contextvars
import difflib
import functools
import inspect
import os
import sys
import time
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, TypeVar

from . import _http, neem
from .blobs import Blob
from .errors import ActionNotFeasible, FeasibilityWarning, KBError, UnknownClassError, UnknownClassWarning
from .namespaces import dul, owl, rdf, rdfs, soma, tracebot, xsd
from .values import IRI, atom, resource

if TYPE_CHECKING:
    from .async_client import AsyncKBClient
    from .sync_client import KBClient

F = TypeVar("F", bound=Callable[..., Any])

_episode: contextvars.ContextVar[_EpisodeBase | None] = contextvars.ContextVar("tracekb_episode", default=None)
_action: contextvars.ContextVar[Action | None] = contextvars.ContextVar("tracekb_action", default=None)

VERIFICATION_TASK = "tracebot:VerificationTask"
#: Classes listed to find the nearest known one to an unknown class (the bundled ontology has ~100).
MAX_CLASSES = 10_000
_PACKAGE = os.path.dirname(os.path.abspath(__file__))
_PREFIXES = {"tracebot": tracebot, "soma": soma, "dul": dul, "rdf": rdf, "rdfs": rdfs, "owl": owl, "xsd": xsd}

#: What `check_feasible` does when `is_feasible` is unknown.
POLICIES = ("refuse", "warn", "run")

#: What a verdict of each kind says about the world state: per result, the fluents it sets about
#: each participant (None: unknown from then on). A held grasp means the object is grasped, so
#: not free to grasp; a failed grasp leaves unknown where the object is (it may have moved); a
#: slip leaves both unknown. The rules then read them: the next grasp is infeasible, or unknown.
VERDICT_FLUENTS: dict[str, dict[bool, dict[str, bool | None]]] = {
    "grasp": {True: {"Free_graspable": False, "Grasped": True},
              False: {"Free_graspable": None, "Grasped": False}},
    "slip": {True: {},
             False: {"Free_graspable": None, "Grasped": None}},
    "graspable": {True: {"Free_graspable": True}, False: {"Free_graspable": False}},
}


def _user_level() -> int:
    """The `stacklevel` of the first caller outside this package, so that a warning names the
    robot's line, not ours."""
    frame = sys._getframe(1)
    level = 1
    while frame is not None and os.path.abspath(frame.f_code.co_filename).startswith(_PACKAGE + os.sep):
        frame = frame.f_back  # type: ignore[assignment]
        level += 1
    return level


def _short(iri: str) -> str:
    """An IRI with a built-in prefix where it has one: `soma:Grasping`."""
    for prefix, ns in _PREFIXES.items():
        if iri in ns:
            return f"{prefix}:{iri[len(ns.base):]}"
    return iri


def _shown(cls: str) -> str:
    return _short(cls) if isinstance(cls, IRI) or "://" in cls else cls


def _local(cls: str) -> str:
    return IRI(cls).local_name if "#" in cls or "/" in cls else cls.split(":")[-1]


def current_episode() -> Episode | AsyncEpisode | None:
    """The innermost episode entered in this context, if any."""
    return _episode.get()  # type: ignore[return-value]


def current_action() -> Action | None:
    """The innermost traced action running in this context, if any."""
    return _action.get()


def _parent(episode: _EpisodeBase) -> IRI:
    action = _action.get()
    return action.iri if action is not None and action.episode is episode else episode.iri


def _parameters(items: Iterable[tuple[str, Any]]) -> list[tuple[IRI, str, Any]]:
    return [(neem.mint("Parameter"), name, value) for name, value in items]


def call_inputs(fn: Callable[..., Any], args: Sequence[Any], kwargs: Mapping[str, Any]) -> list[tuple[str, Any]]:
    """The arguments of a call by parameter name, defaults applied (see the module docstring)."""
    try:
        signature = inspect.signature(fn)
        bound = signature.bind(*args, **kwargs)
    except (TypeError, ValueError):  # no signature, or a call that is about to raise TypeError
        return [(f"args[{i}]", v) for i, v in enumerate(args)] + list(kwargs.items())
    bound.apply_defaults()
    inputs: list[tuple[str, Any]] = []
    for name, value in bound.arguments.items():
        kind = signature.parameters[name].kind
        if name in ("self", "cls") and kind is not inspect.Parameter.KEYWORD_ONLY:
            continue
        if kind is inspect.Parameter.VAR_POSITIONAL:
            inputs += [(f"{name}[{i}]", v) for i, v in enumerate(value)]
        elif kind is inspect.Parameter.VAR_KEYWORD:
            inputs += list(value.items())
        else:
            inputs.append((name, value))
    return inputs


class Action:
    """A traced action while it runs: `iri`, `task` (its task individual), `parent`, `episode`."""

    def __init__(self, episode: _EpisodeBase, task_class: str, participants: Sequence[str], label: str,
                 inputs: Iterable[tuple[str, Any]], types: Sequence[str] = (), objects: Sequence[str] = ()) -> None:
        self.episode = episode
        self.task_class = task_class
        self.participants = list(participants)
        self.types = list(types)
        self.objects = list(objects)
        self.label = label
        self.iri = neem.mint("Action")
        self.task = neem.mint(task_class)
        self.parent = _parent(episode)
        self.inputs = _parameters(inputs)
        self.outputs: list[tuple[IRI, str, Any]] = []
        self.begin = time.time()
        self.end: float | None = None

    def output(self, name: str, value: Any) -> None:
        """Record an output parameter, told with the action's end."""
        self.outputs.append((neem.mint("Parameter"), name, value))

    def start_query(self) -> str:
        return neem.action_start(self.iri, self.task, self.task_class, self.parent, self.label,
                                 self.participants, self.inputs, self.begin, self.types, self.objects)

    def end_query(self, exc: BaseException | None) -> str:
        self.end = time.time()
        failure = None if exc is None else neem.failure_text(exc)
        return neem.action_end(self.iri, self.outputs, self.end, failure)

    def __repr__(self) -> str:
        return f"<Action {self.label} {self.iri}>"


class Traceable:
    """`ep.traceable(...)`: a decorator for sync and async functions, and a (sync or async) context manager.

    As a context manager it yields the `Action`; enter one `Traceable` object once at a time
    (create one per `with`). With `episode=None` (module-level `traceable`), the episode is the
    current one at call time; calling it outside any episode raises `RuntimeError`.
    """

    def __init__(self, episode: _EpisodeBase | None, task: str, participants: Sequence[str] = (),
                 name: str | None = None, parameters: Mapping[str, Any] | None = None, *,
                 types: Sequence[str] = (), objects: Sequence[str] = (), check_feasible: bool = False,
                 on_unknown: str = "refuse") -> None:
        if on_unknown not in POLICIES:
            raise ValueError(f"on_unknown must be one of {', '.join(map(repr, POLICIES))}, not {on_unknown!r}")
        self._episode = episode
        self.task = task
        self.participants = list(participants)
        self.name = name
        self.parameters = dict(parameters or {})
        self.types = list(types)
        self.objects = list(objects)
        self.check_feasible = check_feasible
        self.on_unknown = on_unknown
        self._entered: list[tuple[Action, contextvars.Token[Action | None]]] = []

    def _episode_of(self, label: str) -> _EpisodeBase:
        episode = self._episode or _episode.get()
        if episode is None:
            raise RuntimeError(f"traced action {label!r} called outside an episode")
        return episode

    def _start(self, label: str, inputs: Iterable[tuple[str, Any]]) -> Action:
        episode = self._episode_of(label)
        episode._check_sync([self.task, *self.types])  # before any tell of the action
        episode._start_sync()
        return Action(episode, self.task, self.participants, label, inputs, self.types, self.objects)

    async def _acheck(self, label: str) -> None:
        """The class check of an async path, awaited (then `_start` finds it cached)."""
        await self._episode_of(label)._acheck([self.task, *self.types])

    def _decide(self, action: Action, truth: str, explanation: dict[str, Any]) -> tuple[str, ActionNotFeasible | None]:
        """The decision on an answer of `is_feasible`, its record, and the refusal to raise (if any)."""
        if truth == "true":
            decision = "ran"
        elif truth == "false" or self.on_unknown == "refuse":
            decision = "refused"
        else:
            decision = "warned" if self.on_unknown == "warn" else "ran"
        refusal = None
        if decision == "refused":
            refusal = ActionNotFeasible(action.iri, action.label, truth, explanation, self.on_unknown)
        elif decision == "warned":
            warnings.warn(f"{action.label}: is_feasible({action.iri}) is unknown; run anyway (on_unknown='warn')",
                          FeasibilityWarning, stacklevel=_user_level())
        return neem.feasibility(action.iri, truth, explanation, self.on_unknown, decision), refusal

    def _check_gate(self, label: str) -> None:
        """A sync path can ask before acting only in an `Episode` (refused before anything is told)."""
        if self.check_feasible and isinstance(self._episode_of(label), AsyncEpisode):
            raise RuntimeError(f"{label}: check_feasible in an AsyncEpisode needs an awaited path "
                               "(an async traced function or `async with`)")

    def _gate(self, action: Action) -> None:
        """Ask before acting (sync): record the answer; raise `ActionNotFeasible` after recording
        the refused action's end."""
        if not self.check_feasible:
            return
        record, refusal = self._decide(action, *action.episode._ask_feasible(action))
        action.episode._emit(record)
        if refusal is not None:
            action.episode._emit(action.end_query(refusal))
            raise refusal

    async def _agate(self, action: Action) -> None:
        """`_gate`, awaited."""
        if not self.check_feasible:
            return
        record, refusal = self._decide(action, *await action.episode._aask_feasible(action))
        await action.episode._aemit(record)
        if refusal is not None:
            await action.episode._aemit(action.end_query(refusal))
            raise refusal

    def _label(self, fn: Callable[..., Any] | None = None) -> str:
        if self.name is not None:
            return self.name
        if fn is not None:
            return getattr(fn, "__qualname__", repr(fn))
        return IRI(self.task).local_name if "#" in self.task or "/" in self.task else self.task.split(":")[-1]

    def __call__(self, fn: F) -> F:
        label = self._label(fn)
        if inspect.iscoroutinefunction(fn):
            @functools.wraps(fn)
            async def traced_async(*args: Any, **kwargs: Any) -> Any:
                await self._acheck(label)
                action = self._start(label, [*call_inputs(fn, args, kwargs), *self.parameters.items()])
                token = _action.set(action)
                try:
                    await action.episode._aemit(action.start_query())
                    await self._agate(action)
                    try:
                        result = await fn(*args, **kwargs)
                    except BaseException as exc:
                        await action.episode._aemit(action.end_query(exc))
                        raise
                    if result is not None:
                        action.output("return", result)
                    await action.episode._aemit(action.end_query(None))
                    return result
                finally:
                    _action.reset(token)

            return traced_async  # type: ignore[return-value]

        @functools.wraps(fn)
        def traced(*args: Any, **kwargs: Any) -> Any:
            self._check_gate(label)
            action = self._start(label, [*call_inputs(fn, args, kwargs), *self.parameters.items()])
            token = _action.set(action)
            try:
                action.episode._emit(action.start_query())
                self._gate(action)
                try:
                    result = fn(*args, **kwargs)
                except BaseException as exc:
                    action.episode._emit(action.end_query(exc))
                    raise
                if result is not None:
                    action.output("return", result)
                action.episode._emit(action.end_query(None))
                return result
            finally:
                _action.reset(token)

        return traced  # type: ignore[return-value]

    def __enter__(self) -> Action:
        self._check_gate(self._label())
        action = self._start(self._label(), self.parameters.items())
        token = _action.set(action)
        action.episode._emit(action.start_query())
        try:
            self._gate(action)
        except ActionNotFeasible:
            _action.reset(token)
            raise
        self._entered.append((action, token))
        return action

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: object) -> None:
        action, token = self._entered.pop()
        _action.reset(token)
        action.episode._emit(action.end_query(exc))

    async def __aenter__(self) -> Action:
        await self._acheck(self._label())
        action = self._start(self._label(), self.parameters.items())
        token = _action.set(action)
        await action.episode._aemit(action.start_query())
        try:
            await self._agate(action)
        except ActionNotFeasible:
            _action.reset(token)
            raise
        self._entered.append((action, token))
        return action

    async def __aexit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: object) -> None:
        action, token = self._entered.pop()
        _action.reset(token)
        await action.episode._aemit(action.end_query(exc))


def traceable(task: str, participants: Sequence[str] = (), name: str | None = None,
              parameters: Mapping[str, Any] | None = None, *, types: Sequence[str] = (),
              objects: Sequence[str] = (), check_feasible: bool = False, on_unknown: str = "refuse") -> Traceable:
    """Like `ep.traceable`, for the episode current when the function is called."""
    return Traceable(None, task, participants, name, parameters, types=types, objects=objects,
                     check_feasible=check_feasible, on_unknown=on_unknown)


def _evidence_items(evidence: Any) -> list[Any]:
    """`evidence` as a list: None is none, a list or tuple its items, anything else one item."""
    if evidence is None:
        return []
    if isinstance(evidence, (list, tuple)):
        return list(evidence)
    return [evidence]


class _EpisodeBase:
    """What both episode kinds share: the IRI, the name, `traceable`, and the verification tell."""

    client: Any

    def __init__(self, client: Any, name: str, context: Mapping[str, str | None] | None = None) -> None:
        unknown = sorted(set(context or {}) - set(neem.CONTEXT))
        if unknown:
            raise ValueError(f"unknown context {', '.join(unknown)}: an episode records {', '.join(neem.CONTEXT)}")
        self.client = client
        self.name = name
        self.iri = neem.mint("Episode")
        #: The run's own world state, and the context it carries (batch, lot, sample, operator).
        self.state = neem.mint("WorldState")
        self.context = {k: str(v) for k, v in (context or {}).items() if v is not None}
        # The fluents this episode set: (type, object) -> (value, observer), so a change can
        # end the previous value without asking.
        self._fluents: dict[tuple[str, str], tuple[bool | None, IRI | None]] = {}
        self.begin: float | None = None
        self._token: contextvars.Token[_EpisodeBase | None] | None = None
        # The class check (see `check_classes`): per class (its query text) whether the
        # service's ontology defines it; whether it runs with --gmp; what was warned.
        self._known: dict[str, bool] = {}
        self._gmp: bool | None = None
        self._classes: list[str] | None = None
        self._warned: set[str] = set()
        self._skipped = False

    def traceable(self, task: str, participants: Sequence[str] = (), name: str | None = None,
                  parameters: Mapping[str, Any] | None = None, *, types: Sequence[str] = (),
                  objects: Sequence[str] = (), check_feasible: bool = False, on_unknown: str = "refuse") -> Traceable:
        """Trace calls of the decorated function, or the body of a `with` block, as actions of this episode.

        `task` (and `types`) are checked at once (see `check_classes`): an unknown class warns, or
        raises `UnknownClassError` when the service runs with `--gmp`. `types` are more classes of
        the action (e.g. `tracebot:PlanStep`), `objects` its `tracebot:has_parameter` objects (what
        the process rules read, closed). With `check_feasible`, `is_feasible` is asked before each
        run (see the module docstring); `on_unknown` is `"refuse"`, `"warn"` or `"run"`."""
        self._check_sync([task, *types])
        return Traceable(self, task, participants, name, parameters, types=types, objects=objects,
                         check_feasible=check_feasible, on_unknown=on_unknown)

    # -- the world state -------------------------------------------------------------------

    def _fluent_queries(self, changes: Mapping[str, bool | None], about: Sequence[str],
                        observed_by: IRI | None, at: float) -> list[str]:
        """The tells of fluent changes about each object, remembered as the current values."""
        queries = []
        for obj in about:
            for fluent_type, value in changes.items():
                key = (fluent_type, resource(obj))
                previous = self._fluents.get(key)
                queries.append(neem.fluent_change(
                    self.state, fluent_type, obj, value, at, new=previous is None,
                    previous=None if previous is None else previous[0],
                    previous_observer=None if previous is None else previous[1], observed_by=observed_by))
                self._fluents[key] = (value, observed_by)
        return queries

    def fluent(self, fluent_type: str, about: str) -> IRI:
        """The IRI of this run's fluent of `fluent_type` about `about` (told or not)."""
        return neem.fluent(self.state, fluent_type, about)

    @staticmethod
    def _verdict_changes(kind: str | None, result: bool) -> Mapping[str, bool | None]:
        if kind is None:
            return {}
        if kind not in VERDICT_FLUENTS:
            raise ValueError(f"unknown verdict kind {kind!r}: one of {', '.join(map(repr, VERDICT_FLUENTS))}")
        return VERDICT_FLUENTS[kind][bool(result)]

    @staticmethod
    def _feasibility_question(action: Action) -> str:
        return f"is_feasible({atom(action.iri)})"

    @staticmethod
    def _unreachable(error: Exception | str) -> tuple[str, dict[str, Any]]:
        return "unknown", {"truth": "unknown", "because": [{"unreachable": str(error)}]}

    # -- checking classes ------------------------------------------------------------------

    def _todo(self, classes: Sequence[str]) -> list[str]:
        return [c for c in dict.fromkeys(classes) if c and resource(c) not in self._known]

    def _check_sync(self, classes: Sequence[str]) -> None:
        """Ask what is not known yet (`probe`: one try, never while the KB is away), then judge."""
        todo = self._todo(classes)
        try:
            if todo and self._gmp is None:
                health = self.client.probe("GET", "/health")
                if health is None:
                    return self._skip()
                self._gmp = bool(health.get("gmp", False))
            for c in todo:
                try:
                    reply = self.client.probe("POST", "/ask", _http.ask_body(f"is_class({resource(c)})", 1, None, False))
                except KBError as error:  # a 400: the service cannot read the name (an unknown prefix)
                    if error.status != 400:
                        raise
                    reply = {"truth": "false"}
                if self._ask_class(c, reply) is None:
                    return self._skip()
            if self._needs_classes(classes):
                listed = self.client.probe("POST", "/ask", _http.ask_body("is_class(C)", MAX_CLASSES, None, False))
                self._list_classes(listed)
        except KBError:  # a refusal of the check itself (a revoked token, ...): the tells will say
            return self._skip()
        self._judge(classes)

    async def _acheck(self, classes: Sequence[str]) -> None:
        """`_check_sync` of an `AsyncEpisode`, awaited."""
        todo = self._todo(classes)
        try:
            if todo and self._gmp is None:
                health = await self.client.probe("GET", "/health")
                if health is None:
                    return self._skip()
                self._gmp = bool(health.get("gmp", False))
            for c in todo:
                try:
                    reply = await self.client.probe("POST", "/ask", _http.ask_body(f"is_class({resource(c)})", 1,
                                                                                    None, False))
                except KBError as error:
                    if error.status != 400:
                        raise
                    reply = {"truth": "false"}
                if self._ask_class(c, reply) is None:
                    return self._skip()
            if self._needs_classes(classes):
                self._list_classes(await self.client.probe("POST", "/ask",
                                                           _http.ask_body("is_class(C)", MAX_CLASSES, None, False)))
        except KBError:
            return self._skip()
        self._judge(classes)

    def _ask_class(self, cls: str, reply: dict[str, Any] | None) -> dict[str, Any] | None:
        if reply is not None:
            self._known[resource(cls)] = reply.get("truth") == "true"
        return reply

    def _needs_classes(self, classes: Sequence[str]) -> bool:
        """Whether the known classes are to be listed, once, for a suggestion."""
        return self._classes is None and any(self._known.get(resource(c), True) is False for c in classes)

    def _list_classes(self, reply: dict[str, Any] | None) -> None:
        if reply is not None:
            found = (s.get("C") for s in reply.get("solutions", []))
            self._classes = [c["@id"] for c in found if isinstance(c, dict) and "@id" in c]

    def _nearest(self, cls: str) -> str | None:
        """The known class whose local name is nearest to `cls`'s (None when none is near)."""
        by_name: dict[str, str] = {}
        for iri in self._classes or []:
            by_name.setdefault(IRI(iri).local_name.lower(), iri)
        match = difflib.get_close_matches(_local(cls).lower(), list(by_name), n=1, cutoff=0.6)
        return _short(by_name[match[0]]) if match else None

    def _judge(self, classes: Sequence[str]) -> None:
        for c in dict.fromkeys(classes):
            if not c or self._known.get(resource(c), True):
                continue
            nearest = self._nearest(c)
            hint = f"; did you mean {nearest}?" if nearest else "."
            what = (f"{_shown(c)} is not a class of the knowledge base's ontology "
                    f"(is_class({resource(c)}) is not true){hint}")
            if self._gmp:
                raise UnknownClassError(f"{what} Refused, before anything was told: the service runs with --gmp, "
                                        "so a traced action must name a class its ontology defines.", c, nearest)
            if resource(c) not in self._warned:
                self._warned.add(resource(c))
                warnings.warn(f"{what} Recorded as given: the knowledge base is open-world, so this mints "
                              "a new class.", UnknownClassWarning, stacklevel=_user_level())

    def _skip(self) -> None:
        """The KB cannot be asked now: the check is skipped, with one warning per episode."""
        if not self._skipped:
            self._skipped = True
            warnings.warn(f"the knowledge base at {self.client.url} cannot be asked now: the classes of episode "
                          f"{self.name!r}'s traced actions are not checked while it is away (the actions are "
                          "queued in the outbox as usual)", UserWarning, stacklevel=_user_level())

    def pending(self) -> int:
        """Tells of the client's outbox not yet delivered."""
        return int(self.client.pending())

    def _start_query(self) -> str | None:
        if self.begin is not None:
            return None
        self.begin = time.time()
        return neem.episode_start(self.iri, self.name, self.begin, self.state, self.context)

    def _start_sync(self) -> None:
        query = self._start_query()
        if query is not None:
            self._emit(query)

    def _fluent_changes(self, kind: str | None, result: bool, participants: Sequence[str]) -> Mapping[str, bool | None]:
        """What a verdict of `kind` sets (checked before anything is told)."""
        changes = self._verdict_changes(kind, result)
        if kind is not None and not participants:
            raise ValueError(f"a verdict of kind {kind!r} sets fluents about its participants; give participants=")
        return changes

    def _verification(self, name: str, result: bool, score: float | None, evidence: list[Any], task: str,
                      participants: Sequence[str], parameters: Mapping[str, Any] | None,
                      begin: float | None, end: float | None, verifies: Action | IRI | str | None,
                      types: Sequence[str]) -> tuple[IRI, str]:
        now = time.time()
        action = neem.mint("Action")
        step = verifies.iri if isinstance(verifies, Action) else verifies
        query = neem.verification(
            action, neem.mint(task), task, _parent(self), name, result, score, evidence, list(participants),
            _parameters((parameters or {}).items()), now if begin is None else begin, now if end is None else end,
            step, types)
        return action, query

    def _emit(self, query: str) -> None:
        raise NotImplementedError

    async def _aemit(self, query: str) -> None:
        raise NotImplementedError

    def _ask_feasible(self, action: Action) -> tuple[str, dict[str, Any]]:
        raise NotImplementedError

    async def _aask_feasible(self, action: Action) -> tuple[str, dict[str, Any]]:
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name!r} {self.iri}>"


class Episode(_EpisodeBase):
    """A traced episode of a `KBClient`; `with client.episode(name) as ep:`.

    Entering tells the episode and its begin; leaving tells its end (and the exception that
    left it, if any, which propagates). `iri` is known before anything is delivered.
    """

    client: KBClient

    def _emit(self, query: str) -> None:
        self.client.record(query)

    async def _aemit(self, query: str) -> None:
        await asyncio.to_thread(self.client.record, query)

    def verify(self, name: str, result: bool, score: float | None = None, evidence: Any = None, *,
               task: str = VERIFICATION_TASK, participants: Sequence[str] = (),
               parameters: Mapping[str, Any] | None = None, begin: float | None = None,
               end: float | None = None, verifies: Action | IRI | str | None = None,
               types: Sequence[str] = (), kind: str | None = None) -> IRI:
        """Record a verification action (a sub-event of the current action) and its result.

        `result` is whether the verified condition holds (`tracebot:hasVerificationResult`);
        `score` a confidence; `evidence` one value or a list (`Blob`s of raw sensor data, IRIs,
        strings, numbers); a `Blob` is spooled durably, uploaded before the tell, and linked as
        `"sha256:<hex>"` (see `client.blobs`);
        `participants` what was verified; `begin`/`end` default to now; `verifies` the action
        (an `Action` or its IRI) this is *the* verification of, so that the process rules decide
        its success; `types` more classes of the verification (e.g. `tracebot:VerifyCanisterPose`).
        The verification action itself succeeded: it ran and found `result`. Returns its IRI.
        `task` and `types` are checked first (see `check_classes`). `kind` (`"grasp"`, `"slip"`,
        `"graspable"`) makes the verdict set the run's fluents about each participant, as
        `VERDICT_FLUENTS` says, from `end` on, observed by this verification.
        """
        changes = self._fluent_changes(kind, result, participants)
        self._check_sync([task, *types])
        self._start_sync()
        evidence = [self.client.record_blob(e) if isinstance(e, Blob) else e for e in _evidence_items(evidence)]
        action, query = self._verification(name, result, score, evidence, task, participants, parameters, begin, end,
                                           verifies, types)
        self._emit(query)
        for change in self._fluent_queries(changes, participants, action, time.time() if end is None else end):
            self._emit(change)
        return action

    def tell_fluent(self, fluent_type: str, about: str, value: bool | None, *, observed_by: IRI | str | None = None,
                    at: float | None = None) -> IRI:
        """Set the run's fluent `fluent_type` (e.g. `"Free_graspable"`) about `about` to `value`
        (None: unknown) from `at` (default now) on, as observed by a verification (its IRI).
        Returns the fluent's IRI."""
        self._start_sync()
        observer = None if observed_by is None else IRI(resource(observed_by))
        for query in self._fluent_queries({fluent_type: value}, [about], observer, time.time() if at is None else at):
            self._emit(query)
        return self.fluent(fluent_type, about)

    def _ask_feasible(self, action: Action) -> tuple[str, dict[str, Any]]:
        """`is_feasible` of the action, explained, once its start is delivered; unknown (with the
        reason) when the KB cannot be asked."""
        try:
            self.client.flush()
            reply = self.client.ask(self._feasibility_question(action), limit=1, explain=True)
        except KBError as error:
            return self._unreachable(error)
        return reply.truth, reply.explanation or {"truth": reply.truth, "because": []}

    async def _aask_feasible(self, action: Action) -> tuple[str, dict[str, Any]]:
        return await asyncio.to_thread(self._ask_feasible, action)

    def check_classes(self, *classes: str) -> None:
        """Check classes against the service's loaded ontology, as traced actions do with theirs.

        Each class is asked once per episode (`is_class`); one the ontology does not define
        warns `UnknownClassWarning`, naming the nearest known class, or raises
        `UnknownClassError` when the service runs with `--gmp` (`GET /health` says so). While
        the KB cannot be asked (the outbox queues), the check is skipped with one warning per
        episode: it never holds the robot up. The knowledge base itself stays open-world."""
        self._check_sync(classes)

    def flush(self) -> int:
        """`client.flush()`: deliver everything queued (raises `KBError` if the KB is unreachable)."""
        return self.client.flush()

    def __enter__(self) -> Episode:
        self._start_sync()
        self._token = _episode.set(self)
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: object) -> None:
        if self._token is not None:
            _episode.reset(self._token)
            self._token = None
        self._emit(neem.episode_end(self.iri, time.time(), None if exc is None else neem.failure_text(exc)))


class AsyncEpisode(_EpisodeBase):
    """A traced episode of an `AsyncKBClient`; `async with client.episode(name) as ep:`."""

    client: AsyncKBClient

    def _emit(self, query: str) -> None:
        self.client.queue(query)

    async def _aemit(self, query: str) -> None:
        await self.client.record(query)

    async def verify(self, name: str, result: bool, score: float | None = None, evidence: Any = None, *,
                     task: str = VERIFICATION_TASK, participants: Sequence[str] = (),
                     parameters: Mapping[str, Any] | None = None, begin: float | None = None,
                     end: float | None = None, verifies: Action | IRI | str | None = None,
                     types: Sequence[str] = (), kind: str | None = None) -> IRI:
        """Record a verification action and its result (see `Episode.verify`)."""
        changes = self._fluent_changes(kind, result, participants)
        await self._acheck([task, *types])
        await self._start()
        evidence = [await self.client.record_blob(e) if isinstance(e, Blob) else e for e in _evidence_items(evidence)]
        action, query = self._verification(name, result, score, evidence, task, participants, parameters, begin, end,
                                           verifies, types)
        await self._aemit(query)
        for change in self._fluent_queries(changes, participants, action, time.time() if end is None else end):
            await self._aemit(change)
        return action

    async def tell_fluent(self, fluent_type: str, about: str, value: bool | None, *,
                          observed_by: IRI | str | None = None, at: float | None = None) -> IRI:
        """`Episode.tell_fluent`, awaited."""
        await self._start()
        observer = None if observed_by is None else IRI(resource(observed_by))
        for query in self._fluent_queries({fluent_type: value}, [about], observer, time.time() if at is None else at):
            await self._aemit(query)
        return self.fluent(fluent_type, about)

    async def _aask_feasible(self, action: Action) -> tuple[str, dict[str, Any]]:
        """`Episode._ask_feasible`, awaited."""
        try:
            await self.client.flush()
            reply = await self.client.ask(self._feasibility_question(action), limit=1, explain=True)
        except KBError as error:
            return self._unreachable(error)
        return reply.truth, reply.explanation or {"truth": reply.truth, "because": []}

    async def check_classes(self, *classes: str) -> None:
        """`Episode.check_classes`, awaited."""
        await self._acheck(classes)

    def _check_sync(self, classes: Sequence[str]) -> None:
        # Synchronous code cannot wait for an async client: it judges what an awaited path
        # (an async traced function, `async with`, `verify`) has checked before.
        self._judge(classes)

    async def flush(self) -> int:
        """`await client.flush()`."""
        return await self.client.flush()

    async def _start(self) -> None:
        query = self._start_query()
        if query is not None:
            await self._aemit(query)

    async def __aenter__(self) -> AsyncEpisode:
        await self._start()
        self._token = _episode.set(self)
        return self

    async def __aexit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: object) -> None:
        if self._token is not None:
            _episode.reset(self._token)
            self._token = None
        await self._aemit(neem.episode_end(self.iri, time.time(), None if exc is None else neem.failure_text(exc)))


__all__ = ["POLICIES", "VERDICT_FLUENTS", "Action", "AsyncEpisode", "Episode", "Traceable", "call_inputs",
           "current_action", "current_episode", "traceable"]
