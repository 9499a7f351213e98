"""Exports of an episode (NEEM) and the import of a KnowRob export.

`export(kb, id, format)` gives the episode in one of `FORMATS`, each carrying the audit
bundle of the episode's journal entries with the export signature over its content
(`tracekb.kb.neem.exports.bundle` says where and over what), and the manifestation of its review
signatures (`tracekb.kb.neem.signatures`: as facts in Turtle, JSON-LD and RDF/XML, as activities
in PROV-JSON; the KnowRob tar, which is for re-import, carries the bundle only); `verify_file` checks both; `import_knowrob`
tells a KnowRob export's facts; `audit_bundle_from_file` finds the bundle in any export.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tracekb.kb.errors import QueryError
from tracekb.kb.trail import audit as trail

from .. import episodes, signatures
from . import knowrob, prov, rdf
from .bundle import Carried, Seal, carried

if TYPE_CHECKING:
    from tracekb.kb.engine.knowledge_base import KnowledgeBase

#: format name -> (media type, file extension)
FORMATS: dict[str, tuple[str, str]] = {
    "turtle": ("text/turtle", "ttl"),
    "jsonld": ("application/ld+json", "jsonld"),
    "owl": ("application/rdf+xml", "owl"),
    "prov-json": ("application/json", "prov.json"),
    "knowrob": ("application/x-tar", "tar"),
}


@dataclass(frozen=True)
class Export:
    """An export's bytes, media type and suggested file name."""

    content: bytes
    media_type: str
    filename: str


def _actors(audit: dict[str, Any] | None) -> list[str]:
    """The authenticated names that journaled the bundle's entries."""
    names = set()
    for item in (audit or {}).get("entries", []):
        actor = json.loads(item["entry"]).get("actor")
        if actor:
            names.add(actor)
    return sorted(names)


def export(kb: KnowledgeBase, id: str, format: str, as_of: float | str | None = None) -> Export:
    """The episode `id` in `format` (now, or as the knowledge base knew it `as_of`).

    Raises `QueryError`: `domain_error` for an unknown format, `existence_error` for an
    unknown episode."""
    if format not in FORMATS:
        raise QueryError("domain_error", f"unknown export format {format!r}; one of {', '.join(FORMATS)}")
    iri = episodes.resolve(kb, id, as_of)
    data = episodes.facts(kb, iri, as_of)
    audit = episodes.audit_bundle(kb, data)
    signed = signatures.manifestations(kb, iri, as_of)  # Part 11 §11.50: shown with the record
    if format in ("turtle", "jsonld", "owl") and signed:
        data = dataclasses.replace(data, facts=[*data.facts, *signatures.rdf_facts(signed, iri)])
    seal: Seal | None = None if audit is None else functools.partial(trail.sign_export, audit, kb.signer(), format)
    if format == "turtle":
        content = rdf.turtle(data, seal)
    elif format == "jsonld":
        content = rdf.jsonld(data, seal)
    elif format == "owl":
        content = rdf.rdf_xml(data, seal)
    elif format == "prov-json":
        content = prov.prov_json(data, seal, _actors(audit), signed)
    else:
        content = knowrob.export(data, seal, episodes.summary(data))
    media_type, extension = FORMATS[format]
    return Export(content, media_type, f"{data.id}.{extension}")


def read_file(path: str | os.PathLike[str]) -> Carried:
    """What an export file carries (`tracekb.kb.neem.exports.bundle.carried`); `QueryError` when it cannot be read."""
    file = Path(path)
    try:
        content = file.read_bytes()
    except OSError as exc:
        raise QueryError("existence_error", f"cannot read the export {file}: {exc.strerror}") from None
    return carried(content)


def audit_bundle_from_file(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The audit bundle carried by an export file of any format."""
    return read_file(path).bundle


def verify_file(path: str | os.PathLike[str], public_key: bytes | None = None) -> tuple[Carried, list[str]]:
    """What an export carries and its problems (`tracekb.kb.trail.audit.verify_export`): its inclusion proofs
    and that its content is what its export signature signs, by `public_key` when given (a
    trusted key), else by the key the bundle carries (internal consistency only)."""
    found = read_file(path)
    return found, trail.verify_export(found.bundle, found.format, found.digest, public_key)


def import_knowrob(kb: KnowledgeBase, content: bytes, actor: str, role: str = "local") -> dict[str, Any]:
    """Tells the facts of a KnowRob export tar (see `knowrob.import_tar`)."""
    return knowrob.import_tar(kb, content, actor, role)


__all__ = ["Export", "FORMATS", "audit_bundle_from_file", "export", "import_knowrob", "read_file", "verify_file"]
