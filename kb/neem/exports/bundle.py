"""Carrying an audit bundle inside an export, the export's canonical content, and finding both again.

| format            | where the bundle is                                               | canonical content          |
|-------------------|-------------------------------------------------------------------|----------------------------|
| `turtle`          | a `#` comment block at the end                                    | the bytes without the block |
| `owl` (RDF/XML)   | an XML comment at the end, same block                             | the bytes without the comment |
| `jsonld`          | the top-level key `audit` (mapped to null in `@context`)          | canonical JSON without `audit` |
| `prov-json`       | the entity `tracekb:audit_bundle`, its `prov:value` the JSON text | canonical JSON without that entity (and without `entity` if it was the only one) |
| `knowrob`         | the file `<id>/audit.json` in the tar                             | the sorted JSON list of `[name, sha256 hex]` of every other member |

The comment block is the bundle's JSON in base64 (so no `--` can end an XML comment early)
between the lines `TRACEKB AUDIT BUNDLE BEGIN` and `TRACEKB AUDIT BUNDLE END`, each line
after the comment's own prefix; an export carries exactly one. Canonical JSON is
`json.dumps(doc, sort_keys=True, separators=(",", ":"), ensure_ascii=False)` in UTF-8, read
with duplicate keys refused. The writers emit their content in canonical form, so the
SHA-256 of what they wrote is the content digest the export signature covers
(`tracekb.kb.trail.audit.sign_export`); `carried` recomputes it from a file, so any change outside the
bundle, byte for byte in the text formats, changes it.
"""

from __future__ import annotations

import base64
import hashlib
import io
import json
import re
import tarfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import PurePosixPath
from typing import Any

from tracekb.kb.errors import QueryError

BEGIN = "TRACEKB AUDIT BUNDLE BEGIN"
END = "TRACEKB AUDIT BUNDLE END"
AUDIT_FILE = "audit.json"
PROV_ENTITY = "tracekb:audit_bundle"

#: Given the content digest (hex SHA-256), the signed bundle to carry.
Seal = Callable[[str], dict[str, Any]]

#: text format -> (what opens the carrier, each line's prefix, what closes it)
_COMMENTS = {"turtle": ("\n", "# ", ""), "owl": ("<!--\n", "", "-->\n")}


def _carrier_pattern(lead: str, prefix: str, tail: str) -> re.Pattern[bytes]:
    p = re.escape(prefix.encode())
    return re.compile(re.escape(f"{lead}{prefix}{BEGIN}\n".encode()) + b"(?:" + p + rb"[A-Za-z0-9+/=]{1,76}\n)*"
                      + re.escape(f"{prefix}{END}\n{tail}".encode()))


_CARRIERS = {fmt: _carrier_pattern(*parts) for fmt, parts in _COMMENTS.items()}


def sha256(content: bytes) -> str:
    return hashlib.sha256(content).hexdigest()


def canonical_json(doc: Any) -> bytes:
    return json.dumps(doc, sort_keys=True, separators=(",", ":"), ensure_ascii=False).encode()


def comment(format: str, audit: dict[str, Any]) -> bytes:
    """The carrier of `audit` that ends a Turtle or RDF/XML export."""
    lead, prefix, tail = _COMMENTS[format]
    encoded = base64.b64encode(json.dumps(audit, separators=(",", ":")).encode()).decode()
    lines = [BEGIN, *(encoded[i:i + 76] for i in range(0, len(encoded), 76)), END]
    return (lead + "".join(f"{prefix}{line}\n" for line in lines) + tail).encode()


def jsonld_with(canonical: bytes, audit: dict[str, Any]) -> bytes:
    """A canonical JSON-LD document (its keys sort before `audit`) with `audit` added, still canonical."""
    return canonical[:-1] + b',"audit":' + canonical_json(audit) + b"}"


def prov_with(doc: dict[str, Any], audit: dict[str, Any]) -> bytes:
    """A PROV-JSON document, as canonical JSON, with the bundle's entity added (to `doc` too)."""
    doc.setdefault("entity", {})[PROV_ENTITY] = {
        "prov:type": {"$": "tracekb:AuditBundle", "type": "prov:QUALIFIED_NAME"},
        "prov:value": json.dumps(audit)}
    return canonical_json(doc)


def manifest_digest(members: dict[str, bytes | str]) -> str:
    """The content digest of a tar's members but `audit.json` (name -> bytes, or their hex SHA-256)."""
    rows = sorted([name, value if isinstance(value, str) else sha256(value)] for name, value in members.items()
                  if PurePosixPath(name).name != AUDIT_FILE)
    return sha256(canonical_json(rows))


