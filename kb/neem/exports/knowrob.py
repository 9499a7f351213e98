"""KnowRob NEEM exports: a tar of a mongodump-style directory, and importing one.

The tar holds one directory, named after the episode id, as `mongodump` writes a database:

- `triples.bson`: one BSON document per fact, in KnowRob 1.x's triple shape: `s`, `p`, `o`,
  `p*` (p and its super-properties), `o*` (for `rdf:type`, o and its super-classes; else
  `[o]`), `graph` (`"user"`), `scope.time.since` / `scope.time.until` (Unix seconds; the
  universal scope is 0 and +inf). `o` is the value itself: an IRI as a string, a number, a
  boolean. A string *literal* (or a literal of any other datatype, written as its lexical
  form) also has `datatype`, the XSD datatype IRI, so it is never mistaken for an IRI;
- `triples.metadata.json`: the collection's indexes, as mongodump writes them;
- `neem.json`: the episode's id, IRI, name, interval, export time, fact count;
- `audit.json`: the audit bundle of the episode's journal entries (`tracekb.kb.trail.audit.bundle`);
  absent when the knowledge base has no journal (in memory).

`import_tar` reads such a tar (or a KnowRob dump without `datatype` fields: a string is an
IRI unless it contains white space or has no `:`) and tells its facts with their scopes.
"""

from __future__ import annotations

import io
import json
import math
import tarfile
import time
from pathlib import PurePosixPath
from typing import TYPE_CHECKING, Any

import bson

from tracekb.kb import prolog_text
from tracekb.kb.errors import QueryError

from ..episodes import RDF_TYPE, RDFS_LABEL, SOMA, EpisodeFacts, episode_id
from .bundle import AUDIT_FILE, Seal, carried, manifest_digest

if TYPE_CHECKING:
    from tracekb.kb.engine.knowledge_base import KnowledgeBase

XSD = "http://www.w3.org/2001/XMLSchema#"
GRAPH = "user"
MAX_MEMBER_BYTES = 256 << 20
# One line for every body that is not a tar: tarfile's own messages list each compression it
# tried, which tells the sender nothing about what to send.
NOT_AN_EXPORT = "expected a KnowRob export: a tar, as GET /neems/{id}/export?format=knowrob gives it"
INDEXES = [
    {"v": 2, "key": {"_id": 1}, "name": "_id_"},
    *({"v": 2, "key": {k: 1 for k in keys}, "name": "_".join(f"{k}_1" for k in keys)}
      for keys in (("s",), ("p",), ("o",), ("p*",), ("o*",), ("s", "p"), ("s", "o*"), ("o", "p*"),
                   ("p", "o*"), ("s", "p", "o"))),
]


def _object(value: Any) -> tuple[Any, str | None]:
    """A JSON-encoded value as a BSON value and its datatype (None for IRIs and native values)."""
    if isinstance(value, dict):
        if "@id" in value:
            return value["@id"], None
        if "@value" in value:
            return str(value["@value"]), value["@type"]
        return str(value.get("term", json.dumps(value))), XSD + "string"
    if isinstance(value, (bool, int, float)):
        return value, None
    if isinstance(value, str):
        return value, XSD + "string"
    return json.dumps(value), XSD + "string"


def _time(value: Any) -> float:
    return math.inf if value == "inf" else float(value)


def documents(data: EpisodeFacts) -> list[dict[str, Any]]:
    """The episode's facts as KnowRob triple documents."""
    docs = []
    for s, p, o, since, until in data.facts:
        value, datatype = _object(o)
        doc: dict[str, Any] = {"s": s, "p": p, "o": value,
                               "p*": data.properties.get(p, [p]),
                               "o*": data.classes.get(value, [value]) if p == RDF_TYPE and datatype is None else [value],
                               "graph": GRAPH,
                               "scope": {"time": {"since": _time(since), "until": _time(until)}}}
        if datatype is not None:
            doc["datatype"] = datatype
        docs.append(doc)
    return docs


def _add(tar: tarfile.TarFile, name: str, content: bytes, mtime: float) -> None:
    info = tarfile.TarInfo(name)
    info.size = len(content)
    info.mtime = int(mtime)
    info.mode = 0o644
    tar.addfile(info, io.BytesIO(content))


