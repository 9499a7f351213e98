"""The archive in the store: the facts of archived episodes, in one indexed bitemporal table.

Two tables beside `tx`, in `journal.sqlite` or in the PostgreSQL database, the same for both:

- `facts (archive, n, s, p, o, o_iri, kind, valid_since, valid_until, told, ended)`: every record
  an archive moved out of memory, current and ended: `archive` the number of the journal entry
  that archived it (its episode's row of `archives`: an integer, not the IRI again in every
  row), `n` its place in the order the store enumerated them (so they load back in that order). `o` is the object's IRI (`o_iri` true) or
  its Prolog term text (a literal; `-` for a closure), `kind` `pos`, `neg` or `closed`; valid
  time in Unix seconds (`valid_until` infinite when open), transaction time in microseconds
  (`ended` NULL while believed). Indexed by subject (a node belongs to one episode) and by
  archive and place.
- `archives (episode, seq, time, rows, digest, summary)`: one row per archived episode: the
  journal entry that archived it, its row count and digest (`digest`), and its entry in the
  list of episodes at that moment (JSON).

Both are derived from the journal: the archive entry (`op` `archive`, its query the JSON
`{"episode", "rows", "sha256", "summary"}`) is in the Merkle tree, so `verify` checks the
table against it (`problems`), and a replay of the journal can write them again.
"""

from __future__ import annotations

import hashlib
import json
import math
import sqlite3
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any

from .store import Store

#: op of the journal entry that archives an episode
OP = "archive"

SQLITE_SCHEMA = """
CREATE TABLE IF NOT EXISTS facts (
    archive     INTEGER NOT NULL,
    n           INTEGER NOT NULL,
    s           TEXT    NOT NULL,
    p           TEXT    NOT NULL,
    o           TEXT    NOT NULL,
    o_iri       INTEGER NOT NULL,
    kind        TEXT    NOT NULL,
    valid_since REAL    NOT NULL,
    valid_until REAL    NOT NULL,
    told        INTEGER NOT NULL,
    ended       INTEGER
);
CREATE INDEX IF NOT EXISTS facts_s ON facts (s);
CREATE INDEX IF NOT EXISTS facts_archive ON facts (archive, n);
CREATE TABLE IF NOT EXISTS archives (
    episode TEXT PRIMARY KEY,
    seq     INTEGER NOT NULL,
    time    REAL    NOT NULL,
    rows    INTEGER NOT NULL,
    digest  TEXT    NOT NULL,
    summary TEXT    NOT NULL
);
"""

POSTGRES_SCHEMA = (
    """CREATE TABLE IF NOT EXISTS facts (
        archive BIGINT NOT NULL, n BIGINT NOT NULL, s TEXT NOT NULL, p TEXT NOT NULL, o TEXT NOT NULL, o_iri BOOLEAN NOT NULL,
        kind TEXT NOT NULL, valid_since DOUBLE PRECISION NOT NULL, valid_until DOUBLE PRECISION NOT NULL,
        told BIGINT NOT NULL, ended BIGINT)""",
    "CREATE INDEX IF NOT EXISTS facts_s ON facts (s)",
    "CREATE INDEX IF NOT EXISTS facts_archive ON facts (archive, n)",
    """CREATE TABLE IF NOT EXISTS archives (
        episode TEXT PRIMARY KEY, seq BIGINT NOT NULL, time DOUBLE PRECISION NOT NULL, rows BIGINT NOT NULL,
        digest TEXT NOT NULL, summary TEXT NOT NULL)""",
)

_COLUMNS = "s, p, o, o_iri, kind, valid_since, valid_until, told, ended"


@dataclass(frozen=True)
class Archived:
    """An archived episode's row of `archives`."""

    episode: str
    seq: int
    time: float
    rows: int
    digest: str
    summary: dict[str, Any]


def row(values: Iterable[Any]) -> tuple[Any, ...]:
    """A fact row (`s, p, o, o_iri, kind, valid_since, valid_until, told, ended`) in its one form:
    times as floats (`"inf"` read as infinity), `o_iri` a bool."""
    s, p, o, o_iri, kind, since, until, told, ended = values
    return (s, p, o, bool(o_iri), kind, _seconds(since), _seconds(until), int(told),
            None if ended is None else int(ended))


def _seconds(value: Any) -> float:
    return math.inf if value == "inf" else float(value)


def digest(rows: Iterable[tuple[Any, ...]]) -> str:
    """SHA-256 (hex) of fact rows (`row` form) in their order: of their JSON texts, one a line."""
    texts = (json.dumps([*r[:5], _time_text(r[5]), _time_text(r[6]), r[7], r[8]],
                        separators=(",", ":"), ensure_ascii=False) for r in rows)
    return hashlib.sha256("\n".join(texts).encode("utf-8")).hexdigest()


def _time_text(value: float) -> str:
    return "inf" if math.isinf(value) else repr(value)


