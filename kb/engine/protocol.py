"""The request protocol of the Prolog side: the text of every request `kb_api` understands.

Each request crosses the bridge (`tracekb.kb.engine.bridge`) as two texts: the request, a
Prolog term read by `kb_api:tracekb_request/3`, and a payload string (query text, change
lists, terms of a file).  The request is built here and nowhere else, one function per
clause of `kb_api:handle/3`, named after it, from trusted values escaped with
`tracekb.kb.prolog_text`; a payload with a format of its own (`ask_each_payload`,
`replay_payload`) is built here too.  The reply is one JSON-shaped term turned into
Python values by the bridge's C side; an error is `{"error": {"type", "message"}}`
(HTTP_API.md).

The grammar (Tx and times are Unix seconds, whole microseconds; a reply `{...}` is a dict):

    ask(Limit, AsOf, Now, Explain, TimeLimit)   payload: query text
        kb_call of the payload.  AsOf is `none` or a transaction time, Now a time or `now`
        (the clock's time when the ask starts).  Replies `{truth, solutions[, explanation]}`.
    ask_bound(Limit, AsOf, Now, Explain, TimeLimit, Query)
                                                payload: Name, Kind, Value fields (`ask_bound_payload`)
        As `ask` of the query text Query (a Prolog string) with the payload's values bound
        to the query's variables of those names (`ask_bound_payload`), which leave its
        solutions (kb_prepared.pl).
    prepare(TimeLimit)                          payload: query text
        Compiles the query text into the memo; replies `{variables}`, its variables' names.
    ask_each(Asks)                              payload: [PayloadString, ...]
        Asks is a list of ask/5 and ask_bound/6 requests, the payload the list of their
        payloads (query texts, bindings) as Prolog strings; replies the list of their
        replies, errors in their places.
    tell(Op, Tx, TimeLimit)                     payload: query text
        Op is `project` or `unproject`.  Replies `{bindings, changes, count, ends_belief,
        ended_intervals}`: the concrete changes as term text for the journal, their number,
        whether one of them ends a belief (an `end(...)` change), and the intervals they
        give an end (`soma:hasIntervalEnd` added), in the order of the changes.
    local_names                                 replies `{resources: [[Local, IRI]], prefixes: [[P, NS]]}`
    ontology_loaded(Digest)                     replies `{loaded}`: whether that file was told already
    load(Tx, Digest)                            payload: [t(S,P,O) | prefix(P,NS) | rule(Label,Head,Body)
                                                          | definition(Class,Expression), ...]
        The content of the ontology or rule file with SHA-256 Digest; replies `{changes, count}`.
    replay                                      payload: [tx(Time, Changes), ...]; replies `{replayed}`
    undo(Tx)                                    payload: the change list of a transaction to revert
    save_snapshot(File, Position)               replies `{saved}`
    load_snapshot(File)                         replies `{position}`
    shutdown                                    ends the watchdog thread so Prolog can halt
    clear                                       empties the store and the prefixes
    statistics                                  replies the store's counts
    neem(Request)                               episodes and their facts (`kb_neem:neem_reply/2`):
        episodes(AsOf), exists(Episode, AsOf), facts(Episode, AsOf), summary(Episode, AsOf);
        AsOf may be `latest`: now, with the loaded archived episodes
    archive_due(Cutoff)                         replies `{episodes}`: those ended by Cutoff (kb_archive)
    archive_rows(Episode)                       replies `{found, rows, summary}`: its facts-table rows
    archived_episodes                           replies `{episodes}`: the IRIs of the archived ones
    load_archived(Episode)                      payload: [r(S,P,O,Kind,Since,Until,Told,Ended), ...]
        Loads an archived episode's rows for the views as of a time; replies `{loaded}`
    unload_archived(Episode)                    replies `{unloaded}`
    show_archived(Episodes)                     the loaded archived episodes the next requests see; `{shown}`
    query_iris                                  payload: query text; replies `{iris}` it names
    arrived_subjects                            replies `{subjects}`: those with no record in memory when
        told (once an episode is archived), not yet looked up in the facts table
    note_returned                               payload: returned([S-Episode, ...], Seen): nodes of archived
        episodes with records in memory; the arrived subjects Seen were looked up
    archived_summary(Episode)                   replies `{found, summary, count}`: its entry in the list of
        episodes now (loaded and shown), its nodes in memory noted; it holds while `count` does
    returned_episodes                           replies `{episodes: [[Episode, N], ...]}`: the archived ones
        with a node in memory, and the count of changes to those nodes
    configure(StackLimit)                       a thread's engine flags, set once per thread
    gmp(Flag)                                   GMP mode on or off for the process (kb_validation)

Requests that carry no time (most asks) have the same text every time, and Prolog keeps
the last one it read per engine, so `ask` is cached: the same arguments give the same
string object without formatting it again.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from tracekb.client.values import IRI, XSD, TypedLiteral, resource
from tracekb.kb import prolog_text
from tracekb.kb.errors import QueryError

#: The as-of of a read that sees now and the loaded archived episodes (`kb_store:view/2`).
LATEST = "latest"


def _time(value: float | str | None, absent: str) -> str:
    """A time argument: `absent` (an atom) for None, `latest` for LATEST, else the number."""
    if value is None:
        return absent
    if value == LATEST:
        return LATEST
    assert not isinstance(value, str), value
    return prolog_text.number(value)


@functools.lru_cache(maxsize=64)
def ask(limit: int, as_of: float | str | None, now: float | None, explain: bool | str, time_limit: float) -> str:
    """`ask/5`: kb_call of the payload, as of `as_of` (None: `none`, the current store) with
    `now` as the current time (None: `now`, the clock when the ask starts); `explain` is False,
    True (the decisive atoms) or `"all"` (every missing atom)."""
    mode = {False: "false", True: "true", "all": "all"}[explain]
    return (f"ask({limit}, {_time(as_of, 'none')}, {_time(now, 'now')}, {mode}, "
            f"{prolog_text.number(time_limit)})")


@functools.lru_cache(maxsize=256)
def ask_bound(limit: int, as_of: float | None, now: float | None, explain: bool | str, time_limit: float,
              query: str) -> str:
    """`ask_bound/6`: `ask` of `query` with the payload's values (`ask_bound_payload`) bound."""
    return "ask_bound" + ask(limit, as_of, now, explain, time_limit)[3:-1] + ", " + prolog_text.string(query) + ")"


