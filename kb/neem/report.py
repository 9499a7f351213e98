"""The audit report of an episode: one self-contained HTML page an inspector can read.

`render(kb, id)` shows the episode's timeline (a bar per action coloured by its execution
state, a marker per verification coloured by its verdict, both in the words of `outcomes`,
on a time axis with ticks), its action tree, each verification with its evidence digests and
verdict, and for a learned model's verdict the model, what it was trained on (simulated or
recorded data, the dataset's digest) and its validation status now (`validations`), what the knowledge base knew when each action was decided (`is_feasible` asked *as
of* the action's begin, or of the moment the knowledge base learned of it if later, for the
actions a feasibility rule applies to, with the explanation's decisive atoms, or on request
(`explain="all"`) every atom the rule bodies miss; the others are named as having none), the review
signatures and the integrity status (the journal's offline verification and the inclusion
proofs of the episode's own entries; a verification whose entries fail either is marked NOT
VERIFIED on its own row). No script, no external resource: the page is the same file
wherever it is opened, and prints on A4 (`@media print`).
"""

from __future__ import annotations

import json
import math
import re
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING, Any

from jinja2 import Environment, FileSystemLoader, select_autoescape

from tracekb.kb import prolog_text
from tracekb.kb.errors import QueryError
from tracekb.kb.trail import audit

from . import episodes, outcomes, validations
from .blobs import BlobStore

if TYPE_CHECKING:
    from tracekb.kb.engine.checks import Explain
    from tracekb.kb.engine.knowledge_base import KnowledgeBase

#: Feasibility is asked as of the begin of at most this many actions (the earliest ones).
MAX_AS_OF = 100
#: The colour of each word of `outcomes`: execution states (bars) and verdicts (markers).
#: The same word has the same colour wherever it appears.
STATE_COLOURS = {
    outcomes.SUCCEEDED: "#2e7d32", outcomes.FAILED: "#c62828", outcomes.CANCELLED: "#6d4c41",
    outcomes.PAUSED: "#8e24aa", outcomes.PENDING: "#00838f", outcomes.RUNNING: "#1565c0",
    outcomes.UNKNOWN: "#757575",
}
VERDICT_COLOURS = {outcomes.PASSED: "#2e7d32", outcomes.FAILED: "#c62828", outcomes.UNDECIDED: "#757575"}
#: Tick steps of the time axis, in seconds; the smallest that gives at most `MAX_TICKS` ticks.
TICK_STEPS = (0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1, 2, 5, 10, 15, 30, 60, 120, 300, 600,
              900, 1800, 3600, 7200, 10800, 21600, 43200, 86400)
MAX_TICKS = 6
RDF_TYPE = "http://www.w3.org/1999/02/22-rdf-syntax-ns#type"
#: The leading class atom of a rule body as the store writes it: `triple(_G1,'rdf:type','Class')`.
_CLASS_ATOM = re.compile(r"triple\((_\w*),'" + re.escape(RDF_TYPE) + r"','((?:[^'\\]|\\.)*)'\)\Z")

_env = Environment(loader=FileSystemLoader(Path(__file__).with_name("templates")),
                   autoescape=select_autoescape(["html", "j2"]), trim_blocks=True, lstrip_blocks=True)
_env.filters["local"] = episodes.local_name
_env.filters["local_or_any"] = lambda iri: "any action" if iri is None else episodes.local_name(iri)


def utc(seconds: float | None) -> str:
    """RFC 3339 UTC with milliseconds, or an en dash."""
    if seconds is None:
        return "–"
    try:
        return datetime.fromtimestamp(seconds, timezone.utc).strftime("%Y-%m-%dT%H:%M:%S.%f")[:-3] + "Z"
    except (OverflowError, OSError, ValueError):  # a time told far outside the calendar
        return f"{seconds!r} s"


def verdict(node: dict[str, Any]) -> str | None:
    """A verification node's verdict (`outcomes.VERDICTS`); None for another action."""
    return None if node["verification"] is None else node["verification"]["verdict"]


