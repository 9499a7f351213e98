"""Episodes (NEEMs) read out of the knowledge base: lists, facts, action trees.

An episode is an individual of `soma:Episode` whose actions hang below it through
`dul:hasConstituent` (`has_subevent`), as `client.neem` records them. Its *id* is the local
name of its IRI (`Episode_3f2a…` for `tracebot:Episode_3f2a…`); `resolve` finds the IRI of an
id (the TraceBot namespace first; among episodes of other namespaces with the same local
name, the oldest). `kb/prolog/kb_neem.pl` says which facts belong to an episode.

An archived episode (`tracekb.kb.engine.archive`) is read the same way: its facts are loaded
back for the read (`KnowledgeBase.read_with`), and read in the view `latest` for now.  The list
of episodes gives an archived one's summary as it was archived (a row of `archives`: the list
stays fast whatever the history), unless a fact was told since about one of its nodes
(`KnowledgeBase.archived_changed`) or the list is as of a time before its archive: then its
summary is computed with its facts loaded, as the read of it would be.

Values in facts and trees use the HTTP contract's JSON encoding (`{"@id": iri}` for an IRI,
strings, numbers, booleans, `{"@value", "@type"}`); node IRIs in trees are plain strings.
"""

from __future__ import annotations

import re
import time
import uuid
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from tracekb.kb import prolog_text
from tracekb.kb.engine import protocol
from tracekb.kb.engine.checks import parse_time
from tracekb.kb.errors import NotFound, QueryError

from . import outcomes

if TYPE_CHECKING:
    from tracekb.kb.engine.knowledge_base import KnowledgeBase

TRACEBOT = "http://www.semanticweb.org/smile/ontologies/2022/2/TraceBot#"
DUL = "http://www.ontologydesignpatterns.org/ont/dul/DUL.owl#"
SOMA = "http://www.ease-crc.org/ont/SOMA.owl#"
RDF_TYPE = "http://www.w3.org/1999/02/22-rdf-syntax-ns#type"
RDFS_LABEL = "http://www.w3.org/2000/01/rdf-schema#label"

HAS_CONSTITUENT = DUL + "hasConstituent"
EXECUTES_TASK = DUL + "executesTask"
HAS_PARTICIPANT = DUL + "hasParticipant"
HAS_ROLE = DUL + "hasRole"
IS_TASK_OF = DUL + "isTaskOf"
IS_PERFORMED_BY = DUL + "isPerformedBy"
HAS_TIME_INTERVAL = DUL + "hasTimeInterval"
HAS_BEGIN = SOMA + "hasIntervalBegin"
HAS_END = SOMA + "hasIntervalEnd"
HAS_STATE = SOMA + "hasExecutionState"
HAS_INPUT = TRACEBOT + "hasInputParameter"
HAS_OUTPUT = TRACEBOT + "hasOutputParameter"
PARAM_ID = TRACEBOT + "has_param_id"
DATA_VALUE = DUL + "hasDataValue"
HAS_EXCEPTION = TRACEBOT + "hasException"
VERIFY = TRACEBOT + "Verify"
HAS_RESULT = TRACEBOT + "hasVerificationResult"
HAS_SCORE = TRACEBOT + "hasVerificationScore"
HAS_EVIDENCE = TRACEBOT + "hasEvidence"
HAS_WORLD_STATE = TRACEBOT + "hasWorldState"
CONTEXT = {key: TRACEBOT + "has" + key.capitalize() for key in ("batch", "lot", "sample", "operator")}
FEASIBILITY = {key: TRACEBOT + "feasibility" + key.capitalize() for key in ("answer", "policy", "decision", "explanation")}
#: A learned model's provenance on its verdict (issue 19; `client.neem.provenance_facts`).
PROVENANCE = {"model_digest": TRACEBOT + "modelDigest", "trained_on": TRACEBOT + "trainedOn",
              "dataset_digest": TRACEBOT + "trainingDataDigest"}
STATES = outcomes.SOMA_STATES  # the words of execution states are defined in outcomes

_ID = re.compile(r"[A-Za-z0-9_.\-]{1,200}\Z")


def local_name(iri: str) -> str:
    """The part of an IRI after its last `#` or `/`."""
    return re.split(r"[#/]", iri)[-1]


def episode_id(iri: str) -> str:
    """The id of an episode: the local name of its IRI."""
    return local_name(iri)


def _view(as_of: float | str | None) -> float | None:
    """An as-of time as Unix seconds, None for now."""
    return None if as_of is None else parse_time(as_of)


