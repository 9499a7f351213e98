"""Turtle, JSON-LD and RDF/XML exports of an episode.

The documents hold the episode's facts (`tracekb.kb.neem.episodes.facts`), grouped by subject, with the
usual prefixes. RDF has no valid time, so a fact told for a bounded interval appears as a
plain triple; the KnowRob export keeps the scopes.

They are written here, one pass over the facts, rather than by building an rdflib graph
and serialising it: for a 10k-action episode (180k triples) rdflib's in-memory graph and
Turtle serialiser take about 15 s, this writer well under a second (`python -m
bench.export` prints both). rdflib reads every format back in the tests, which check that
the three give the same graph.

Interval begins and ends (`soma:hasIntervalBegin`/`End`), Unix seconds in the store, are
written as `xsd:dateTime` in UTC, as PROV and OWL-Time users expect. The fraction of a second
has every digit of the number's shortest decimal form, so the exact stored value can be read
back; a time outside years 1970-9999 stays `xsd:double`.

The audit bundle rides along without breaking the format: a comment block (base64 of its
JSON, see `tracekb.kb.neem.exports.bundle`) at the end of Turtle and RDF/XML, and an `audit` key, mapped
to null in the `@context` so that JSON-LD processors ignore it, in JSON-LD. Each writer takes
a `seal`, which signs the digest of what it wrote into the bundle to carry; a knowledge base
without a journal (in memory) has none: the block is absent, `audit` null.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterator
from datetime import datetime, timezone
from decimal import Decimal
from typing import Any
from xml.sax.saxutils import escape, quoteattr

from tracekb.kb.errors import QueryError

from ..episodes import HAS_BEGIN, HAS_END, EpisodeFacts
from . import bundle as embed
from .bundle import Seal

XSD = "http://www.w3.org/2001/XMLSchema#"
RDF = "http://www.w3.org/1999/02/22-rdf-syntax-ns#"
PREFIXES = {
    "rdf": RDF,
    "rdfs": "http://www.w3.org/2000/01/rdf-schema#",
    "owl": "http://www.w3.org/2002/07/owl#",
    "xsd": XSD,
    "dul": "http://www.ontologydesignpatterns.org/ont/dul/DUL.owl#",
    "soma": "http://www.ease-crc.org/ont/SOMA.owl#",
    "tracebot": "http://www.semanticweb.org/smile/ontologies/2022/2/TraceBot#",
}
_LOCAL = re.compile(r"[A-Za-z_][A-Za-z0-9_\-]*\Z")        # safe in Turtle, XML and JSON-LD
_IRI_ESCAPE = re.compile(r'[\x00-\x20<>"{}|^`\\]')
_XML_INVALID = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ufffe\uffff]")


def _split(iri: str) -> tuple[str, str]:
    cut = max(iri.rfind("#"), iri.rfind("/")) + 1
    return iri[:cut], iri[cut:]


class _Names:
    """Prefixed names for IRIs in the known namespaces."""

    def __init__(self) -> None:
        self.by_namespace = {ns: prefix for prefix, ns in PREFIXES.items()}

    def qname(self, iri: str) -> str | None:
        ns, local = _split(iri)
        prefix = self.by_namespace.get(ns)
        return f"{prefix}:{local}" if prefix is not None and _LOCAL.match(local) else None


def date_time(seconds: Any) -> Any:
    """Unix seconds as an `xsd:dateTime` literal in UTC (JSON value encoding), with every
    digit of the number's fraction; anything else, or a time outside 1970-9999, as it is."""
    if isinstance(seconds, bool) or not isinstance(seconds, (int, float)) or not 0 <= seconds < 253402300800:
        return seconds
    whole, _, fraction = format(Decimal(repr(seconds)), "f").partition(".")
    stamp = datetime.fromtimestamp(int(whole), timezone.utc).strftime("%Y-%m-%dT%H:%M:%S")
    fraction = fraction.rstrip("0")
    return {"@value": f"{stamp}{'.' + fraction if fraction else ''}Z", "@type": XSD + "dateTime"}


_TIMES = (HAS_BEGIN, HAS_END)


def _grouped(data: EpisodeFacts) -> Iterator[tuple[str, list[tuple[str, Any]]]]:
    """(subject, [(predicate, object)]) in the facts' order of subjects; interval times as dates."""
    groups: dict[str, list[tuple[str, Any]]] = {}
    for s, p, o, _, _ in data.facts:
        groups.setdefault(s, []).append((p, date_time(o) if p in _TIMES else o))
    return iter(groups.items())


def _lexical(value: Any) -> tuple[str, str]:
    """A literal's lexical form and datatype IRI (JSON value encoding in)."""
    if isinstance(value, dict):
        if "@value" in value:
            return str(value["@value"]), value["@type"]
        return str(value.get("term", json.dumps(value))), XSD + "string"
    if isinstance(value, bool):
        return ("true" if value else "false"), XSD + "boolean"
    if isinstance(value, int):
        return str(value), XSD + "integer"
    if isinstance(value, float):
        if math.isnan(value):
            return "NaN", XSD + "double"
        if math.isinf(value):
            return ("INF" if value > 0 else "-INF"), XSD + "double"
        return repr(value), XSD + "double"
    if isinstance(value, str):
        return value, XSD + "string"
    return json.dumps(value), XSD + "string"


