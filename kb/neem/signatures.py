"""The manifestation of review signatures, wherever an episode is shown (issue 18; Part 11 §11.50).

Part 11 §11.50 wants a signed record to show, with the signature, the signer's printed name,
the date and time of signing, and the meaning.  `manifestations(kb, iri)` gives them for an
episode, oldest first, in one shape for every view (`GET /neems/{id}`, `GET /neems/{id}/signatures`,
the report, the RDF and PROV exports, the REPL):

    {"tx", "signed" (RFC 3339 UTC, the journal's time of the signature entry), "printed_name",
     "signer", "meaning", "program" (the API token's name), "role", "digest", "entries",
     "valid", "problem", "text"}

`text` is the manifestation as one line: `Dr. Ada Auditor (ada), reviewed, 2026-12-16T21:00:00.123456Z`.
A signature made before issue 18 has no signer: its printed name is None and `text` says so.

`record(kb, data)` is what a signature of the episode would cover now: the entries that
mention it and the digest of their leaf hashes (as `KnowledgeBase.sign_episode` computes it),
so that a signer can bind a request to the record they reviewed.  `duplicate` finds the
existing signature that a new one would repeat.
"""

from __future__ import annotations

import hashlib
from datetime import datetime
from typing import TYPE_CHECKING, Any

from tracekb.kb.trail.journal import FIELDS, canonical
from tracekb.kb.trail.merkle import leaf_hash

from . import episodes

if TYPE_CHECKING:
    from tracekb.kb.engine.knowledge_base import KnowledgeBase


def text(sig: dict[str, Any]) -> str:
    """The manifestation line of a signature (`audit.signatures` shape or a manifestation)."""
    when = sig.get("signed") or sig.get("utc")
    if sig.get("printed_name"):
        return f"{sig['printed_name']} ({sig['signer']}), {sig['meaning']}, {when}"
    return f"{sig.get('program') or sig.get('name')} (an API token; no signer re-authenticated), {sig['meaning']}, {when}"


def manifestation(sig: dict[str, Any]) -> dict[str, Any]:
    """One signature of `KnowledgeBase.signatures` as the views show it (module docstring)."""
    out = {"tx": sig["tx"], "signed": sig["utc"], "printed_name": sig.get("printed_name"), "signer": sig.get("signer"),
           "meaning": sig["meaning"], "program": sig["name"], "role": sig["role"], "digest": sig["digest"],
           "entries": len(sig.get("seqs") or []), "valid": sig["valid"], "problem": sig.get("problem")}
    out["text"] = text(out)
    return out


def _seconds(utc: str) -> float:
    return datetime.fromisoformat(utc.replace("Z", "+00:00")).timestamp()


def manifestations(kb: KnowledgeBase, iri: str, as_of: float | str | None = None) -> list[dict[str, Any]]:
    """The episode's signatures, oldest first; only those made by `as_of` when given.  An
    in-memory store has no journal, hence no signatures: []."""
    if kb.data_dir is None:
        return []
    found = [manifestation(s) for s in kb.signatures(iri)]
    if as_of is None:
        return found
    until = episodes.parse_time(as_of)
    return [m for m in found if _seconds(m["signed"]) <= until]


def record(kb: KnowledgeBase, data: episodes.EpisodeFacts) -> dict[str, Any]:
    """What a signature of the episode would cover now: `{"episode", "entries", "digest"}`
    (`digest`: hex SHA-256 of the entries' leaf hashes in seq order)."""
    nodes = [data.iri, *(n for n in data.nodes if n != data.iri)]
    seqs = sorted(set(kb.entries_mentioning(nodes)))
    digest = hashlib.sha256()
    for seq in seqs:
        entry = kb.entry(seq)
        digest.update(leaf_hash(canonical(tuple(entry[f] for f in FIELDS))))
    return {"episode": data.iri, "entries": len(seqs), "digest": digest.hexdigest(), "seqs": seqs}


def duplicate(signatures: list[dict[str, Any]], signer: str, meaning: str, seqs: list[int]) -> dict[str, Any] | None:
    """The valid signature by `signer` with `meaning` over exactly the entries `seqs`, if any
    (`KnowledgeBase.signatures` shape).  Entries are never changed in place, so the same entries
    with a valid digest are the same, unchanged record."""
    covered = sorted(set(seqs))
    for sig in signatures:
        if sig["valid"] and sig.get("signer") == signer and sig["meaning"] == meaning and sig["seqs"] == covered:
            return sig
    return None


def rdf_facts(signed: list[dict[str, Any]], episode: str) -> list[list[Any]]:
    """The manifestations as facts for the RDF exports (`[s, p, o, since, until]` rows):
    `urn:tracekb:signature:<tx>` a `urn:tracekb:ns#ReviewSignature`, `…#signs` the episode, with its
    printed name, signer id, meaning, time (`xsd:dateTime`), digest, journal entry and validity."""
    rows: list[list[Any]] = []
    for m in signed:
        node = f"urn:tracekb:signature:{m['tx']}"
        values: list[tuple[str, Any]] = [
            (RDF_TYPE, {"@id": TRACEKB + "ReviewSignature"}), (TRACEKB + "signs", {"@id": episode}),
            (TRACEKB + "meaning", m["meaning"]), (TRACEKB + "signedAt", {"@value": m["signed"], "@type": XSD_DATE_TIME}),
            (TRACEKB + "program", m["program"]), (TRACEKB + "digest", m["digest"]),
            (TRACEKB + "journalEntry", m["tx"]), (TRACEKB + "valid", m["valid"]),
            (TRACEKB + "manifestation", m["text"])]
        if m["printed_name"]:
            values += [(TRACEKB + "printedName", m["printed_name"]), (TRACEKB + "signer", m["signer"])]
        rows += [[node, p, o, 0, "inf"] for p, o in values]
    return rows


#: The namespace of the export terms (a `#` namespace, so that RDF/XML can name the properties).
TRACEKB = "urn:tracekb:ns#"
RDF_TYPE = episodes.RDF_TYPE
XSD_DATE_TIME = "http://www.w3.org/2001/XMLSchema#dateTime"