def list_episodes(kb: KnowledgeBase, as_of: float | str | None = None) -> list[dict[str, Any]]:
    """Every episode: id, iri, label, begin, end, state (`outcomes.episode_state`; `status` is
    the same word), exception and counts (`outcomes.tally`'s), oldest first."""
    moment = _view(as_of)
    reply = kb.read(protocol.neem_episodes(moment))
    found = list(reply["episodes"])
    if moment is None:
        found.extend(kb.archived_summaries().values())
    else:
        changed = kb.archived_changed()
        for iri, archived in sorted(kb.archived().items()):
            if iri not in changed and moment >= archived.time:
                found.append(dict(archived.summary))  # nothing of it is in memory: as it was archived
            else:
                then = kb.read_with([iri], protocol.neem_summary(iri, moment))
                if then["found"]:
                    found.append(then["summary"])
    out = []
    for e in found:
        e["id"] = episode_id(e["iri"])
        e["state"] = e["status"] = status(e["end"], e["exception"], e["failed"])
        out.append(e)
    return sorted(out, key=lambda e: (e["begin"] is None, e["begin"] or 0.0, e["id"]))


def status(end: float | None, exception: Any, failed_actions: int) -> str:
    """The episode's state: `outcomes.episode_state`."""
    return outcomes.episode_state(end, exception, failed_actions)


def resolve(kb: KnowledgeBase, id: str, as_of: float | str | None = None) -> str:
    """The IRI of the episode with this id; `NotFound` when there is none."""
    if not isinstance(id, str) or not _ID.match(id):
        raise QueryError("domain_error", f"not an episode id: {id!r} (letters, digits, '_', '.', '-')")
    if kb.read(protocol.neem_exists(TRACEBOT + id, _view(as_of)))["exists"]:
        return TRACEBOT + id
    if TRACEBOT + id in kb.archived() and _exists_archived(kb, TRACEBOT + id, _view(as_of)):
        return TRACEBOT + id
    for e in list_episodes(kb, as_of):
        if e["id"] == id:
            return e["iri"]
    raise NotFound(f"no episode {id!r}")


def _exists_archived(kb: KnowledgeBase, iri: str, moment: float | None) -> bool:
    """Whether the archived episode `iri` was an episode now (None) or at `moment`."""
    archived = kb.archived()[iri]
    if moment is None or moment >= archived.time:
        return True
    return bool(kb.read_with([iri], protocol.neem_exists(iri, moment))["exists"])


def _read(kb: KnowledgeBase, iri: str, request: Any, as_of: float | None) -> dict[str, Any]:
    """A NEEM read about `iri`: in memory, or with its archived facts loaded (now is `latest`)."""
    if iri not in kb.archived():
        return kb.read(request(iri, as_of))
    return kb.read_with([iri], request(iri, protocol.LATEST if as_of is None else as_of))


@dataclass
class EpisodeFacts:
    """An episode's facts: `[s, p, o, since, until]` rows (o JSON-encoded, `"inf"` open),
    its owned nodes, and the super-properties / super-classes of what the facts use."""

    iri: str
    facts: list[list[Any]]
    nodes: list[str]
    properties: dict[str, list[str]]
    classes: dict[str, list[str]]

    @property
    def id(self) -> str:
        return episode_id(self.iri)


#: The atoms the bridge gives as JSON's constants; in the IRI table they are resource names.
_CONSTANT_ATOMS = {True: "true", False: "false", None: "null"}


def facts(kb: KnowledgeBase, iri: str, as_of: float | str | None = None) -> EpisodeFacts:
    """The facts of the episode `iri` (now, or as of a past time); `NotFound` if none."""
    reply = _read(kb, iri, protocol.neem_facts, _view(as_of))
    if not reply["found"]:
        raise NotFound(f"no episode {iri}")
    names = [n if isinstance(n, str) else _CONSTANT_ATOMS[n] for n in reply["iris"]]
    rows = []
    for row in reply["facts"]:  # see kb_neem:fact_row/3
        o = row[2]
        value = o[0] if isinstance(o, list) else {"@id": names[o]}
        since, until = (row[3], row[4]) if len(row) == 5 else (0.0, "inf")
        rows.append([names[row[0]], names[row[1]], value, since, until])
    return EpisodeFacts(iri, rows, [names[i] for i in reply["nodes"]], dict(reply["properties"]),
                        dict(reply["classes"]))