# -- Turtle ---------------------------------------------------------------------------------


def _turtle_node(iri: str, names: _Names) -> str:
    if iri.startswith("_:"):
        return "_:" + re.sub(r"[^A-Za-z0-9_]", "_", iri[2:])
    return names.qname(iri) or "<" + _IRI_ESCAPE.sub(lambda m: f"\\u{ord(m.group()):04X}", iri) + ">"


def _turtle_object(value: Any, names: _Names) -> str:
    if isinstance(value, dict) and "@id" in value:
        return _turtle_node(value["@id"], names)
    lexical, datatype = _lexical(value)
    text = json.dumps(lexical, ensure_ascii=False)  # JSON's escapes are Turtle's ECHAR/UCHAR
    if datatype == XSD + "string":
        return text
    if datatype in (XSD + "boolean", XSD + "integer"):
        return lexical
    return f"{text}^^{_turtle_node(datatype, names)}"


def _sealed(format: str, body: bytes, seal: Seal | None) -> bytes:
    return body if seal is None else body + embed.comment(format, seal(embed.sha256(body)))


def turtle(data: EpisodeFacts, seal: Seal | None) -> bytes:
    names = _Names()
    out = [f"@prefix {prefix}: <{ns}> .\n" for prefix, ns in PREFIXES.items()]
    out.append("\n")
    for s, pos in _grouped(data):
        out.append(_turtle_node(s, names))
        out.append("\n    ")
        out.append(" ;\n    ".join(f"{_turtle_node(p, names)} {_turtle_object(o, names)}" for p, o in pos))
        out.append(" .\n")
    return _sealed("turtle", "".join(out).encode(), seal)


# -- RDF/XML --------------------------------------------------------------------------------


def _xml_text(text: str) -> str:
    # XML 1.0 cannot carry most control characters at all, not even escaped.
    return escape(_XML_INVALID.sub("\ufffd", text))


def rdf_xml(data: EpisodeFacts, seal: Seal | None) -> bytes:
    """RDF/XML; a literal's characters that XML 1.0 forbids become U+FFFD."""
    namespaces = dict(PREFIXES)
    by_namespace = {ns: prefix for prefix, ns in namespaces.items()}
    for p in {p for _, p, _, _, _ in data.facts}:
        ns, local = _split(p)
        if not _LOCAL.match(local):
            raise QueryError("representation_error", f"property {p} has no XML name; export it as turtle or jsonld")
        if ns not in by_namespace:
            prefix = f"ns{len(namespaces)}"
            namespaces[prefix] = ns
            by_namespace[ns] = prefix
    out = ['<?xml version="1.0" encoding="utf-8"?>\n<rdf:RDF']
    out += [f"\n    xmlns:{prefix}={quoteattr(ns)}" for prefix, ns in namespaces.items()]
    out.append(">\n")
    for s, pos in _grouped(data):
        about = f"rdf:nodeID={quoteattr(s[2:])}" if s.startswith("_:") else f"rdf:about={quoteattr(s)}"
        out.append(f"  <rdf:Description {about}>\n")
        for p, o in pos:
            ns, local = _split(p)
            tag = f"{by_namespace[ns]}:{local}"
            if isinstance(o, dict) and "@id" in o:
                target = o["@id"]
                ref = f"rdf:nodeID={quoteattr(target[2:])}" if target.startswith("_:") else f"rdf:resource={quoteattr(target)}"
                out.append(f"    <{tag} {ref}/>\n")
                continue
            lexical, datatype = _lexical(o)
            typed = "" if datatype == XSD + "string" else f" rdf:datatype={quoteattr(datatype)}"
            out.append(f"    <{tag}{typed}>{_xml_text(lexical)}</{tag}>\n")
        out.append("  </rdf:Description>\n")
    out.append("</rdf:RDF>\n")
    return _sealed("owl", "".join(out).encode(), seal)


# -- JSON-LD --------------------------------------------------------------------------------


def _jsonld_object(value: Any, names: _Names) -> Any:
    if isinstance(value, dict) and "@id" in value:
        return {"@id": names.qname(value["@id"]) or value["@id"]}
    lexical, datatype = _lexical(value)
    if datatype == XSD + "string":
        return {"@value": lexical}
    if datatype in (XSD + "boolean", XSD + "integer"):
        return value
    return {"@value": lexical, "@type": names.qname(datatype) or datatype}


def jsonld(data: EpisodeFacts, seal: Seal | None) -> bytes:
    names = _Names()
    graph = []
    for s, pos in _grouped(data):
        node: dict[str, Any] = {"@id": names.qname(s) or s}
        for p, o in pos:
            node.setdefault(names.qname(p) or p, []).append(_jsonld_object(o, names))
        graph.append(node)
    body = embed.canonical_json({"@context": {**PREFIXES, "audit": None}, "@graph": graph})
    return body[:-1] + b',"audit":null}' if seal is None else embed.jsonld_with(body, seal(embed.sha256(body)))
