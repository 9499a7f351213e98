"""Traceable actions: episodes, actions as decorators or context managers, verifications.

```python
with client.episode("sterility-test-42") as ep:
    @ep.traceable(task=tracebot.Grasping, participants=["canister_1"])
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

Names: `task` and `participants` are IRIs (`tracebot.Grasping`, `"http://..."`), prefixed names
(`"soma:Grasping"`, `"tracebot:canister_1"`) or bare local names, which mean the TraceBot
namespace (`"canister_1"` is `tracebot:canister_1`); see `values.resource`.

Nothing here waits for the network longer than the client's `record` does: every tell goes
through the client's durable outbox, in order, and is delivered when the KB answers.

Sync or async: `KBClient.episode` gives an `Episode` (`with`), `AsyncKBClient.episode` an
`AsyncEpisode` (`async with`). Both trace sync and async functions. In an `Episode`, an async
traced function hands each tell to a worker thread, so the event loop keeps running. In an
`AsyncEpisode`, a sync traced function only queues its tells (a local SQLite write); the next
awaited tell of the episode, `await ep.flush()`, or the episode's end delivers them.
"""

from __future__ import annotations

import asyncio
import contextvars
import functools
import inspect
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, TypeVar

from . import neem
from .blobs import Blob
from .values import IRI

if TYPE_CHECKING:
    from .async_client import AsyncKBClient
    from .sync_client import KBClient

F = TypeVar("F", bound=Callable[..., Any])

_episode: contextvars.ContextVar[_EpisodeBase | None] = contextvars.ContextVar("tracekb_episode", default=None)
_action: contextvars.ContextVar[Action | None] = contextvars.ContextVar("tracekb_action", default=None)

VERIFICATION_TASK = "tracebot:VerificationTask"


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
                 inputs: Iterable[tuple[str, Any]]) -> None:
        self.episode = episode
        self.task_class = task_class
        self.participants = list(participants)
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
                                 self.participants, self.inputs, self.begin)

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
                 name: str | None = None, parameters: Mapping[str, Any] | None = None) -> None:
        self._episode = episode
        self.task = task
        self.participants = list(participants)
        self.name = name
        self.parameters = dict(parameters or {})
        self._entered: list[tuple[Action, contextvars.Token[Action | None]]] = []

    def _start(self, label: str, inputs: Iterable[tuple[str, Any]]) -> Action:
        episode = self._episode or _episode.get()
        if episode is None:
            raise RuntimeError(f"traced action {label!r} called outside an episode")
        episode._start_sync()
        return Action(episode, self.task, self.participants, label, inputs)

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
                action = self._start(label, [*call_inputs(fn, args, kwargs), *self.parameters.items()])
                token = _action.set(action)
                try:
                    await action.episode._aemit(action.start_query())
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
            action = self._start(label, [*call_inputs(fn, args, kwargs), *self.parameters.items()])
            token = _action.set(action)
            try:
                action.episode._emit(action.start_query())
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
        action = self._start(self._label(), self.parameters.items())
        self._entered.append((action, _action.set(action)))
        action.episode._emit(action.start_query())
        return action

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: object) -> None:
        action, token = self._entered.pop()
        _action.reset(token)
        action.episode._emit(action.end_query(exc))

    async def __aenter__(self) -> Action:
        action = self._start(self._label(), self.parameters.items())
        self._entered.append((action, _action.set(action)))
        await action.episode._aemit(action.start_query())
        return action

    async def __aexit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: object) -> None:
        action, token = self._entered.pop()
        _action.reset(token)
        await action.episode._aemit(action.end_query(exc))


def traceable(task: str, participants: Sequence[str] = (), name: str | None = None,
              parameters: Mapping[str, Any] | None = None) -> Traceable:
    """Like `ep.traceable`, for the episode current when the function is called."""
    return Traceable(None, task, participants, name, parameters)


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

    def __init__(self, client: Any, name: str) -> None:
        self.client = client
        self.name = name
        self.iri = neem.mint("Episode")
        self.begin: float | None = None
        self._token: contextvars.Token[_EpisodeBase | None] | None = None

    def traceable(self, task: str, participants: Sequence[str] = (), name: str | None = None,
                  parameters: Mapping[str, Any] | None = None) -> Traceable:
        """Trace calls of the decorated function, or the body of a `with` block, as actions of this episode."""
        return Traceable(self, task, participants, name, parameters)

    def pending(self) -> int:
        """Tells of the client's outbox not yet delivered."""
        return int(self.client.pending())

    def _start_query(self) -> str | None:
        if self.begin is not None:
            return None
        self.begin = time.time()
        return neem.episode_start(self.iri, self.name, self.begin)

    def _start_sync(self) -> None:
        query = self._start_query()
        if query is not None:
            self._emit(query)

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
               types: Sequence[str] = ()) -> IRI:
        """Record a verification action (a sub-event of the current action) and its result.

        `result` is whether the verified condition holds (`tracebot:hasVerificationResult`);
        `score` a confidence; `evidence` one value or a list (`Blob`s of raw sensor data, IRIs,
        strings, numbers); a `Blob` is spooled durably, uploaded before the tell, and linked as
        `"sha256:<hex>"` (see `client.blobs`);
        `participants` what was verified; `begin`/`end` default to now; `verifies` the action
        (an `Action` or its IRI) this is *the* verification of, so that the process rules decide
        its success; `types` more classes of the verification (e.g. `tracebot:VerifyCanisterPose`).
        The verification action itself succeeded: it ran and found `result`. Returns its IRI.
        """
        self._start_sync()
        evidence = [self.client.record_blob(e) if isinstance(e, Blob) else e for e in _evidence_items(evidence)]
        action, query = self._verification(name, result, score, evidence, task, participants, parameters, begin, end,
                                           verifies, types)
        self._emit(query)
        return action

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
                     types: Sequence[str] = ()) -> IRI:
        """Record a verification action and its result (see `Episode.verify`)."""
        await self._start()
        evidence = [await self.client.record_blob(e) if isinstance(e, Blob) else e for e in _evidence_items(evidence)]
        action, query = self._verification(name, result, score, evidence, task, participants, parameters, begin, end,
                                           verifies, types)
        await self._aemit(query)
        return action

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


__all__ = ["Action", "AsyncEpisode", "Episode", "Traceable", "call_inputs", "current_action",
           "current_episode", "traceable"]
