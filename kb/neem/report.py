"""The audit report of an episode: one self-contained HTML page an inspector can read.

`render(kb, id)` shows the episode's timeline (a bar per action, coloured by outcome), its
action tree, each verification with its evidence digests and verdict, what the knowledge
base knew when each action began (`is_feasible` asked *as of* the action's begin, with the
explanation), the review signatures and the integrity status (the journal's offline
verification and the inclusion proofs of the episode's own entries; a verification whose
entries fail either is marked NOT VERIFIED on its own row). No script, no
external resource: the page is the same file wherever it is opened.
"""

from __future__ import annotations

import json
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING, Any

from jinja2 import Environment, FileSystemLoader, select_autoescape

from tracekb.kb import prolog_text
from tracekb.kb.errors import QueryError
from tracekb.kb.trail import audit

from . import episodes
from .blobs import BlobStore

if TYPE_CHECKING:
    from tracekb.kb.engine.knowledge_base import KnowledgeBase

#: Feasibility is asked as of the begin of at most this many actions (the earliest ones).
MAX_AS_OF = 100
OUTCOMES = {  # outcome -> (colour, legend)
    "succeeded": ("#2e7d32", "succeeded"),
    "failed": ("#c62828", "failed"),
    "rejected": ("#ef6c00", "verification found the condition false"),
    "running": ("#1565c0", "running (no end)"),
    "unknown": ("#757575", "outcome unknown"),
}

_env = Environment(loader=FileSystemLoader(Path(__file__).with_name("templates")),
                   autoescape=select_autoescape(["html", "j2"]), trim_blocks=True, lstrip_blocks=True)
_env.filters["local"] = episodes.local_name


def utc(seconds: float | None) -> str:
    """RFC 3339 UTC with milliseconds, or an en dash."""
    if seconds is None:
        return "–"
    try:
        return datetime.fromtimestamp(seconds, timezone.utc).strftime("%Y-%m-%dT%H:%M:%S.%f")[:-3] + "Z"
    except (OverflowError, OSError, ValueError):  # a time told far outside the calendar
        return f"{seconds!r} s"


def outcome(node: dict[str, Any]) -> str:
    """A node's outcome for its colour: a verification's verdict, else its execution state."""
    verification = node["verification"]
    if node["state"] == "succeeded" and verification is not None and verification["result"] is False:
        return "rejected"
    return node["state"] if node["state"] in OUTCOMES else "unknown"


def verdict(node: dict[str, Any]) -> str:
    result = (node["verification"] or {}).get("result")
    return {True: "PASS", False: "FAIL"}.get(result, "UNKNOWN") if isinstance(result, bool) or result is None else str(result)


def _timeline(root: dict[str, Any], actions: list[tuple[int, dict[str, Any]]]) -> dict[str, Any]:
    times = [t for _, n in actions for t in (n["begin"], n["end"]) if t is not None]
    times += [t for t in (root["begin"], root["end"]) if t is not None]
    start, stop = (min(times), max(times)) if times else (0.0, 1.0)
    span = max(stop - start, 1e-6)
    rows = []
    for depth, node in actions:
        row = {"node": node, "depth": depth, "outcome": outcome(node), "bar": None}
        if node["begin"] is not None:
            end = node["end"] if node["end"] is not None else stop
            left = (node["begin"] - start) / span * 100
            row["bar"] = {"left": round(left, 3), "width": round(max((end - node["begin"]) / span * 100, 0.4), 3)}
        rows.append(row)
    return {"start": start, "stop": stop, "rows": rows}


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


def _because(explanation: dict[str, Any] | None) -> list[str]:
    """The first lines of an explanation (`explain: true`), for the page."""
    lines = []
    for item in (explanation or {}).get("because", [])[:4]:
        rule = f" (rule {item['rule']})" if "rule" in item else ""
        if "fact" in item:
            f = item["fact"]
            lines.append(f"fact {_show(f['s'])} {_show(f['p'])} {_show(f['o'])}, believed since "
                         f"{utc(item['believed_since'])}{rule}")
        elif "missing" in item:
            lines.append(f"missing {item['missing']}{rule}")
        else:
            kind = next(iter(k for k in item if k != "rule"), "item")
            lines.append(f"{kind.replace('_', ' ')} {_show(item[kind])}{rule}")
    return lines


def _feasibility(kb: KnowledgeBase, actions: list[dict[str, Any]]) -> tuple[list[dict[str, Any]], int]:
    """`is_feasible(A)` as of each action's begin, for the earliest `MAX_AS_OF` actions."""
    timed = sorted((a for a in actions if a["begin"] is not None), key=lambda a: a["begin"])
    out = []
    for action in timed[:MAX_AS_OF]:
        try:
            answer = kb.ask(f"is_feasible({prolog_text.atom(action['iri'])})", limit=1, as_of=action["begin"],
                            explain=True)
            truth, because = answer["truth"], _because(answer.get("explanation"))
        except QueryError as exc:
            truth, because = "error", [f"{exc.type}: {exc.message}"]
        out.append({"node": action, "as_of": utc(action["begin"]), "truth": truth, "because": because})
    return out, max(len(timed) - MAX_AS_OF, 0)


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


def render(kb: KnowledgeBase, id: str, blobs: BlobStore | None = None) -> str:
    """The report of episode `id` as one HTML page; `blobs` is where evidence is checked
    (default `<data>/blobs`)."""
    iri = episodes.resolve(kb, id)
    data = episodes.facts(kb, iri)
    root = episodes.tree(data)
    if blobs is None and kb.data_dir is not None:
        blobs = BlobStore(kb.data_dir / "blobs")
    depths = _depths(root)
    actions = [n for _, n in depths]
    integrity = _integrity(kb, data)
    verifications = [{"node": n, "verdict": verdict(n), "outcome": outcome(n), "evidence": _evidence(n, blobs),
                      "problems": _row_problems(n, integrity)}
                     for n in actions if n["verification"] is not None]
    feasibility, skipped = _feasibility(kb, actions)
    try:
        signatures = kb.signatures(iri)
    except QueryError as exc:
        signatures, signature_problem = [], f"{exc.type}: {exc.message}"
    else:
        signature_problem = None
    return _env.get_template("report.html.j2").render(
        root=root, timeline=_timeline(root, depths), actions=actions, verifications=verifications,
        feasibility=feasibility, feasibility_skipped=skipped, max_as_of=MAX_AS_OF,
        signatures=signatures, signature_problem=signature_problem, integrity=integrity,
        outcomes=OUTCOMES, utc=utc, local=episodes.local_name, generated=utc(time.time()), tx=kb.tx,
        counts={k: sum(1 for a in actions if outcome(a) == k) for k in OUTCOMES})