def create(kb: KnowledgeBase, name: str, actor: str, begin: float | None = None,
           role: str = "local") -> dict[str, Any]:
    """Tells a new episode named `name`, begun at `begin` (default now); returns `{"id", "iri", "tx"}`."""
    iri = f"{TRACEBOT}Episode_{uuid.uuid4().hex}"
    e = prolog_text.atom(iri)
    when = prolog_text.number(time.time() if begin is None else begin)
    query = (f"kb_project([is_episode({e}), triple({e}, rdfs:label, {prolog_text.string(name)}), "
             f"event_interval({e}, {when}, _)])")
    reply = kb.tell(query, reason=f"episode {name!r} created", actor=actor, role=role)
    return {"id": episode_id(iri), "iri": iri, "tx": reply["tx"]}


def end(kb: KnowledgeBase, iri: str, actor: str, end: float | None = None, exception: str | None = None,
        role: str = "local") -> dict[str, Any]:
    """Tells the end of episode `iri` (default now; with the exception that ended it, if any);
    `{"tx", "checkpoint"}`, the checkpoint the knowledge base signs at every episode end."""
    e = prolog_text.atom(iri)
    facts = [f"event_interval({e}, _, {prolog_text.number(time.time() if end is None else end)})"]
    if exception is not None:
        facts.append(f"triple({e}, tracebot:hasException, {prolog_text.string(exception)})")
    reply = kb.tell("kb_project([" + ", ".join(facts) + "])", reason="episode ended", actor=actor, role=role)
    checkpoint = kb.checkpoint() if kb.data_dir is not None else None
    return {"tx": reply["tx"], "checkpoint": checkpoint}


class _Index:
    """The facts of an episode by subject and property."""

    def __init__(self, rows: list[list[Any]]) -> None:
        self.by: dict[str, dict[str, list[Any]]] = {}
        for s, p, o, _, _ in rows:
            self.by.setdefault(s, {}).setdefault(p, []).append(o)

    def values(self, s: str, p: str) -> list[Any]:
        return self.by.get(s, {}).get(p, [])

    def iris(self, s: str, p: str) -> list[str]:
        return [v["@id"] for v in self.values(s, p) if isinstance(v, dict) and "@id" in v]

    def one(self, s: str, p: str) -> Any:
        found = self.values(s, p)
        return found[0] if found else None


def _number(value: Any) -> float | None:
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, dict) and "@value" in value:
        try:
            return float(value["@value"])
        except ValueError:
            return None
    return None


def _state(index: _Index, action: str, end: float | None) -> str:
    return outcomes.action_state(index.iris(action, HAS_STATE), end)


def _parameters(index: _Index, action: str, prop: str) -> dict[str, Any]:
    out = {}
    for p in index.iris(action, prop):
        name = index.one(p, PARAM_ID)
        out[str(name) if name is not None else local_name(p)] = index.one(p, DATA_VALUE)
    return out


def _node(index: _Index, iri: str, parents: dict[str, list[str]]) -> dict[str, Any]:
    interval = index.iris(iri, HAS_TIME_INTERVAL)
    begin = _number(index.one(interval[0], HAS_BEGIN)) if interval else None
    end = _number(index.one(interval[0], HAS_END)) if interval else None
    types = index.iris(iri, RDF_TYPE)
    tasks = index.iris(iri, EXECUTES_TASK)
    task_roles = {r for t in tasks for r in index.iris(t, IS_TASK_OF)}
    node: dict[str, Any] = {
        "id": local_name(iri), "iri": iri, "label": index.one(iri, RDFS_LABEL),
        "types": types,
        "tasks": [{"iri": t, "types": index.iris(t, RDF_TYPE)} for t in tasks],
        "participants": [
            {"iri": p, "types": index.iris(p, RDF_TYPE),
             "roles": [r for r in index.iris(p, HAS_ROLE) if r in task_roles]}
            for p in index.iris(iri, HAS_PARTICIPANT)],
        "performed_by": index.iris(iri, IS_PERFORMED_BY),
        "begin": begin, "end": end, "state": _state(index, iri, end),
        "exception": index.one(iri, HAS_EXCEPTION),
        "inputs": _parameters(index, iri, HAS_INPUT), "outputs": _parameters(index, iri, HAS_OUTPUT),
        "verification": None, "feasibility": None,
    }
    if VERIFY in types or index.values(iri, HAS_RESULT):
        result = index.one(iri, HAS_RESULT)
        provenance = {k: index.one(iri, p) for k, p in PROVENANCE.items() if index.one(iri, p) is not None}
        node["verification"] = {"result": result, "verdict": outcomes.verdict(result),
                                "score": index.one(iri, HAS_SCORE), "evidence": index.values(iri, HAS_EVIDENCE)}
        if provenance:  # a learned model's verdict (issue 19): its model and training data
            node["verification"]["provenance"] = provenance
    if index.values(iri, FEASIBILITY["answer"]):  # asked before it ran (check_feasible)
        node["feasibility"] = {key: index.one(iri, p) for key, p in FEASIBILITY.items()}
    children = [_node(index, c, parents) for c in parents.get(iri, [])]
    node["children"] = sorted(children, key=lambda n: (n["begin"] is None, n["begin"] or 0.0, n["id"]))
    return node


