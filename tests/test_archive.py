"""Closed episodes leave memory (issue 20, items 2 and 3): the same questions against an
all-in-memory store and one whose episodes are archived, on SQLite and on PostgreSQL; the
archive entry and `verify`; a restart and a replay that do not bring archived episodes back."""

from __future__ import annotations

import json
import re
import shutil
import sqlite3
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from tracekb.client import neem
from tracekb.client.values import IRI, atom
from tracekb.kb import KnowledgeBase
from tracekb.kb.engine import snapshots
from tracekb.kb.errors import QueryError
from tracekb.kb.neem import episodes, exports, report
from tracekb.kb.trail import audit

ROOT = Path(__file__).resolve().parents[1]
ONTOLOGY = ROOT / "ontology" / "tracebot-process.ttl"
RULES = ROOT / "rules" / "tracebot-process.swrl"


@dataclass
class Run:
    """An episode's IRIs and the tell texts that record it."""

    episode: IRI
    grasp: IRI
    verify: IRI
    tells: list[tuple[str, str | None]] = field(default_factory=list)  # (text, untell reason or None)


def run(name: str, begin: float, end: float | None) -> Run:
    """A run: its own world state with a fluent that changes, a grasp (a plan step) with a
    parameter, a verification of it with evidence, an input retracted (an ended belief), and its end."""
    e, s = neem.mint("Episode"), neem.mint("WorldState")
    grasp, task, force = neem.mint("Grasping"), neem.mint("Grasping"), neem.mint("Parameter")
    check, check_task = neem.mint("Verify"), neem.mint("Checking")
    r = Run(e, grasp, check)
    r.tells.append((neem.episode_start(e, name, begin, s, {"batch": "B-7", "operator": "ana"}), None))
    r.tells.append((neem.fluent_change(s, "Free_graspable", "tracebot:canister_1", True, begin + 0.5), None))
    r.tells.append((neem.action_start(grasp, task, "soma:Grasping", e, "grasp", ["tracebot:canister_1"],
                                      [(force, "force", 3.0)], begin + 1, types=["tracebot:PlanStep"],
                                      objects=["tracebot:canister_1"]), None))
    r.tells.append((f"kb_project(triple({atom(grasp)}, tracebot:hasNote, \"first try\"))", None))
    r.tells.append((f"triple({atom(grasp)}, tracebot:hasNote, \"first try\")", "the note was wrong"))
    r.tells.append((neem.verification(check, check_task, "tracebot:Checking", grasp, "canister_grasped", True, 0.97,
                                      ["sha256:" + "a" * 64], ["tracebot:canister_1"], [], begin + 1.5,
                                      begin + 1.9, verifies=grasp), None))
    r.tells.append((neem.action_end(grasp, [], begin + 2), None))
    r.tells.append((neem.fluent_change(s, "Free_graspable", "tracebot:canister_1", False, begin + 3,
                                       previous=True, new=False), None))
    if end is not None:
        r.tells.append((neem.episode_end(e, end), None))
    return r


WORLD = ("kb_project([has_type(tracebot:canister_1, tracebot:'Canister'), "
         "triple(tracebot:canister_1, rdfs:label, \"canister 1\"), "
         "has_type(tracebot:pump_1, tracebot:'Pump'), triple(tracebot:pump_1, tracebot:hasSerial, \"P-11\")])")


#: The runs take place in 2033, so the archive timer (which archives by the clock) finds none
#: due while a test runs; the tests archive with an explicit `now` after them.
T0 = 2_000_000_000.0
LATER = T0 + 10**6


def history() -> list[Run]:
    return [run("sterility-test-1", T0 + 1000, T0 + 1010), run("sterility-test-2", T0 + 2000, T0 + 2010),
            run("sterility-test-3 (open)", T0 + 3000, None)]


def build(kb: KnowledgeBase, runs: list[Run]) -> dict[str, float]:
    """Tells the history; the transaction times of the moments the questions ask about."""
    kb.tell(WORLD)
    moments = {}
    for i, r in enumerate(runs):
        for n, (text, reason) in enumerate(r.tells):
            tx = (kb.untell(text, reason=reason) if reason else kb.tell(text))["tx"]
            if n == 3:  # the note is told, not yet untold
                moments[f"note {i}"] = kb.entry(tx)["time"]
        moments[f"after {i}"] = kb.entry(kb.tx)["time"]
    return moments