def _ticks(start: float, stop: float) -> list[dict[str, Any]]:
    """Ticks at round multiples of a step, inside [start, stop]: `{"left": %, "label", "major"}`.

    At most `MAX_TICKS`; the `major` ones, one or two, are those narrow screens and print label. Labels are UTC times of day (with milliseconds when
    the step is under a second); the axis' two ends carry the full dates."""
    span = stop - start
    if span <= 0:
        return []
    step = next((s for s in TICK_STEPS if span / s <= MAX_TICKS), None)
    if step is None:  # longer than six days: whole days
        step = 86400 * math.ceil(span / 86400 / MAX_TICKS)
    n = math.ceil(start / step - 1e-9)
    out = []
    while (t := n * step) <= stop + 1e-9:
        try:
            when = datetime.fromtimestamp(t, timezone.utc)
        except (OverflowError, OSError, ValueError):
            return []
        label = when.strftime("%H:%M:%S.%f")[:-3] if step < 1 else when.strftime("%H:%M:%S")
        if step >= 86400:
            label = when.strftime("%Y-%m-%d")
        out.append({"left": round(max(t - start, 0.0) / span * 100, 3), "label": label})
        n += 1
    # N ticks span less than N + 1 steps, so majors every second tick of up to four, or every
    # third of five or six, lie at least two fifths of the axis apart: room for a label that
    # is anchored at an end of the axis beside one that is centred.
    every = 2 if len(out) <= 4 else 3
    for i, tick in enumerate(out):
        tick["major"] = i % every == 0
    return out


def _timeline(root: dict[str, Any], actions: list[tuple[int, dict[str, Any]]]) -> dict[str, Any]:
    times = [t for _, n in actions for t in (n["begin"], n["end"]) if t is not None]
    times += [t for t in (root["begin"], root["end"]) if t is not None]
    start, stop = (min(times), max(times)) if times else (0.0, 1.0)
    span = max(stop - start, 1e-6)
    rows = []
    for depth, node in actions:
        # An action is a bar coloured by its execution state; a verification, which takes
        # no time worth drawing, a marker at its begin coloured by its verdict.
        row = {"node": node, "depth": depth, "state": node["state"], "verdict": verdict(node), "bar": None,
               "marker": None}
        if node["begin"] is not None:
            left = round((node["begin"] - start) / span * 100, 3)
            if row["verdict"] is not None:
                row["marker"] = {"left": left}
            else:
                end = node["end"] if node["end"] is not None else stop
                row["bar"] = {"left": left, "width": round(max((end - node["begin"]) / span * 100, 0.4), 3)}
        rows.append(row)
    return {"start": start, "stop": stop, "rows": rows, "ticks": _ticks(start, stop)}


def _depths(node: dict[str, Any], depth: int = 0) -> list[tuple[int, dict[str, Any]]]:
    out = []
    for child in node["children"]:
        out.append((depth, child))
        out += _depths(child, depth + 1)
    return out


def _show(value: Any) -> str:
    """A JSON-encoded value, short: an IRI by its local name."""
    if isinstance(value, dict) and "@id" in value:
        return episodes.local_name(value["@id"])
    if isinstance(value, dict) and "@value" in value:
        return str(value["@value"])
    return str(value)


def _because(explanation: dict[str, Any] | None, rules: set[str] | None, limit: int | None) -> list[str]:
    """The lines of an explanation, at most `limit`: facts, and what the rule bodies miss, each
    with its rule; only those of `rules` (None: of every rule).  The engine has focused it
    already (`explain=True`: the decisive atoms, QUERY_LANGUAGE.md section 5); the report keeps
    the lines of the rules its Rules column names."""
    lines = []
    for item in (explanation or {}).get("because", []):
        if "undecided" in item or rules is not None and "rule" in item and item["rule"] not in rules:
            continue
        rule = f" (rule {item['rule']})" if "rule" in item else ""
        if "fact" in item:
            f = item["fact"]
            lines.append(f"fact {_show(f['s'])} {_show(f['p'])} {_show(f['o'])}, believed since "
                         f"{utc(item['believed_since'])}{rule}")
        elif "missing" in item:
            lines.append(f"missing {item['missing']}{rule}")
        elif set(item) == {"rule"}:  # a rule that applied (kb_api:item_json(rule(Label), ...))
            lines.append(f"rule {item['rule']} applied")
        else:
            kind = next(iter(k for k in item if k != "rule"))
            lines.append(f"{kind.replace('_', ' ')} {_show(item[kind])}{rule}")
        if len(lines) == limit:
            break
    return lines