def tree(data: EpisodeFacts) -> dict[str, Any]:
    """The episode as a tree: the episode node with its actions nested as `children`.

    Each node has id, iri, label, types, tasks, participants (with the roles they have,
    `dul:hasRole`, among those the action's task defines, `dul:isTaskOf`), performed_by,
    begin, end, state (an execution state of `outcomes`), exception, inputs, outputs (by
    parameter name), verification (`{"result", "verdict", "score", "evidence"}` for a
    verification action, `verdict` one of `outcomes.VERDICTS`, else None), feasibility
    (`{"answer", "policy", "decision", "explanation"}` when `check_feasible` asked before the
    action ran, the explanation as JSON text; else None) and children
    ordered by begin. The episode node has `world_state` (`{"iri", "batch", "lot", "sample",
    "operator"}`, the run's own state and context, or None). Its `state` is the episode's (`outcomes.episode_state`;
    `status` is the same word) and it carries the counts of `outcomes.tally` (without
    `states` and `verdicts`, which `tally(walk(root))` gives).
    """
    index = _Index(data.facts)
    nodes = set(data.nodes)
    parents: dict[str, list[str]] = {}
    seen = {data.iri}
    queue = [data.iri]
    while queue:  # breadth first, each event once, even if the hierarchy has a cycle
        parent = queue.pop(0)
        for child in index.iris(parent, HAS_CONSTITUENT):
            if child in nodes and child not in seen:
                seen.add(child)
                parents.setdefault(parent, []).append(child)
                queue.append(child)
    root = _node(index, data.iri, parents)
    states = index.iris(data.iri, HAS_WORLD_STATE)
    root["world_state"] = {"iri": states[0], **{key: index.one(states[0], p) for key, p in CONTEXT.items()}} \
        if states else None
    counts = outcomes.tally(walk(root))
    root["state"] = root["status"] = status(root["end"], root["exception"], counts["failed"])
    root.update((k, v) for k, v in counts.items() if k not in ("states", "verdicts"))
    return root


def summary(data: EpisodeFacts) -> dict[str, Any]:
    """The episode's label, begin, end and state (`status` the same), without building its tree."""
    index = _Index(data.facts)
    interval = index.iris(data.iri, HAS_TIME_INTERVAL)
    end = _number(index.one(interval[0], HAS_END)) if interval else None
    failed = sum(1 for n in data.nodes if n != data.iri and SOMA + "ExecutionState_Failed" in index.iris(n, HAS_STATE))
    return {"label": index.one(data.iri, RDFS_LABEL),
            "begin": _number(index.one(interval[0], HAS_BEGIN)) if interval else None,
            "end": end, "state": (state := status(end, index.one(data.iri, HAS_EXCEPTION), failed)),
            "status": state}


def walk(node: dict[str, Any]) -> list[dict[str, Any]]:
    """The actions below a tree node, depth first, in order."""
    out = []
    stack = list(reversed(node["children"]))
    while stack:
        n = stack.pop()
        out.append(n)
        stack.extend(reversed(n["children"]))
    return out


def evidence_digests(node: dict[str, Any]) -> list[str]:
    """The `sha256:<hex>` evidence references of a verification node."""
    v = node.get("verification") or {}
    return [e for e in v.get("evidence", []) if isinstance(e, str) and e.startswith("sha256:")]


def audit_bundle(kb: KnowledgeBase, data: EpisodeFacts) -> dict[str, Any] | None:
    """The audit bundle (`tracekb.kb.trail.audit.bundle`) of the journal entries that mention the episode's
    nodes, against a fresh checkpoint (the newest saved one when `kb` is read-only); None for a
    knowledge base without a journal (in memory)."""
    if kb.data_dir is None:
        return None
    nodes = set(data.nodes)
    intervals = [o["@id"] for s, p, o, _, _ in data.facts
                 if p == HAS_TIME_INTERVAL and s in nodes and isinstance(o, dict) and "@id" in o]
    seqs = kb.entries_mentioning(nodes, intervals)
    return kb.audit_bundle(seqs)