def detail(episode: str, rows: list[tuple[Any, ...]], summary: dict[str, Any]) -> str:
    """The query text of the archive entry: what `verify` checks the table against."""
    return json.dumps({"episode": episode, "rows": len(rows), "sha256": digest(rows), "summary": summary},
                      sort_keys=True, separators=(",", ":"), ensure_ascii=False)


def write(store: Store, episode: str, seq: int, time: float, rows: list[tuple[Any, ...]],
          summary: dict[str, Any]) -> None:
    """Replaces the episode's rows of both tables, in one transaction, durably.  Rows left by an
    archive whose entry failed to commit (of this episode, or of another at this `seq`) go too."""
    store.write([
        ("DELETE FROM facts WHERE archive IN (SELECT seq FROM archives WHERE episode = ?) OR archive = ?",
         [(episode, seq)]),
        ("DELETE FROM archives WHERE episode = ? OR seq = ?", [(episode, seq)]),
        ("INSERT INTO archives (episode, seq, time, rows, digest, summary) VALUES (?, ?, ?, ?, ?, ?)",
         [(episode, seq, time, len(rows), digest(rows), json.dumps(summary, sort_keys=True))]),
        (f"INSERT INTO facts (archive, n, {_COLUMNS}) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
         [(seq, n, *r) for n, r in enumerate(rows)]),
    ])


def copy(source: Store, target: Store) -> None:
    """Copies both tables into a store that has none of their rows (a migration, a backup),
    episode by episode; `verify` of the target checks them against its archive entries."""
    for info in archived(source).values():
        write(target, info.episode, info.seq, info.time, rows(source, info.episode), info.summary)


def rows(store: Store, episode: str) -> list[tuple[Any, ...]]:
    """The fact rows of an archived episode (`row` form)."""
    sql = f"SELECT {_COLUMNS} FROM facts WHERE archive = (SELECT seq FROM archives WHERE episode = ?) ORDER BY n"
    return [row(r) for batch in store.query(sql, (episode,)) for r in batch]


def archived(store: Store, episode: str | None = None) -> dict[str, Archived]:
    """Every archived episode by IRI, or only `episode`; {} for a journal from before archiving
    (no tables)."""
    where, params = ("WHERE episode = ?", (episode,)) if episode is not None else ("", ())
    try:
        return {r[0]: Archived(r[0], int(r[1]), float(r[2]), int(r[3]), r[4], json.loads(r[5]))
                for batch in store.query(f"SELECT episode, seq, time, rows, digest, summary FROM archives {where}",
                                         params)
                for r in batch}
    except (sqlite3.OperationalError, OSError):
        return {}


def archives_of(store: Store, subjects: list[str]) -> dict[str, int]:
    """The archive (its entry's seq) that has facts about each of `subjects` that one has, by the
    index on `s`: a node belongs to one episode."""
    rows = _by_subjects(store, "SELECT DISTINCT s, archive FROM facts WHERE s IN ({marks})", subjects)
    return {s: int(archive) for s, archive in rows}


def episodes_naming(store: Store, iris: list[str]) -> set[str]:
    """The archived episodes with a fact about one of `iris` (its subject: a node the episode
    owns, which is the episode's alone), by the index on `s`."""
    # The subject index first (a join may make the planner scan every archive's rows).
    sql = "SELECT episode FROM archives WHERE seq IN (SELECT archive FROM facts WHERE s IN ({marks}))"
    return {r[0] for r in _by_subjects(store, sql, iris)}


def _by_subjects(store: Store, sql: str, subjects: list[str]) -> Iterator[tuple[Any, ...]]:
    """The rows of `sql` for `subjects`, 500 a query, each query's `{marks}` its placeholders."""
    for start in range(0, len(subjects), 500):
        chunk = subjects[start:start + 500]
        for batch in store.query(sql.format(marks=", ".join("?" * len(chunk))), tuple(chunk)):
            yield from batch


def problems(store: Store, entries: list[tuple[int, str]]) -> list[str]:
    """What in the tables does not match the archive entries `(seq, query text)`: rows edited,
    added or removed since (their digest), an episode's row missing.  One text each."""
    out = []
    for seq, text in entries:
        try:
            claimed = json.loads(text)
            episode, count, expected = claimed["episode"], int(claimed["rows"]), claimed["sha256"]
        except (ValueError, KeyError, TypeError):
            out.append(f"archive entry {seq}: its detail is not an archive's")
            continue
        try:
            found = rows(store, episode)
        except (sqlite3.OperationalError, OSError) as exc:
            out.append(f"archive entry {seq}: the facts table cannot be read: {exc}")
            continue
        if len(found) != count or digest(found) != expected:
            out.append(f"archive entry {seq}: the facts table's {len(found)} rows of {episode} do not match "
                       f"the {count} rows it archived (digest {expected[:16]}…): edited, added or removed")
    return out