#: At most this many lines of a focused explanation per action; a full one (`explain="all"`) has every
#: line, of every rule.
MAX_BECAUSE = 6


def feasibility_rules(kb: KnowledgeBase) -> list[tuple[str, str | None]]:
    """The loaded rules that conclude `is_feasible`: (label, the class their body starts with,
    or None when it starts otherwise, so that it may apply to any action)."""
    reply = kb.ask("swrl_rule(L, triple(_, tracebot:is_feasible, _), B)", limit=10_000)
    out = []
    for s in reply["solutions"]:
        body = s.get("B") or []
        first = body[0].get("term", "") if body and isinstance(body[0], dict) else ""
        match = _CLASS_ATOM.match(first)
        out.append((str(s["L"]), match.group(2).replace("\\'", "'") if match else None))
    return out


def _applicable(kb: KnowledgeBase, action: dict[str, Any], rules: list[tuple[str, str | None]],
                episode: str) -> list[str]:
    """The labels of the feasibility rules whose leading class the action is an instance of.

    Asked now, not as of the action's begin: an action's class is told with its start, which
    the knowledge base learns a moment after the robot's clock read the begin."""
    if not rules:
        return []
    reply = kb.ask_about([episode], f"has_type({prolog_text.atom(action['iri'])}, C)", limit=10_000)
    classes = {c["@id"] for c in (s.get("C") for s in reply["solutions"]) if isinstance(c, dict) and "@id" in c}
    return [label for label, cls in rules if cls is None or cls in classes]


def decided_at(kb: KnowledgeBase, action: dict[str, Any]) -> float:
    """When the robot decided to run `action`, as the knowledge base saw it: its begin, or, if
    later, the transaction time of the first journal entry naming it.  A traced action is told
    with its start, a moment after the robot's clock read the begin; asked as of the begin
    itself, the knowledge base did not yet know the action, so every precondition was unknown.
    Without a journal (in memory) it is the begin."""
    begin = float(action["begin"])
    if kb.data_dir is None:
        return begin
    seqs = kb.entries_mentioning([action["iri"]], intervals=[])
    return max(begin, float(kb.entry(seqs[0])["time"])) if seqs else begin


def _feasibility(kb: KnowledgeBase, actions: list[dict[str, Any]], explain: Explain, episode: str) -> dict[str, Any]:
    """`is_feasible(A)` as of when each action was decided (`decided_at`), for the earliest
    `MAX_AS_OF` actions that a feasibility rule applies to, each with the lines of its
    explanation (`explain`: True, the decisive atoms; "all", every missing atom).

    `rows`, `skipped` (later actions not asked), `without` (actions no rule applies to) and
    `rules` (label, class) of the knowledge base."""
    try:
        rules = feasibility_rules(kb)
    except QueryError as exc:
        return {"rows": [], "skipped": 0, "without": [], "rules": [], "problem": f"{exc.type}: {exc.message}"}
    timed = sorted((a for a in actions if a["begin"] is not None), key=lambda a: a["begin"])
    rows, without, skipped = [], [], 0
    for action in timed:
        applicable = _applicable(kb, action, rules, episode)
        if not applicable:
            without.append(action)
            continue
        if len(rows) == MAX_AS_OF:
            skipped += 1
            continue
        try:
            as_of = decided_at(kb, action)
            answer = kb.ask_about([episode], f"is_feasible({prolog_text.atom(action['iri'])})", limit=1,
                                  as_of=as_of, explain=explain)
            truth = answer["truth"]
            full = explain == "all"
            because = _because(answer.get("explanation"), None if full else set(applicable), None if full else MAX_BECAUSE)
        except QueryError as exc:
            as_of, truth, because = action["begin"], "error", [f"{exc.type}: {exc.message}"]
        rows.append({"node": action, "as_of": as_of, "truth": truth, "rules": applicable, "because": because})
    return {"rows": rows, "skipped": skipped, "without": without, "rules": rules, "problem": None}