def export(data: EpisodeFacts, seal: Seal | None, summary: dict[str, Any]) -> bytes:
    """The tar (uncompressed) of the episode's mongodump-style directory; `audit.json` holds
    the bundle `seal` gives for the digest of the other members (`tracekb.kb.neem.exports.bundle`)."""
    now = time.time()
    meta = {"id": data.id, "iri": data.iri, "name": summary.get("label"), "begin": summary.get("begin"),
            "end": summary.get("end"), "state": summary.get("state"), "status": summary.get("status"), "facts": len(data.facts),
            "exported": now, "format": "knowrob-1 mongodump (tracekb)"}
    root = data.id
    members = {
        f"{root}/triples.bson": b"".join(bson.encode(doc) for doc in documents(data)),
        f"{root}/triples.metadata.json":
            json.dumps({"options": {}, "indexes": INDEXES, "collectionName": "triples"}).encode(),
        f"{root}/neem.json": json.dumps(meta, indent=2).encode(),
    }
    if seal is not None:
        members[f"{root}/{AUDIT_FILE}"] = json.dumps(seal(manifest_digest(members))).encode()
    out = io.BytesIO()
    with tarfile.open(fileobj=out, mode="w", format=tarfile.PAX_FORMAT) as tar:
        for name, content in members.items():
            _add(tar, name, content, now)
    return out.getvalue()


# -- import -------------------------------------------------------------------------------


def read_tar(content: bytes) -> tuple[list[dict[str, Any]], dict[str, Any] | None, dict[str, Any] | None]:
    """The triple documents, the `neem.json` and the `audit.json` of an export tar.

    Only regular files are read and nothing is written to disk, so member names cannot
    escape anywhere. Raises `QueryError` (`syntax_error`) for anything that is not such a tar."""
    try:
        tar = tarfile.open(fileobj=io.BytesIO(content), mode="r:*")
    except (tarfile.TarError, EOFError, OSError):
        raise QueryError("syntax_error", NOT_AN_EXPORT) from None
    found: dict[str, bytes] = {}
    with tar:
        try:
            for member in tar.getmembers():
                name = PurePosixPath(member.name).name
                if not member.isfile() or name not in ("triples.bson", "neem.json", AUDIT_FILE):
                    continue
                if name in found:
                    raise QueryError("syntax_error", f"the archive has more than one {name}")
                if member.size > MAX_MEMBER_BYTES:
                    raise QueryError("resource_error", f"{member.name} is larger than {MAX_MEMBER_BYTES} bytes")
                f = tar.extractfile(member)
                assert f is not None
                found[name] = f.read()
        except (tarfile.TarError, EOFError, OSError):
            raise QueryError("syntax_error", "damaged tar archive; " + NOT_AN_EXPORT) from None
    if "triples.bson" not in found:
        raise QueryError("existence_error", "the archive has no triples.bson (not a KnowRob NEEM export)")
    try:
        docs = bson.decode_all(found["triples.bson"])
    except (bson.errors.BSONError, ValueError, TypeError) as exc:
        raise QueryError("syntax_error", f"triples.bson is not valid BSON: {exc}") from None
    meta = audit = None
    try:
        if "neem.json" in found:
            meta = json.loads(found["neem.json"])
        if AUDIT_FILE in found:
            audit = json.loads(found[AUDIT_FILE])
    except ValueError as exc:
        raise QueryError("syntax_error", f"damaged JSON in the archive: {exc}") from None
    return docs, meta, audit


def _value_text(doc: dict[str, Any], index: int) -> str:
    o = doc.get("o")
    datatype = doc.get("datatype")
    if datatype is not None:
        if not isinstance(datatype, str) or not isinstance(o, (str, int, float, bool)):
            raise QueryError("type_error", f"triples.bson document {index}: bad datatype or literal")
        if datatype == XSD + "string":
            return prolog_text.string(str(o))
        if datatype == XSD + "boolean" and isinstance(o, bool):
            return "'true'^^xsd:boolean" if o else "'false'^^xsd:boolean"
        return f"{prolog_text.atom(str(o).lower() if isinstance(o, bool) else str(o))}^^{prolog_text.atom(datatype)}"
    if isinstance(o, bool):
        return "'true'^^xsd:boolean" if o else "'false'^^xsd:boolean"
    if isinstance(o, int):
        return str(o)
    if isinstance(o, float):
        return prolog_text.number(o)
    if isinstance(o, str):
        if ":" in o and not any(c.isspace() for c in o):
            return prolog_text.atom(o)
        return prolog_text.string(o)
    raise QueryError("type_error", f"triples.bson document {index}: o must be a string, number or boolean")