def unsealed(content: bytes, fmt: str) -> str:
    """An export without its audit bundle (the journals differ: one has the archive entries)."""
    text = content.decode()
    if fmt == "jsonld":
        doc = json.loads(text)
        doc["audit"] = None
        return json.dumps(doc, sort_keys=True)
    return re.sub(r"\n#[^\n]*", "", text)


def page(html: str) -> str:
    """The report without what comes from the journal rather than the facts: when it was made,
    its integrity section and transaction times (each store has its own journal)."""
    html = re.sub(r"<tr><td>Generated</td>.*?</tr>", "", html, flags=re.S)
    html = re.sub(r'<h2 id="integrity">.*', "", html, flags=re.S)
    return re.sub(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d(\.\d+)?Z?", "T", html)


def answers(kb: KnowledgeBase, runs: list[Run], moments: dict[str, float]) -> dict[str, object]:
    """The list of questions, each answer by name."""
    out: dict[str, object] = {"list now": episodes.list_episodes(kb),
                              "list as of note 1": episodes.list_episodes(kb, moments["note 1"])}
    for i, r in enumerate(runs):
        e = atom(r.episode)
        out[f"tree {i}"] = episodes.tree(episodes.facts(kb, r.episode))
        out[f"tree {i} as of note"] = episodes.tree(episodes.facts(kb, r.episode, moments[f"note {i}"]))
        out[f"facts {i}"] = episodes.facts(kb, r.episode).facts
        for fmt in ("turtle", "jsonld"):
            out[f"{fmt} {i}"] = unsealed(exports.export(kb, r.episode.local_name, fmt).content, fmt)
        out[f"turtle {i} as of note"] = unsealed(
            exports.export(kb, r.episode.local_name, "turtle", moments[f"note {i}"]).content, "turtle")
        out[f"report {i}"] = page(report.render(kb, r.episode.local_name))
        for when in ("note", "after"):
            as_of = moments[f"{when} {i}"]
            for q in (f"has_subevent({e}, A), executes_task(A, T), instance_of(T, soma:'Grasping')",
                      f"triple({atom(r.grasp)}, tracebot:hasNote, N)",
                      f"triple({atom(r.grasp)}, dul:hasParticipant, P), has_type(P, C)",
                      f"is_successful({atom(r.grasp)})",
                      f"triple({e}, tracebot:hasWorldState, S), has_fluent(S, F), "
                      f"triple(F, tracebot:has_truth_value, V)"):
                out[f"as of {when} {i}: {q}"] = kb.ask(q, limit=1000, as_of=as_of)
    for q in ("has_type(tracebot:canister_1, C)", "triple(tracebot:pump_1, tracebot:hasSerial, S)",
              f"has_subevent({atom(runs[2].episode)}, A), event_interval(A, B, U)"):
        out[f"now: {q}"] = kb.ask(q, limit=1000)
    return out


@pytest.fixture(params=["sqlite", "postgresql"])
def store(request: pytest.FixtureRequest) -> str | None:
    return None if request.param == "sqlite" else request.getfixturevalue("pg_url")


def test_the_same_questions_get_the_same_answers_with_the_episodes_archived(tmp_path: Path, store: str | None
                                                                             ) -> None:
    # One history (the same IRIs, the same transaction times), two stores: a copy of the data
    # directory (on PostgreSQL, migrated there) is the one whose episodes are archived.
    runs = history()
    with KnowledgeBase(tmp_path / "memory", [ONTOLOGY], [RULES]) as kb:
        moments = build(kb, runs)
    shutil.copytree(tmp_path / "memory", tmp_path / "archived")
    if store is not None:
        assert audit.migrate(tmp_path / "archived", store).ok
    with KnowledgeBase(tmp_path / "memory", [ONTOLOGY], [RULES]) as kb:
        expected = answers(kb, runs, moments)
        everything = kb.ask("triple(A, rdf:type, tracebot:'Verify')", limit=1000)
        everything_then = kb.ask("triple(A, rdf:type, tracebot:'Verify')", limit=1000, as_of=moments["after 2"])
    with KnowledgeBase(tmp_path / "archived", [ONTOLOGY], [RULES], store=store, archive_after=0) as kb:
        before = kb.statistics()
        assert kb.archive(LATER) == 2  # the two ended runs; the open one stays
        after = kb.statistics()
        assert after["archived_episodes"] == 2 and after["facts"] < before["facts"]
        got = answers(kb, runs, moments)
        # Questions about now see the working set: the verifications of the archived runs are gone
        # from it, that of the open run is there.
        now = kb.ask("triple(A, rdf:type, tracebot:'Verify')", limit=1000)
        # As of a time too, when the question names no node of an archived run (a class is
        # shared knowledge): the archived runs are read by naming them, or as NEEMs.
        then = kb.ask("triple(A, rdf:type, tracebot:'Verify')", limit=1000, as_of=moments["after 2"])
        assert kb.integrity()["ok"]
    assert got.keys() == expected.keys()
    for name in expected:
        assert got[name] == expected[name], name
    assert len(everything["solutions"]) == len(everything_then["solutions"]) == 3
    assert now["solutions"] == then["solutions"] == [{"A": {"@id": str(runs[2].verify)}}]


def later(r: Run, begin: float) -> list[str]:
    """Tells about an archived run after its archive: a failed step added to its episode (with its
    interval named, not minted by the tell: both stores must get the same IRIs), a note on its
    grasp (a subject with archived facts and facts told later)."""
    step, interval = atom(neem.mint("Grasping")), atom(neem.mint("TimeInterval"))
    return [f"kb_project([has_type({step}, soma:'Grasping'), triple({atom(r.episode)}, dul:hasConstituent, {step}), "
            f"triple({step}, rdfs:label, \"grasp again\"), triple({step}, dul:hasTimeInterval, {interval}), "
            f"has_type({interval}, dul:'TimeInterval'), triple({interval}, soma:hasIntervalBegin, {begin!r}), "
            f"triple({interval}, soma:hasIntervalEnd, {begin + 1!r})])",
            f"kb_project(triple({step}, soma:hasExecutionState, soma:'ExecutionState_Failed'))",
            f"kb_project(triple({atom(r.grasp)}, tracebot:hasNote, \"reviewed later\"))"]


def later_answers(kb: KnowledgeBase, r: Run, between: float, after: float) -> dict[str, object]:
    """The questions about an archived run that later tells changed, as of both moments and now."""
    e, g = atom(r.episode), atom(r.grasp)
    out: dict[str, object] = {"list now": episodes.list_episodes(kb),
                              "list between": episodes.list_episodes(kb, between),
                              "list after": episodes.list_episodes(kb, after),
                              "tree": episodes.tree(episodes.facts(kb, r.episode)),
                              "facts": episodes.facts(kb, r.episode).facts,
                              "tree between": episodes.tree(episodes.facts(kb, r.episode, between)),
                              "turtle": unsealed(exports.export(kb, r.episode.local_name, "turtle").content, "turtle"),
                              "jsonld": unsealed(exports.export(kb, r.episode.local_name, "jsonld").content, "jsonld"),
                              "report": page(report.render(kb, r.episode.local_name))}
    for name, as_of in (("between", between), ("after", after)):
        for q in (f"triple({e}, P, O)", f"triple({g}, P, O)", f"triple({g}, tracebot:hasNote, N)",
                  f"has_subevent({e}, A)",
                  f"triple(A, rdf:type, soma:'Grasping'), has_subevent({e}, A)",
                  f"has_subevent({e}, A), triple(A, soma:hasExecutionState, S)"):
            out[f"{name}: {q}"] = kb.ask(q, limit=1000, as_of=as_of)
        out[f"{name}: explained"] = kb.ask(f"is_successful({g})", limit=10, as_of=as_of, explain=True)
    return out


def test_facts_told_about_an_archived_episode_later_answer_as_with_everything_in_memory(tmp_path: Path,
                                                                                       store: str | None) -> None:
    # The same history in both stores, then one archives its ended runs, then both are told the
    # same about the first run: an archived subject gets facts told later (loaded back, its
    # archived records must be enumerated before them, as the in-memory store does), and the
    # list of episodes must count the action added to it.
    runs = history()
    with KnowledgeBase(tmp_path / "memory", [ONTOLOGY], [RULES]) as kb:
        build(kb, runs)
    shutil.copytree(tmp_path / "memory", tmp_path / "archived")
    if store is not None:
        assert audit.migrate(tmp_path / "archived", store).ok
    told_later, results = later(runs[0], T0 + 5000), {}
    for name, options in (("memory", {}), ("archived", {"store": store, "archive_after": 0})):
        with KnowledgeBase(tmp_path / name, [ONTOLOGY], [RULES], **options) as kb:
            if name == "archived":
                assert kb.archive(LATER) == 2
            between = kb.entry(kb.tx)["time"]
            for text in told_later:
                kb.tell(text)
            results[name] = later_answers(kb, runs[0], between, kb.entry(kb.tx)["time"])
        if name == "archived":  # and after a restart, from the snapshot
            with KnowledgeBase(tmp_path / name, [ONTOLOGY], [RULES], **options) as kb:
                assert episodes.list_episodes(kb) == results[name]["list now"]
    expected, got = results["memory"], results["archived"]
    first, second = expected["list now"][:2]
    assert (first["actions"], first["failed"]) == (second["actions"] + 1, 1)  # the step told later
    assert got.keys() == expected.keys()
    differ = [name for name in expected if got[name] != expected[name]]
    assert not differ, "; ".join(differ)


def test_an_archived_episode_is_not_in_the_snapshot_nor_replayed_at_start(tmp_path: Path) -> None:
    runs = history()
    data = tmp_path / "data"
    with KnowledgeBase(data, archive_after=0) as kb:
        build(kb, runs)
        resident = kb.statistics()["facts"]
        tree = episodes.tree(episodes.facts(kb, runs[0].episode))
        assert kb.archive(LATER) == 2
        working = kb.statistics()["facts"]
        shutil.copytree(data, tmp_path / "crashed")  # the directory as a crash would leave it
    with KnowledgeBase(tmp_path / "crashed") as kb:
        # The archive wrote a snapshot of the working set: a start after a crash replays nothing.
        assert kb._writer.changes_since_snapshot == 0 and kb.statistics()["facts"] == working
    with KnowledgeBase(data, archive_after=0) as kb:  # from the snapshot
        assert kb.statistics()["facts"] == working < resident
        assert kb.statistics()["archived_episodes"] == 2
        assert episodes.tree(episodes.facts(kb, runs[0].episode)) == tree
    with KnowledgeBase(data, read_only=True) as kb:  # an auditor's session reads the table too
        assert episodes.tree(episodes.facts(kb, runs[0].episode)) == tree
    (data / snapshots.SNAPSHOT_NAME).unlink()
    with KnowledgeBase(data, archive_after=0) as kb:  # the whole journal replayed
        assert kb.statistics()["facts"] == working
        assert episodes.tree(episodes.facts(kb, runs[0].episode)) == tree


@pytest.mark.parametrize("snapshot", [True, False])
def test_a_replay_writes_the_facts_table_again_from_the_journal(tmp_path: Path, snapshot: bool) -> None:
    runs = history()
    data = tmp_path / "data"
    with KnowledgeBase(data, archive_after=0) as kb:
        build(kb, runs)
        tree = episodes.tree(episodes.facts(kb, runs[1].episode))
        kb.archive(LATER)
    if not snapshot:
        (data / snapshots.SNAPSHOT_NAME).unlink()
    with sqlite3.connect(data / "journal.sqlite") as db:
        db.execute("DELETE FROM facts")
        db.execute("DELETE FROM archives")
    assert not audit.verify_store(data).ok  # the table no longer matches the archive entries
    with KnowledgeBase(data, archive_after=0) as kb:
        assert episodes.tree(episodes.facts(kb, runs[1].episode)) == tree
    assert audit.verify_store(data).ok


def test_verify_fails_when_a_row_of_the_facts_table_is_edited(tmp_path: Path) -> None:
    runs = history()
    data = tmp_path / "data"
    with KnowledgeBase(data, archive_after=0) as kb:
        build(kb, runs)
        kb.archive(LATER)
    assert audit.verify_store(data).ok
    with sqlite3.connect(data / "journal.sqlite") as db:
        db.execute("UPDATE facts SET o = '\"second try\"' WHERE o = '\"first try\"' "
                   "AND rowid = (SELECT min(rowid) FROM facts WHERE o = '\"first try\"')")
    report = audit.verify_store(data)
    assert not report.ok
    assert any("facts table" in p and "do not match" in p for p in report.problems), report.problems
    done = subprocess.run([sys.executable, "-m", "tracekb.service.cli", "verify", "--data", str(data)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode != 0 and "facts table" in done.stdout + done.stderr


def test_verify_fails_when_a_postgresql_facts_row_is_edited(tmp_path: Path, pg_url: str) -> None:
    import psycopg

    data = tmp_path / "data"
    with KnowledgeBase(data, store=pg_url, archive_after=0) as kb:
        build(kb, history())
        assert kb.archive(LATER) == 2
    assert audit.verify_store(data, store=pg_url).ok
    with psycopg.connect(pg_url, autocommit=True) as conn:
        conn.execute("DELETE FROM facts WHERE ctid = (SELECT min(ctid) FROM facts)")
    assert not audit.verify_store(data, store=pg_url).ok


def test_archiving_waits_for_the_window_and_never_takes_an_open_episode(tmp_path: Path) -> None:
    runs = history()
    with KnowledgeBase(tmp_path / "data", archive_after=3600) as kb:
        build(kb, runs)
        assert kb.archive(now=T0 + 1010 + 3599) == 0  # the first run ended 3599 s before
        assert kb.archive(now=T0 + 1010 + 3600) == 1
        assert kb.archive(now=LATER) == 1  # the second; the third is open
        assert set(kb.archived()) == {str(runs[0].episode), str(runs[1].episode)}
    with KnowledgeBase(tmp_path / "never") as kb:  # archive_after None: never
        build(kb, runs)
        assert kb.archive(now=LATER) == 0


def test_bad_archive_settings_are_refused_with_one_clear_error(tmp_path: Path) -> None:
    with pytest.raises(QueryError, match="needs a data directory"):
        KnowledgeBase(archive_after=0)
    for bad in (-1, "7d", True):
        with pytest.raises(QueryError, match="archive_after must be"):
            KnowledgeBase(tmp_path / "data", archive_after=bad)
    done = subprocess.run([sys.executable, "-m", "tracekb.service.cli", "serve", "--data", str(tmp_path / "d"),
                           "--archive-after", "7w"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "not a duration: '7w'" in done.stderr and "Traceback" not in done.stderr


def test_an_object_the_bridge_would_turn_into_a_value_loads_back(tmp_path: Path) -> None:
    # The atoms true, false and null become Python values on the bridge: archived as term text,
    # not as IRIs, or the rows read back would not match their digest.
    runs = history()
    with KnowledgeBase(tmp_path / "data", archive_after=0) as kb:
        build(kb, runs)
        g = atom(runs[0].grasp)
        kb.tell(f"kb_project([triple({g}, tracebot:reviewed, true), triple({g}, tracebot:flagged, false), "
                f"triple({g}, tracebot:remark, null)])")
        moment = kb.entry(kb.tx)["time"]
        expected = kb.ask(f"triple({g}, P, O)", limit=1000, as_of=moment)
        assert kb.archive(LATER) == 2
        assert kb.ask(f"triple({g}, P, O)", limit=1000, as_of=moment) == expected


def test_the_timer_archives_an_episode_once_its_window_has_passed(tmp_path: Path) -> None:
    ended = run("ended a moment ago", time.time() - 20, time.time() - 10)
    with KnowledgeBase(tmp_path / "data", archive_after=0) as kb:
        for text, reason in ended.tells:
            (kb.untell(text, reason=reason) if reason else kb.tell(text))
        deadline = time.monotonic() + 60  # the timer's round is a second; a loaded machine is slower
        while str(ended.episode) not in kb.archived() and time.monotonic() < deadline:
            time.sleep(0.2)
        assert str(ended.episode) in kb.archived()
        assert [e["iri"] for e in episodes.list_episodes(kb)] == [str(ended.episode)]


def test_the_service_serves_an_archived_neem_its_export_and_report(tmp_path: Path) -> None:
    import httpx
    import neem_data
    from server import Server

    from tracekb.kb.trail.sqlite_store import connect_read_only

    srv = Server("--data", str(tmp_path / "data"), "--archive-after", "0", admin="archive-admin").start()
    try:
        rec = neem_data.record(srv.url, "archive-admin", tmp_path / "outbox.sqlite")
        deadline = time.monotonic() + 60
        archived: list[tuple[str]] = []
        while not archived and time.monotonic() < deadline:
            time.sleep(0.2)
            with connect_read_only(tmp_path / "data" / "journal.sqlite") as db:
                archived = db.execute("SELECT episode FROM archives").fetchall()
        assert archived == [(rec.episode,)]

        def get(path: str) -> httpx.Response:
            return httpx.get(srv.url + path, headers={"Authorization": "Bearer archive-admin"}, timeout=60)

        listed = {n["id"]: n for n in get("/neems").json()["neems"]}
        assert (listed[rec.id]["actions"], listed[rec.id]["failed"]) == (4, 1)
        tree = get(f"/neems/{rec.id}").json()
        assert [c["iri"] for c in tree["children"]] == [rec.grasp, rec.pour, rec.seal]
        assert tree["children"][0]["children"][0]["verification"]["verdict"] == "passed"
        turtle = get(f"/neems/{rec.id}/export?format=turtle")
        assert turtle.status_code == 200 and rec.grasp.split("#")[1] in turtle.text
        page = get(f"/neems/{rec.id}/report")
        assert page.status_code == 200 and 'id="integrity-status">VERIFIED' in page.text
    finally:
        srv.stop()


def test_an_untell_naming_an_archived_node_is_refused_not_silently_void(tmp_path: Path) -> None:
    runs = history()
    with KnowledgeBase(tmp_path / "data", archive_after=0) as kb:
        build(kb, runs)
        kb.archive(LATER)
        tx = kb.tx
        with pytest.raises(QueryError, match="archived episode") as refused:
            kb.untell(f"triple({atom(runs[0].grasp)}, rdfs:label, _)", reason="relabel")
        assert refused.value.type == "permission_error" and kb.tx == tx
        kb.untell(f"triple({atom(runs[2].grasp)}, rdfs:label, _)", reason="relabel")  # in memory: ended
        assert kb.tx > tx


def test_a_journal_migrated_to_postgresql_after_archiving_gets_its_facts_table_again(tmp_path: Path,
                                                                                    pg_url: str) -> None:
    runs = history()
    data = tmp_path / "data"
    with KnowledgeBase(data, archive_after=0) as kb:
        build(kb, runs)
        kb.archive(LATER)
        tree = episodes.tree(episodes.facts(kb, runs[0].episode))
        listed = episodes.list_episodes(kb)
    assert audit.migrate(data, pg_url).ok  # the journal's rows only
    with KnowledgeBase(data, store=pg_url, archive_after=0) as kb:
        assert episodes.tree(episodes.facts(kb, runs[0].episode)) == tree
        assert episodes.list_episodes(kb) == listed
    assert audit.verify_store(data, store=pg_url).ok


def test_an_as_of_answer_does_not_depend_on_the_asks_batched_with_it(tmp_path: Path) -> None:
    from tracekb.kb.engine.knowledge_base import Ask

    runs = history()
    with KnowledgeBase(tmp_path / "data", archive_after=0) as kb:
        moments = build(kb, runs)
        kb.archive(LATER)
        when = moments["after 2"]
        verifications = Ask("triple(A, rdf:type, tracebot:'Verify')", limit=1000, as_of=when)
        alone = kb.ask_each([verifications])
        naming = Ask(f"triple({atom(runs[0].verify)}, rdf:type, C)", limit=1000, as_of=when)
        together = kb.ask_each([verifications, naming])
        assert together[0] == alone[0]  # the second ask loads run 0; the first does not see it
        assert together[1] == kb.ask(naming.query, limit=1000, as_of=when)
        assert together[1]["solutions"]


def test_an_archive_that_cannot_commit_changes_nothing_and_is_done_later(tmp_path: Path, own_postgres) -> None:
    postgres_server, pg_url = own_postgres, own_postgres.new_database()
    runs = history()
    data = tmp_path / "data"
    with KnowledgeBase(data, store=pg_url, archive_after=0) as kb:
        build(kb, runs)
        before = kb.statistics()
        tree = episodes.tree(episodes.facts(kb, runs[0].episode))
        postgres_server.stop()
        try:
            with pytest.raises(QueryError) as failed:
                kb.archive(LATER)
            assert failed.value.type == "system_error"
            assert kb.statistics() == before  # nothing left memory
            assert episodes.tree(episodes.facts(kb, runs[0].episode)) == tree
        finally:
            postgres_server.start()
        deadline = time.monotonic() + 60
        while True:
            try:
                assert kb.archive(LATER) == 2
                break
            except QueryError:
                assert time.monotonic() < deadline
                time.sleep(0.2)
        assert episodes.tree(episodes.facts(kb, runs[0].episode)) == tree
    assert audit.verify_store(data, store=pg_url).ok


def test_rows_of_an_archive_whose_entry_failed_are_replaced_not_mixed_in(tmp_path: Path) -> None:
    from tracekb.kb.trail import archive_table
    from tracekb.kb.trail.sqlite_store import SqliteStore

    store = SqliteStore(tmp_path / "journal.sqlite")
    try:
        def rows(tag: str) -> list[tuple]:
            return [archive_table.row((f"urn:{tag}:{i}", "urn:p", "urn:o", True, "pos", 0.0, "inf", i, None))
                    for i in range(3)]

        archive_table.write(store, "urn:x", 7, 1.0, rows("x"), {})  # its entry 7 then failed to commit
        archive_table.write(store, "urn:e", 7, 2.0, rows("e"), {})  # entry 7 archived e instead
        archive_table.write(store, "urn:x", 9, 3.0, rows("x2"), {})  # and entry 9 archived x
        assert archive_table.rows(store, "urn:e") == rows("e")
        assert archive_table.rows(store, "urn:x") == rows("x2")
        assert {e: a.seq for e, a in archive_table.archived(store).items()} == {"urn:e": 7, "urn:x": 9}
    finally:
        store.close()


def test_the_list_computes_a_changed_archived_entry_again_only_once_it_changes_again(tmp_path: Path) -> None:
    # The archived entry is a row of `archives` until a fact is told about the episode; then it
    # is computed with the episode loaded, and kept (not loaded again) until its nodes in memory
    # change, a step added to it since included.
    runs = history()
    with KnowledgeBase(tmp_path / "data", archive_after=0, archive_cache=1) as kb:
        build(kb, runs)
        assert kb.archive(LATER) == 2
        first = str(runs[0].episode)

        def entry() -> dict:
            return next(e for e in episodes.list_episodes(kb) if e["iri"] == first)

        archived = entry()
        assert not kb._archive._loaded  # rows of `archives`, nothing loaded
        step, failed, note = later(runs[0], T0 + 5000)
        kb.tell(step)
        added = entry()
        assert added["actions"] == archived["actions"] + 1 and first in kb._archive._loaded
        episodes.facts(kb, runs[1].episode)  # evicts the first: a cache of one
        assert entry() == added and first not in kb._archive._loaded  # kept, not computed again
        kb.tell(failed)  # about the step, a node in memory, not archived
        assert entry()["failed"] == added["failed"] + 1
        kb.tell(note)
        assert entry()["failed"] == added["failed"] + 1