def _evidence(node: dict[str, Any], store: BlobStore | None) -> list[dict[str, Any]]:
    items = []
    for value in (node["verification"] or {}).get("evidence", []):
        if isinstance(value, str) and value.startswith("sha256:"):
            digest = value[len("sha256:"):]
            if store is None:
                state = "not checked"
            else:
                try:
                    store.get(digest)
                    state = "stored, content matches"
                except QueryError as exc:
                    state = "missing" if exc.type == "existence_error" else exc.message
            items.append({"digest": value, "state": state})
        else:
            items.append({"digest": None, "value": value.get("@id") if isinstance(value, dict) else value,
                          "state": "not a blob"})
    return items


def _integrity(kb: KnowledgeBase, data: episodes.EpisodeFacts) -> dict[str, Any]:
    """The journal's verification and the episode's inclusion proofs; `texts` are the episode's
    entries (seq -> (query, changes)), `failed` the problem of each that fails either, and
    `unproven` the problem that leaves every entry unproven (None when there is none)."""
    journal = kb.integrity()
    out: dict[str, Any] = {"journal": journal, "entries": None, "checkpoint_size": None, "problems": [],
                           "texts": {}, "failed": {}, "unproven": None}
    try:
        bundle = episodes.audit_bundle(kb, data)
    except QueryError as exc:
        out["problems"] = [f"{exc.type}: {exc.message}"]
        out["unproven"] = out["problems"][0]
        return out
    if bundle is None:
        out["problems"] = ["in memory: no journal, so no inclusion proofs"]
        out["unproven"] = out["problems"][0]
        return out
    out["entries"] = len(bundle["entries"])
    out["checkpoint_size"] = int(bundle["checkpoint"].splitlines()[1])
    found = audit.bundle_problems(bundle)
    out["problems"] = [text for _, text in found]
    out["unproven"] = next((text for seq, text in found if seq is None), None)
    failed = out["failed"]
    failed.update((seq, text) for seq, text in found if seq is not None)
    for item in bundle["entries"]:
        entry = json.loads(item["entry"])
        out["texts"][item["seq"]] = (entry["query"], entry["changes"])
        if item["seq"] not in failed and any(lo <= item["seq"] <= hi for lo, hi in journal["failed"]):
            failed[item["seq"]] = f"journal entry {item['seq']} fails the journal's verification"
    return out


def _row_problems(node: dict[str, Any], integrity: dict[str, Any]) -> list[str]:
    """Why the entries that tell about `node` do not verify (empty when they all do)."""
    if integrity["unproven"] is not None:
        return [f"its entries cannot be proven: {integrity['unproven']}"]
    return [integrity["failed"][seq] for seq, texts in sorted(integrity["texts"].items())
            if seq in integrity["failed"] and audit.mentions(texts, [node["iri"]])]


def render(kb: KnowledgeBase, id: str, blobs: BlobStore | None = None, explain: Explain = True) -> str:
    """The report of episode `id` as one HTML page; `blobs` is where evidence is checked
    (default `<data>/blobs`); `explain="all"` shows every atom the feasibility rules miss, not
    only the decisive ones."""
    iri = episodes.resolve(kb, id)
    data = episodes.facts(kb, iri)
    root = episodes.tree(data)
    if blobs is None and kb.data_dir is not None:
        blobs = BlobStore(kb.data_dir / "blobs")
    depths = _depths(root)
    actions = [n for _, n in depths]
    integrity = _integrity(kb, data)
    verifications = [{"node": n, "verdict": verdict(n), "evidence": _evidence(n, blobs),
                      "problems": _row_problems(n, integrity)}
                     for n in actions if n["verification"] is not None]
    models = validations.status(kb, [p["model_digest"] for v in verifications
                                     if "model_digest" in (p := v["node"]["verification"].get("provenance", {}))])
    feasibility = _feasibility(kb, actions, explain, iri)
    try:
        signatures = kb.signatures(iri)
    except QueryError as exc:
        signatures, signature_problem = [], f"{exc.type}: {exc.message}"
    else:
        signature_problem = None
    counts = outcomes.tally(actions)
    return _env.get_template("report.html.j2").render(
        root=root, timeline=_timeline(root, depths), actions=actions, verifications=verifications,
        models=models, feasibility=feasibility, max_as_of=MAX_AS_OF,
        signatures=signatures, signature_problem=signature_problem, integrity=integrity,
        state_colours=STATE_COLOURS, verdict_colours=VERDICT_COLOURS, utc=utc, local=episodes.local_name,
        generated=utc(time.time()), tx=kb.tx, counts=counts, described=outcomes.describe(counts))