_FIELD = "\x1f"


def ask_bound_payload(bindings: Mapping[str, Any]) -> str:
    """The payload of `ask_bound`: three fields per value, separated by U+001F: the variable's
    name, a kind and the value's text (`kb_prepared:bind_values/3`).

    An `IRI` (kind `i`) and a `str`, a string literal (kind `s`), go as they are and Prolog makes
    them an atom or a string without reading them; a bool, an int, a float, a `TypedLiteral`
    or a list or tuple of values (kind `t`) go as term text (`tracekb.client.values`' encoding
    without `Var` and `Term`), which Prolog reads as one term and refuses unless it is a value.
    A value is data and never query text.  Refuses another type with `type_error`, a name that
    holds U+001F with `domain_error`; Prolog refuses a name the query has not."""
    fields = []
    for name, value in bindings.items():
        if not isinstance(name, str) or _FIELD in name:
            raise QueryError("domain_error", f"not a variable name: {name!r}")
        if isinstance(value, str) and _FIELD not in value:
            fields += (name, "i" if isinstance(value, IRI) else "s", value)
        else:
            fields += (name, "t", _value(value))
    return _FIELD.join(fields)


def _value(value: Any) -> str:
    """A binding's value as term text (see `ask_bound_payload`)."""
    if isinstance(value, IRI):
        return prolog_text.atom(value)
    if isinstance(value, str):
        return prolog_text.string(value)
    if isinstance(value, bool):
        return "'true'^^xsd:boolean" if value else "'false'^^xsd:boolean"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return prolog_text.number(value)
    if isinstance(value, TypedLiteral):
        return f"{prolog_text.atom(value.value)}^^{resource(value.datatype, XSD)}"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(_value(item) for item in value) + "]"
    raise QueryError("type_error", f"a binding's value must be an IRI, a string, a number, a bool, a typed "
                                   f"literal or a list of them, not {type(value).__name__}")


def prepare(time_limit: float) -> str:
    """`prepare/1`: compiles the payload's query text into the memo; replies its variables' names."""
    return f"prepare({prolog_text.number(time_limit)})"


def ask_each(asks: Sequence[str]) -> str:
    """`ask_each/1`: the requests `asks` (each made by `ask`) in one crossing."""
    return "ask_each([" + ", ".join(asks) + "])"


def ask_each_payload(queries: Iterable[str]) -> str:
    """The payload of `ask_each`: the query texts, in the order of its asks."""
    return "[" + ", ".join(prolog_text.string(query) for query in queries) + "]"


def tell(op: str, tx: float, time_limit: float) -> str:
    """`tell/3`: `op` (`project` or `unproject`) of the payload's query at transaction time `tx`."""
    assert op in ("project", "unproject"), op
    return f"tell({op}, {prolog_text.number(tx)}, {prolog_text.number(time_limit)})"


def local_names() -> str:
    """`local_names`: the IRIs in current facts by local name, and the prefixes."""
    return "local_names"


def ontology_loaded(digest: str) -> str:
    """`ontology_loaded/1`: whether the file with this SHA-256 (hex) was told."""
    return f"ontology_loaded({prolog_text.atom(digest)})"


def load(tx: float, digest: str) -> str:
    """`load/2`: tells the payload's file terms at `tx`, noting the file's SHA-256 `digest`."""
    return f"load({prolog_text.number(tx)}, {prolog_text.atom(digest)})"


def replay() -> str:
    """`replay`: applies the payload's journaled transactions (`replay_payload`)."""
    return "replay"


