"""Carrying an audit bundle inside an export, and finding it again.

| format            | where the bundle is                                               |
|-------------------|-------------------------------------------------------------------|
| `turtle`          | a `#` comment block at the end                                    |
| `owl` (RDF/XML)   | an XML comment after the root element, same block                 |
| `jsonld`          | the top-level key `audit` (mapped to null in `@context`)          |
| `prov-json`       | the entity `tracekb:audit_bundle`, its `prov:value` the JSON text |
| `knowrob`         | the file `<id>/audit.json` in the tar                             |

The comment block is the bundle's JSON in base64 (so no `--` can end an XML comment early)
between the lines `TRACEKB AUDIT BUNDLE BEGIN` and `TRACEKB AUDIT BUNDLE END`, each line
after the comment's own prefix.
"""

from __future__ import annotations

import base64
import json
import os
import tarfile
from pathlib import Path
from typing import Any

from ..errors import QueryError

BEGIN = "TRACEKB AUDIT BUNDLE BEGIN"
END = "TRACEKB AUDIT BUNDLE END"
AUDIT_FILE = "audit.json"
PROV_ENTITY = "tracekb:audit_bundle"


def comment_block(audit: dict[str, Any], prefix: str) -> str:
    """The bundle as comment lines, each starting with `prefix`."""
    encoded = base64.b64encode(json.dumps(audit, separators=(",", ":")).encode()).decode()
    lines = [BEGIN, *(encoded[i:i + 76] for i in range(0, len(encoded), 76)), END]
    return "".join(f"{prefix}{line}\n" for line in lines)


def from_comment(text: str) -> dict[str, Any] | None:
    """The bundle of a comment block in `text`, or None when there is none."""
    start = text.rfind(BEGIN)
    if start < 0:
        return None
    stop = text.find(END, start)
    if stop < 0:
        raise QueryError("syntax_error", "the audit bundle's comment block has no end line")
    payload = []
    for line in text[start + len(BEGIN):stop].splitlines():
        payload.append(line.strip().lstrip("#").strip())
    try:
        return json.loads(base64.b64decode("".join(payload), validate=True))
    except (ValueError, UnicodeDecodeError) as exc:
        raise QueryError("syntax_error", f"the audit bundle's comment block is damaged: {exc}") from None


def from_tar(path: Path) -> dict[str, Any]:
    """The `audit.json` of a KnowRob export tar."""
    try:
        with tarfile.open(path) as tar:
            for member in tar.getmembers():
                if member.isfile() and Path(member.name).name == AUDIT_FILE:
                    f = tar.extractfile(member)
                    assert f is not None
                    return json.loads(f.read())
    except (tarfile.TarError, ValueError, OSError) as exc:
        raise QueryError("syntax_error", f"{path}: not a readable KnowRob export: {exc}") from None
    raise QueryError("existence_error", f"{path}: the export has no {AUDIT_FILE}")


def audit_bundle_from_file(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The audit bundle carried by an export file of any format (see the table above).

    Raises `QueryError` (`existence_error` for a missing file or bundle, `syntax_error` for a
    damaged one)."""
    file = Path(path)
    if not file.is_file():
        raise QueryError("existence_error", f"no export file {file}")
    if tarfile.is_tarfile(file):
        return from_tar(file)
    data = file.read_bytes()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise QueryError("syntax_error", f"{file}: not an export (neither a tar nor UTF-8 text)") from None
    if text.lstrip().startswith("{"):
        try:
            doc = json.loads(text)
        except ValueError as exc:
            raise QueryError("syntax_error", f"{file}: damaged JSON: {exc}") from None
        if isinstance(doc, dict) and isinstance(doc.get("audit"), dict):
            return doc["audit"]
        carrier = doc.get("entity", {}).get(PROV_ENTITY) if isinstance(doc, dict) else None
        if isinstance(carrier, dict) and isinstance(carrier.get("prov:value"), str):
            try:
                return json.loads(carrier["prov:value"])
            except ValueError as exc:
                raise QueryError("syntax_error", f"{file}: damaged audit bundle: {exc}") from None
        raise QueryError("existence_error", f"{file}: the export carries no audit bundle")
    found = from_comment(text)
    if found is None:
        raise QueryError("existence_error", f"{file}: the export carries no audit bundle")
    return found
