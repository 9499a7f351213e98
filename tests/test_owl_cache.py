"""The compile cache: an ontology file is parsed and compiled once per content (tracekb.kb.owl.rdf)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tracekb.kb import KnowledgeBase
from tracekb.kb.owl import rdf

TURTLE = """@prefix ex: <http://example.org/cache#> .
@prefix owl: <http://www.w3.org/2002/07/owl#> .
@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .
ex:Canister rdfs:subClassOf ex:Container .
ex:c1 a ex:Canister .
"""


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    folder = tmp_path / "cache"
    monkeypatch.setenv(rdf.CACHE_ENV, str(folder))
    return folder


def refuse_to_compile(monkeypatch: pytest.MonkeyPatch) -> None:
    def compile_terms(data: bytes, path: Path) -> None:
        raise AssertionError(f"{path.name} compiled again")
    monkeypatch.setattr(rdf, "compile_terms", compile_terms)


def test_a_restart_does_not_recompile(tmp_path: Path, cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    file = tmp_path / "ex.ttl"
    file.write_text(TURTLE)
    with KnowledgeBase(ontologies=[file]) as kb:
        first = kb.ask("has_type(X, 'http://example.org/cache#Container')")
    [cached] = (cache / "ontologies").iterdir()
    assert cached.name.startswith(rdf.file_digest(file.read_bytes()))
    refuse_to_compile(monkeypatch)
    with KnowledgeBase(ontologies=[file]) as kb:            # a new in-memory store: from the cache
        assert kb.ask("has_type(X, 'http://example.org/cache#Container')") == first
        assert first["truth"] == "true"


def test_warnings_come_back_from_the_cache(tmp_path: Path, cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    file = tmp_path / "cycle.ttl"
    file.write_text(TURTLE + "ex:Container rdfs:subClassOf ex:Canister .\n")
    with KnowledgeBase() as kb:
        warnings = kb.load_ontology(file)["warnings"]
    refuse_to_compile(monkeypatch)
    with KnowledgeBase() as kb:
        assert kb.load_ontology(file)["warnings"] == warnings and any("cycle" in w for w in warnings)


def test_changed_content_or_a_damaged_entry_compiles_again(tmp_path: Path, cache: Path) -> None:
    file = tmp_path / "ex.ttl"
    file.write_text(TURTLE)
    rdf.load_terms(file.read_bytes(), file)
    file.write_text(TURTLE + "ex:c2 a ex:Canister .\n")
    terms, _, _ = rdf.load_terms(file.read_bytes(), file)
    assert "c2" in terms and len(list((cache / "ontologies").iterdir())) == 2
    entry = rdf.cache_file(file.read_bytes())
    assert entry is not None
    entry.write_text('{"terms": ')                          # a torn write
    assert rdf.load_terms(file.read_bytes(), file)[0] == terms
    assert json.loads(entry.read_text())["terms"] == terms  # rewritten


def test_the_cache_can_be_switched_off(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(rdf.CACHE_ENV, "")
    assert rdf.cache_dir() is None
    file = tmp_path / "ex.ttl"
    file.write_text(TURTLE)
    assert "Canister" in rdf.load_terms(file.read_bytes(), file)[0]


def test_an_unwritable_cache_only_slows_the_start(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("")
    monkeypatch.setenv(rdf.CACHE_ENV, str(blocker))
    file = tmp_path / "ex.ttl"
    file.write_text(TURTLE)
    with KnowledgeBase(ontologies=[file]) as kb:
        assert kb.ask("has_type('http://example.org/cache#c1', 'http://example.org/cache#Container')")["truth"] == "true"