@dataclass(frozen=True)
class Carried:
    """What an export file carries: its format, its content digest, its audit bundle."""

    format: str
    digest: str
    bundle: dict[str, Any]


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    doc = dict(pairs)
    if len(doc) != len(pairs):
        raise ValueError("a key appears twice in one object")
    return doc


def _bundle_json(text: str | bytes, what: str) -> dict[str, Any]:
    try:
        found = json.loads(text)
    except (ValueError, UnicodeDecodeError) as exc:
        raise QueryError("syntax_error", f"damaged audit bundle {what}: {exc}") from None
    if not isinstance(found, dict):
        raise QueryError("syntax_error", f"the audit bundle {what} is not a JSON object")
    return found


def _from_tar(content: bytes) -> Carried:
    members: dict[str, str] = {}
    bundle = None
    try:
        with tarfile.open(fileobj=io.BytesIO(content)) as tar:
            for member in tar.getmembers():
                if not member.isfile():
                    raise QueryError("syntax_error", f"the export's member {member.name} is not a regular file")
                if member.name in members:
                    raise QueryError("syntax_error", f"the export has {member.name} twice")
                f = tar.extractfile(member)
                assert f is not None
                data = f.read()
                members[member.name] = sha256(data)
                if PurePosixPath(member.name).name == AUDIT_FILE:
                    if bundle is not None:
                        raise QueryError("syntax_error", f"the export has more than one {AUDIT_FILE}")
                    bundle = _bundle_json(data, f"in {member.name}")
    except (tarfile.TarError, EOFError, OSError) as exc:
        raise QueryError("syntax_error", f"not a readable KnowRob export: {exc}") from None
    if bundle is None:
        raise QueryError("existence_error", f"the export has no {AUDIT_FILE}")
    return Carried("knowrob", manifest_digest(members), bundle)


def _from_json(content: bytes) -> Carried:
    try:
        doc = json.loads(content, object_pairs_hook=_no_duplicates)
    except (ValueError, UnicodeDecodeError) as exc:
        raise QueryError("syntax_error", f"damaged JSON: {exc}") from None
    if isinstance(doc, dict) and isinstance(doc.get("audit"), dict):
        bundle = doc.pop("audit")
        return Carried("jsonld", sha256(canonical_json(doc)), bundle)
    entities = doc.get("entity") if isinstance(doc, dict) else None
    carrier = entities.get(PROV_ENTITY) if isinstance(entities, dict) else None
    if isinstance(carrier, dict) and isinstance(carrier.get("prov:value"), str):
        del entities[PROV_ENTITY]
        if not entities:
            del doc["entity"]
        return Carried("prov-json", sha256(canonical_json(doc)), _bundle_json(carrier["prov:value"], "entity"))
    raise QueryError("existence_error", "the export carries no audit bundle")


def _from_text(content: bytes) -> Carried:
    # Neither writer lets a fact's text contain an opener (Turtle escapes line breaks, RDF/XML
    # escapes `<`), and no Turtle contains the RDF/XML one: the opener found names the format.
    for fmt in ("owl", "turtle"):
        lead, prefix, _ = _COMMENTS[fmt]
        opener = f"{lead}{prefix}{BEGIN}\n".encode()
        start = content.find(opener)
        if start >= 0:
            break
    else:
        raise QueryError("existence_error", "the export carries no audit bundle")
    if content.find(opener, start + 1) >= 0:
        raise QueryError("syntax_error", "the export carries more than one audit bundle")
    match = _CARRIERS[fmt].match(content, start)
    if match is None:
        raise QueryError("syntax_error", "the audit bundle's comment block is damaged")
    lines = match.group().decode().split("\n")
    first, last = lines.index(f"{prefix}{BEGIN}"), lines.index(f"{prefix}{END}")
    payload = "".join(line[len(prefix):] for line in lines[first + 1:last])
    try:
        text = base64.b64decode(payload, validate=True)
    except ValueError as exc:
        raise QueryError("syntax_error", f"the audit bundle's comment block is damaged: {exc}") from None
    return Carried(fmt, sha256(content[:start] + content[match.end():]), _bundle_json(text, "comment"))


def carried(content: bytes) -> Carried:
    """The format, content digest and audit bundle of an export of any format (table above).

    Raises `QueryError`: `existence_error` when there is no bundle, `syntax_error` for a
    damaged one or an export that cannot be read."""
    if content[:1] != b"{" and content[257:262] == b"ustar":
        return _from_tar(content)
    if content.lstrip()[:1] == b"{":
        return _from_json(content)
    return _from_text(content)
