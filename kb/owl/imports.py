"""Finding the local file of an `owl:imports` IRI; never the network.

An import resolves through the `catalog-v001.xml` beside the importing file
(as Protégé writes it), or else to a file in the same folder named like the
IRI's last path segment (`http://www.ease-crc.org/ont/DUL.owl` -> `DUL.owl`).
"""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree
from pathlib import Path

CATALOG = "catalog-v001.xml"


def catalog(folder: Path) -> dict[str, Path]:
    """IRI -> file of the folder's catalog; empty when there is none or it is broken."""
    file = folder / CATALOG
    try:
        root = ElementTree.parse(file).getroot()
    except (OSError, ElementTree.ParseError):
        return {}
    entries: dict[str, Path] = {}
    for element in root.iter():
        if element.tag.endswith("}uri") or element.tag == "uri":
            name, uri = element.get("name"), element.get("uri")
            if name and uri:
                entries[name.rstrip("#/")] = (folder / uri).resolve()
    return entries


def locate(iri: str, importer: Path) -> Path | None:
    """The local file for iri imported by importer, or None."""
    folder = importer.resolve().parent
    found = catalog(folder).get(iri.rstrip("#/"))
    if found is not None and found.is_file():
        return found
    name = iri.rstrip("#/").rsplit("/", 1)[-1]
    candidate = folder / name
    return candidate if name and candidate.is_file() else None
