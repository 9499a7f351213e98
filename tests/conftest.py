"""Shared fixtures: a real engine, in memory or on a temporary data directory."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from tracekb.kb import KnowledgeBase


@pytest.fixture(scope="session", autouse=True)
def user_data_home(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """$XDG_DATA_HOME in a folder of this test process: a client's default outbox is named after
    the server's URL, and a free port comes round again, in a later run or in another worker
    (pytest-xdist), whose server would then receive the tells an earlier test left queued."""
    folder = tmp_path_factory.mktemp("xdg-data")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("XDG_DATA_HOME", str(folder))
        yield folder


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


@pytest.fixture
def own_postgres():
    """A PostgreSQL server of the test's own, for a test that stops and starts it again: stopping
    the session's would make it write out every database the session made so far (its shutdown
    checkpoint, tens of seconds), and would restart the server under other tests' feet."""
    from postgres import PostgresServer

    server = PostgresServer().start()
    try:
        yield server
    finally:
        server.remove()