def replay_payload(transactions: Iterable[tuple[float, str]]) -> str:
    """The payload of `replay`: (time, change list text) pairs as `tx(Time, Changes)` terms."""
    return "[" + ",".join(f"tx({prolog_text.number(t)},{changes})" for t, changes in transactions) + "]"


def undo(tx: float) -> str:
    """`undo/1`: reverts the payload's change list, applied at `tx`."""
    return f"undo({prolog_text.number(tx)})"


def save_snapshot(file: str, position: int) -> str:
    """`save_snapshot/2`: writes the store to `file`, noting the journal `position` it holds."""
    return f"save_snapshot({prolog_text.atom(file)}, {int(position)})"


def load_snapshot(file: str) -> str:
    """`load_snapshot/1`: replaces the store by the snapshot in `file`; replies its position."""
    return f"load_snapshot({prolog_text.atom(file)})"


def shutdown() -> str:
    """`shutdown`: stops the watchdog thread (a later time-limited request starts it again)."""
    return "shutdown"


def clear() -> str:
    """`clear`: empties the store and the prefix table."""
    return "clear"


def statistics() -> str:
    """`statistics`: the counts of stored records."""
    return "statistics"


def neem_episodes(as_of: float | str | None) -> str:
    """`neem(episodes(AsOf))`: every episode with its summary, now (None) or as of a time."""
    return f"neem(episodes({_time(as_of, 'none')}))"


def neem_exists(episode: str, as_of: float | str | None) -> str:
    """`neem(exists(Episode, AsOf))`: whether the IRI `episode` is an episode."""
    return f"neem(exists({prolog_text.atom(episode)}, {_time(as_of, 'none')}))"


def neem_facts(episode: str, as_of: float | str | None) -> str:
    """`neem(facts(Episode, AsOf))`: the facts of the episode `episode` and of its nodes."""
    return f"neem(facts({prolog_text.atom(episode)}, {_time(as_of, 'none')}))"


def neem_summary(episode: str, as_of: float | str | None) -> str:
    """`neem(summary(Episode, AsOf))`: the episode's entry in the list of episodes, if it is one."""
    return f"neem(summary({prolog_text.atom(episode)}, {_time(as_of, 'none')}))"


def archive_due(cutoff: float) -> str:
    """`archive_due/1`: the episodes in memory that ended at or before `cutoff` (Unix seconds)."""
    return f"archive_due({prolog_text.number(cutoff)})"


def archive_rows(episode: str) -> str:
    """`archive_rows/1`: the facts-table rows archiving `episode` moves out, and its summary."""
    return f"archive_rows({prolog_text.atom(episode)})"


def archived_episodes() -> str:
    """`archived_episodes`: the IRIs of the archived episodes."""
    return "archived_episodes"


def load_archived(episode: str) -> str:
    """`load_archived/1`: loads the payload's rows of the archived `episode` for reads."""
    return f"load_archived({prolog_text.atom(episode)})"


def unload_archived(episode: str) -> str:
    """`unload_archived/1`: drops the loaded rows of `episode`."""
    return f"unload_archived({prolog_text.atom(episode)})"


def show_archived(episodes: Sequence[str]) -> str:
    """`show_archived/1`: the loaded archived `episodes` the next requests see (none: [])."""
    return "show_archived([" + ", ".join(prolog_text.atom(e) for e in episodes) + "])"


def arrived_subjects() -> str:
    """`arrived_subjects`: the subjects that got a record while they had none in memory, not yet looked up."""
    return "arrived_subjects"


def note_returned() -> str:
    """`note_returned`: the payload `returned(Pairs, Seen)`: each `S-Episode` of Pairs is a node of an
    archived episode with records in memory; the arrived subjects Seen were looked up."""
    return "note_returned"


def returned_payload(pairs: Iterable[tuple[str, str]], seen: Iterable[str]) -> str:
    """The payload of `note_returned`."""
    return ("returned([" + ",".join(f"{prolog_text.atom(s)}-{prolog_text.atom(e)}" for s, e in pairs) + "],["
            + ",".join(prolog_text.atom(s) for s in seen) + "])")


def archived_summary(episode: str) -> str:
    """`archived_summary/1`: the loaded archived episode's entry in the list of episodes now."""
    return f"archived_summary({prolog_text.atom(episode)})"


def returned_episodes() -> str:
    """`returned_episodes`: the archived episodes of which a node has records in memory, with the
    count of changes to those nodes (`[[episode, n], ...]`)."""
    return "returned_episodes"


def query_iris() -> str:
    """`query_iris`: the IRIs the payload's query names, prefixes expanded."""
    return "query_iris"


def gmp(on: bool) -> str:
    """`gmp/1`: GMP mode (an unvalidated learned model's verdict decides nothing; kb_validation.pl)."""
    return "gmp(true)" if on else "gmp(false)"


def configure(stack_limit: int) -> str:
    """`configure/1`: the calling thread's Prolog stack limit (bytes) and float flags."""
    return f"configure({int(stack_limit)})"
