"""Ontology and rule files told to the store: once per content, each as one journaled transaction."""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tracekb.kb.errors import QueryError
from tracekb.kb.owl import imports, rdf

from . import names, protocol

if TYPE_CHECKING:
    from .knowledge_base import KnowledgeBase

log = logging.getLogger("tracekb.kb")


class Sources:
    """Loads files into `kb` through its writer; `kb` is open and writable when a load starts
    (checked here, before the file is read)."""

    def __init__(self, kb: KnowledgeBase) -> None:
        self._kb = kb

    def load_ontology(self, path: str | os.PathLike[str], actor: str,
                      importing: frozenset[Path] = frozenset()) -> dict[str, Any]:
        """`KnowledgeBase.load_ontology`; `importing` are the files whose `owl:imports` led here."""
        source = self._new_source(path, "ontology")
        if source is None:
            return {"ok": True, "tx": None, "changes": 0, "warnings": []}
        file, data, digest = source
        terms, warnings, imported = rdf.load_terms(data, file)
        for iri in imported:
            local = imports.locate(iri, file)
            if local is None:
                warnings.append(f"owl:imports {iri}: no local file (catalog-v001.xml or same name); not loaded")
            elif local.resolve() not in importing and local.resolve() != file.resolve():
                warnings += self.load_ontology(local, actor, importing | {file.resolve()})["warnings"]
        tx, count = self._told(file, digest, "ontology", terms, warnings, actor)
        return {"ok": True, "tx": tx, "changes": count, "warnings": warnings}

    def load_rules(self, path: str | os.PathLike[str], actor: str) -> dict[str, Any]:
        """`KnowledgeBase.load_rules`; names resolve with `names.resolver` over the store now."""
        from tracekb.kb.owl import swrl_text

        source = self._new_source(path, "rule")
        if source is None:
            return {"ok": True, "tx": None, "rules": 0, "warnings": []}
        file, data, digest = source
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError:
            raise QueryError("syntax_error", f"{file.name}: not UTF-8 text") from None
        resolve = names.resolver(self._kb._reply(self._kb._bridge.request(protocol.local_names())))
        rules, warnings = swrl_text.parse_rules(text, resolve)
        tx, _ = self._told(file, digest, "rules", "[" + ",".join(rules) + "]", warnings, actor)
        return {"ok": True, "tx": tx, "rules": sum(r.startswith("rule(") for r in rules), "warnings": warnings}

    def _new_source(self, path: str | os.PathLike[str], kind: str) -> tuple[Path, bytes, str] | None:
        """The file, its bytes and digest; None when that content was told before."""
        self._kb._check_open()
        self._kb._check_writable()
        file = Path(path)
        try:
            data = file.read_bytes()
        except OSError as exc:
            raise QueryError("existence_error", f"cannot read {kind} file {file}: {exc.strerror}") from None
        digest = rdf.file_digest(data)
        if self._kb._reply(self._kb._bridge.request(protocol.ontology_loaded(digest)))["loaded"]:
            return None
        return file, data, digest

    def _told(self, file: Path, digest: str, kind: str, terms: str, warnings: list[str],
              actor: str) -> tuple[int, int]:
        """Loads a file's terms as one journaled transaction; its number and change count."""
        for warning in warnings:
            log.warning("%s: %s", file.name, warning)
        return self._kb._writer.load(file, digest, kind, terms, actor)
