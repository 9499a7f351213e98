"""Shared fixtures: a real engine, in memory or on a temporary data directory."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from tracekb.kb import KnowledgeBase


@pytest.fixture
def kb() -> Iterator[KnowledgeBase]:
    base = KnowledgeBase()
    try:
        yield base
    finally:
        base.close()


@pytest.fixture
def data_dir(tmp_path: Path) -> Path:
    return tmp_path / "data"


@pytest.fixture(scope="session")
def postgres_server():
    """One real PostgreSQL server for the session (tests/postgres.py), started on first use."""
    from postgres import PostgresServer

    server = PostgresServer().start()
    try:
        yield server
    finally:
        server.remove()


@pytest.fixture
def pg_url(postgres_server) -> str:
    """The URL (with its password) of a new, empty database on the session's server."""
    return postgres_server.new_database()