def fact_text(doc: Any, index: int) -> str:
    """A triple document as a projectable fact, with its scope when it is not universal."""
    if not isinstance(doc, dict):
        raise QueryError("type_error", f"triples.bson document {index} is not a document")
    s, p = doc.get("s"), doc.get("p")
    if not isinstance(s, str) or not s or not isinstance(p, str) or not p:
        raise QueryError("type_error", f"triples.bson document {index}: s and p must be non-empty strings")
    fact = f"triple({prolog_text.atom(s)}, {prolog_text.atom(p)}, {_value_text(doc, index)})"
    since, until = 0.0, math.inf
    scope = doc.get("scope")
    if scope is not None:
        t = scope.get("time", {}) if isinstance(scope, dict) else None
        if not isinstance(t, dict):
            raise QueryError("type_error", f"triples.bson document {index}: scope.time must be a document")
        since, until = t.get("since", 0.0), t.get("until", math.inf)
        if isinstance(since, bool) or isinstance(until, bool) or not isinstance(since, (int, float)) \
                or not isinstance(until, (int, float)) or since > until:
            raise QueryError("type_error", f"triples.bson document {index}: scope.time needs since <= until (numbers)")
    if since == 0 and until == math.inf:
        return fact
    return f"{fact} during [{prolog_text.number(since)}, {prolog_text.number(until)}]"


def _episode_of(docs: list[dict[str, Any]], meta: dict[str, Any] | None) -> tuple[str, str | None]:
    if meta is not None and isinstance(meta.get("iri"), str):
        return meta["iri"], meta.get("name")
    for doc in docs:
        if doc.get("p") == RDF_TYPE and doc.get("o") == SOMA + "Episode":
            label = next((d.get("o") for d in docs if d.get("s") == doc["s"] and d.get("p") == RDFS_LABEL), None)
            return doc["s"], label
    raise QueryError("existence_error", "the archive holds no soma:Episode")


def import_tar(kb: KnowledgeBase, content: bytes, actor: str, role: str = "local",
               chunk_bytes: int = 256 << 10) -> dict[str, Any]:
    """Tells the facts of a KnowRob export; returns `{"id", "iri", "facts", "tx", "audit"}`.

    Everything is checked before anything is told: every document, and the archive's audit
    bundle if it has one (`integrity_error` when its proofs or its export signature over the
    other members do not verify, against the key it carries; `audit` is then
    `{"verified": true, "entries": n}`, else None). The facts are told in transactions of at
    most `chunk_bytes` of query text; if one is refused, those already told are untold again
    (with a reason), so an import is applied whole or not at all as far as current beliefs go.
    """
    from tracekb.kb.trail import audit

    docs, meta, bundle = read_tar(content)
    checked = None
    if bundle is not None:
        try:
            problems = audit.verify_export(bundle, "knowrob", carried(content).digest)
        except QueryError as exc:
            problems = [exc.message]
        if problems:
            raise QueryError("integrity_error", "the export's audit bundle does not verify: " + problems[0])
        checked = {"verified": True, "entries": len(bundle["entries"])}
    iri, name = _episode_of(docs, meta)
    facts = [fact_text(doc, i) for i, doc in enumerate(docs)]
    limit = min(chunk_bytes, kb.max_query_bytes - 1024)
    chunks: list[list[str]] = [[]]
    size = 0
    for fact in facts:
        length = len(fact.encode()) + 2
        if size + length > limit and chunks[-1]:
            chunks.append([])
            size = 0
        chunks[-1].append(fact)
        size += length
    told: list[list[str]] = []
    tx = None
    reason = f"import of NEEM {episode_id(iri)}" + (f" ({name})" if name else "")
    for n, chunk in enumerate(chunks, 1):
        try:
            tx = kb.tell("kb_project([" + ", ".join(chunk) + "])", reason=f"{reason}, part {n}/{len(chunks)}",
                         actor=actor, role=role)["tx"]
        except QueryError:
            for done in reversed(told):
                kb.untell("kb_unproject([" + ", ".join(_unscoped(f) for f in done) + "])",
                          reason=f"{reason} refused: undoing part of it", actor=actor, role=role)
            raise
        told.append(chunk)
    return {"id": episode_id(iri), "iri": iri, "facts": len(facts), "tx": tx, "audit": checked}


def _unscoped(fact: str) -> str:
    head, sep, _ = fact.rpartition(" during [")
    return head if sep else fact
