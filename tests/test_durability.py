"""Durability of the journaled engine: crashes, restarts, snapshots and concurrent writers.

A TELL is acknowledged only once its journal commit is durable, so:

- a writer killed with SIGKILL loses no acknowledged tell, and at most the one
  tell in flight at the moment of the kill may additionally survive;
- reopening a data directory reproduces the store exactly (current answers,
  `as_of` answers, explanations with their transaction times, and the IRIs
  `new_iri` minted), whether it starts from the snapshot, from the journal
  alone, or from a snapshot that is damaged;
- concurrent writers (group commit) each get a distinct transaction number and
  every acknowledged tell survives a restart.

Writers that must die uncleanly run as child interpreters on the same data
directory; everything is checked by reopening the directory in this process.
"""

from __future__ import annotations

import json
import os
import random
import re
import signal
import subprocess
import sys
import textwrap
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from tracekb.kb import KnowledgeBase, QueryError

SNAPSHOT = "snapshot.kbs"
FRESH_VARIABLE = re.compile(r"\b_G?\d+\b")

# Tells triple(s<i>, p, o) one at a time, starting at i = the recovered tx, and
# prints "<i> <tx>" right after each tell is acknowledged.
WRITER = textwrap.dedent(
    """
    import sys
    from tracekb.kb import KnowledgeBase

    kb = KnowledgeBase(data_dir=sys.argv[1])
    i = kb.statistics()["tx"]
    print("open", i, flush=True)
    while True:
        tx = kb.tell(f"triple(s{i}, p, o)")["tx"]
        print(i, tx, flush=True)
        i += 1
    """
)


# -- helpers ------------------------------------------------------------------------


def open_kb(data_dir: Path) -> KnowledgeBase:
    return KnowledgeBase(data_dir=data_dir)


def with_kb(data_dir: Path, action: Callable[[KnowledgeBase], object]) -> object:
    """Opens the data directory, runs `action`, always closes."""
    base = open_kb(data_dir)
    try:
        return action(base)
    finally:
        base.close()


def kill_writer_after(data_dir: Path, acks: int) -> tuple[int, list[tuple[int, int]]]:
    """Runs WRITER until `acks` tells are acknowledged, then SIGKILLs it.

    Returns the index the writer started at and every (i, tx) it acknowledged,
    including acks that were already in the pipe when the kill landed.
    """
    proc = subprocess.Popen(
        [sys.executable, "-c", WRITER, str(data_dir)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None and proc.stderr is not None
    watchdog = threading.Timer(60.0, proc.kill)
    watchdog.start()
    try:
        header = proc.stdout.readline().split()
        assert header[:1] == ["open"], f"writer failed to start: {proc.stderr.read()[-2000:]}"
        acked = []
        while len(acked) < acks:
            line = proc.stdout.readline()
            assert line.endswith("\n"), f"writer died early (rc={proc.poll()}): {proc.stderr.read()[-2000:]}"
            acked.append(parse_ack(line))
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        assert proc.returncode == -signal.SIGKILL
        # Lines printed before the kill landed were acknowledged too; a
        # line cut short by the kill is not an acknowledgement.
        acked += [parse_ack(line) for line in proc.stdout.read().split("\n")[:-1]]
    finally:
        watchdog.cancel()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return int(header[1]), acked


def parse_ack(line: str) -> tuple[int, int]:
    i, tx = line.split()
    return int(i), int(tx)


def assert_recovered(base: KnowledgeBase, last_ack: int) -> None:
    """Every acknowledged s<i> is present; at most s<last_ack+1> beyond them."""
    for i in range(last_ack + 1):
        assert base.ask(f"triple(s{i}, p, o)")["truth"] == "true", f"acknowledged tell s{i} lost"
    tx = base.statistics()["tx"]
    assert tx in (last_ack + 1, last_ack + 2), f"tx {tx} after last acknowledged tx {last_ack + 1}"
    in_flight = base.ask(f"triple(s{last_ack + 1}, p, o)")["truth"]
    assert in_flight == ("true" if tx == last_ack + 2 else "unknown")
    assert base.ask(f"triple(s{last_ack + 2}, p, o)")["truth"] == "unknown"
    assert base.statistics()["current_facts"] == tx


# -- SIGKILL with tells in flight ------------------------------------------------------------------


def test_sigkill_loses_no_acknowledged_tell(data_dir):
    start, acked = kill_writer_after(data_dir, acks=300)
    assert start == 0
    last_ack = acked[-1][0]
    assert [i for i, _ in acked] == list(range(last_ack + 1))
    # tx numbering starts at 1 for the first tell, so tx = i + 1.
    assert all(tx == i + 1 for i, tx in acked)
    with_kb(data_dir, lambda base: assert_recovered(base, last_ack))


def test_writer_recovers_after_sigkill_and_survives_a_second_one(data_dir):
    _, first = kill_writer_after(data_dir, acks=100)
    start, second = kill_writer_after(data_dir, acks=100)
    # The second writer continues right after what the first one committed.
    assert start in (first[-1][0] + 1, first[-1][0] + 2)
    assert [i for i, _ in second] == list(range(start, second[-1][0] + 1))
    assert all(tx == i + 1 for i, tx in second)
    last_ack = second[-1][0]
    with_kb(data_dir, lambda base: assert_recovered(base, last_ack))


# -- restart replays exactly ----------------------------------------------------------------------

CURRENT_QUERIES = [
    "triple(alpha_subject, p, X)",
    "triple(alpha_subject, q, d)",
    "triple(x, r, y)",
    "triple(e, p, f) during [120, 150]",
    "triple(e, p, f) during [50, 150]",
    "triple(canister_1, P, O)",
    "is_action(X)",
    "has_type(X, tracebot:'Grasping')",
    "triple(S, rdf:type, O)",
    "triple(S, P, O)",
]


def build_history(base: KnowledgeBase) -> tuple[list[float], dict[str, str]]:
    """Tells and untells a small history; returns checkpoint times and minted IRIs."""
    times = [time.time()]
    minted = base.tell("kb_project([new_iri(A, tracebot:'Grasping'), is_action(A)])")["bindings"]
    minted.update(base.tell("kb_project(new_iri(B))")["bindings"])
    base.tell('triple(canister_1, tracebot:hasColor, "white")', reason="seen")
    base.tell("[triple(alpha_subject, p, b), triple(alpha_subject, p, c)]")
    times.append(time.time())
    base.untell("triple(alpha_subject, p, b)", reason="mis-read")
    base.tell("\\+ triple(alpha_subject, q, d)")
    base.tell("kb_project(closed(triple(x, r, _)))")
    base.tell("triple(e, p, f) during [100, 200]")
    times.append(time.time())
    base.untell(f"triple('{minted['A']['@id']}', rdf:type, dul:'Action')")
    base.tell('triple(canister_1, tracebot:hasColor, "red")')
    base.untell('triple(canister_1, tracebot:hasColor, "white")')
    times.append(time.time())
    return times, {name: value["@id"] for name, value in minted.items()}


def without_variable_names(value: object) -> object:
    """Explanation texts name fresh Prolog variables (`_12345`); those differ per run."""
    if isinstance(value, str):
        return FRESH_VARIABLE.sub("_", value)
    if isinstance(value, list):
        return [without_variable_names(item) for item in value]
    if isinstance(value, dict):
        return {key: without_variable_names(item) for key, item in value.items()}
    return value


def answers(base: KnowledgeBase, times: list[float], minted: dict[str, str]) -> dict:
    """Every checked query, now and as of each checkpoint, with explanations."""
    queries = CURRENT_QUERIES + [f"triple('{iri}', P, O)" for iri in minted.values()]
    result: dict = {"stats": base.statistics()}
    for query in queries:
        result[(query, None)] = without_variable_names(base.ask(query, explain=True))
        for t in times:
            result[(query, t)] = without_variable_names(base.ask(query, as_of=t, explain=True))
    return result


def break_snapshot(path: Path, how: str) -> None:
    data = path.read_bytes()
    if how == "deleted":
        path.unlink()
    elif how == "garbage":
        path.write_bytes(random.Random(7).randbytes(max(len(data), 4096)))
    elif how == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif how == "empty":
        path.write_bytes(b"")
    elif how == "bit-flipped":
        # Same length, still well-formed: only a checksum can tell.
        assert b"alpha_subject" in data
        path.write_bytes(data.replace(b"alpha_subject", b"alpha_subjecx"))
    else:
        assert how == "kept"


@pytest.mark.parametrize("how", ["kept", "deleted", "garbage", "truncated", "empty", "bit-flipped"])
def test_reopen_gives_the_same_answers(data_dir, how):
    base = open_kb(data_dir)
    try:
        times, minted = build_history(base)
        expected = answers(base, times, minted)
    finally:
        base.close()
    snapshot = data_dir / SNAPSHOT
    assert snapshot.is_file(), "close() should write a snapshot"
    break_snapshot(snapshot, how)

    reopened = open_kb(data_dir)
    try:
        assert answers(reopened, times, minted) == expected
        grasping = reopened.ask("has_type(X, tracebot:'Grasping')")["solutions"]
        assert grasping == [{"X": {"@id": minted["A"]}}], "new_iri must not be re-run on replay"
    finally:
        reopened.close()


def test_answers_checked_by_the_restart_test_are_not_trivial(data_dir):
    """Guards the test above: the history really has past and present differences."""
    base = open_kb(data_dir)
    try:
        times, minted = build_history(base)
        assert base.ask("triple(alpha_subject, p, b)")["truth"] == "unknown"
        assert base.ask("triple(alpha_subject, p, b)", as_of=times[1])["truth"] == "true"
        assert base.ask("triple(alpha_subject, p, b)", as_of=times[0])["truth"] == "unknown"
        assert base.ask("triple(alpha_subject, q, d)")["truth"] == "false"
        assert base.ask("triple(x, r, y)")["truth"] == "false"
        assert base.ask("is_action(X)")["solutions"] == []
        assert base.ask("is_action(X)", as_of=times[2])["solutions"] == [{"X": {"@id": minted["A"]}}]
        assert minted["A"] != minted["B"]
    finally:
        base.close()


def test_reopen_replays_the_journal_tail_after_the_snapshot(data_dir):
    with_kb(data_dir, lambda base: base.tell("triple(old, p, o)"))
    snapshot = data_dir / SNAPSHOT
    snapshot_bytes = snapshot.read_bytes()

    # A second process tells and untells, then dies without closing (no new snapshot).
    child = textwrap.dedent(
        """
        import os, sys, time
        from tracekb.kb import KnowledgeBase
        kb = KnowledgeBase(data_dir=sys.argv[1])
        kb.tell("triple(new, p, o)")
        print(repr(time.time()), flush=True)
        kb.untell("triple(old, p, o)")
        os._exit(0)
        """
    )
    proc = subprocess.run([sys.executable, "-c", child, str(data_dir)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr[-2000:]
    between = float(proc.stdout.split()[0])
    assert snapshot.read_bytes() == snapshot_bytes, "the tail must come from the journal only"

    def check(base: KnowledgeBase) -> None:
        assert base.statistics()["tx"] == 3
        assert base.ask("triple(new, p, o)")["truth"] == "true"
        assert base.ask("triple(old, p, o)")["truth"] == "unknown"
        assert base.ask("triple(old, p, o)", as_of=between)["truth"] == "true"
        assert base.ask("triple(new, p, o)", as_of=between)["truth"] == "true"
        assert base.tell("triple(newest, p, o)")["tx"] == 4

    with_kb(data_dir, check)
    assert with_kb(data_dir, lambda base: base.ask("triple(newest, p, o)")["truth"]) == "true"


def test_transaction_times_keep_increasing_across_restarts(data_dir):
    with_kb(data_dir, lambda base: base.tell("triple(a, p, o)"))
    t_first = time.time()
    base = open_kb(data_dir)
    try:
        assert base.tell("triple(b, p, o)")["tx"] == 2
        assert base.ask("triple(b, p, o)", as_of=t_first)["truth"] == "unknown"
        assert base.ask("triple(a, p, o)", as_of=t_first)["truth"] == "true"
    finally:
        base.close()


# -- concurrent writers (group commit) ---------------------------------------------------------------

THREADS = 8
PER_THREAD = 50

# Runs THREADS writer threads on one base; thread t tells, for k in
# range(PER_THREAD), triple(bad<t>_<k>, p, _) when bad_every and k % bad_every
# == bad_every - 1, else triple(w<t>_<k>, p, o), and checks that each
# acknowledged tell is visible at once.  Prints the tx (or QueryError type)
# of every tell, per thread, as JSON.  A child process, because a crash of the
# engine under threads must fail this test rather than abort pytest.
CONCURRENT_WRITERS = textwrap.dedent(
    """
    import json, sys, threading
    from tracekb.kb import KnowledgeBase, QueryError

    data_dir, threads, per_thread, bad_every = sys.argv[1], *map(int, sys.argv[2:5])
    kb = KnowledgeBase(data_dir=data_dir)
    results = [[] for _ in range(threads)]
    problems = []
    barrier = threading.Barrier(threads)

    def work(t):
        try:
            barrier.wait()
            for k in range(per_thread):
                bad = bad_every and k % bad_every == bad_every - 1
                query = f"triple(bad{t}_{k}, p, _)" if bad else f"triple(w{t}_{k}, p, o)"
                try:
                    results[t].append(kb.tell(query)["tx"])
                except QueryError as error:
                    results[t].append(error.type)
                    continue
                if kb.ask(query)["truth"] != "true":
                    problems.append(f"acknowledged {query} not visible")
        except BaseException as exc:
            problems.append(repr(exc))

    workers = [threading.Thread(target=work, args=(t,)) for t in range(threads)]
    for worker in workers:
        worker.start()
    for worker in workers:
        worker.join()
    stats = kb.statistics()
    kb.close()
    print("REPORT " + json.dumps({"results": results, "problems": problems, "stats": stats}), flush=True)
    """
)


def tell_concurrently(data_dir: Path, bad_every: int = 0) -> dict:
    """Runs CONCURRENT_WRITERS on data_dir and returns its report."""
    proc = subprocess.run(
        [sys.executable, "-c", CONCURRENT_WRITERS, str(data_dir), str(THREADS), str(PER_THREAD), str(bad_every)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, (
        f"writer process died with exit code {proc.returncode} "
        f"(negative = signal {-proc.returncode})\nstderr head:\n{proc.stderr[:1500]}"
    )
    lines = [line for line in proc.stdout.splitlines() if line.startswith("REPORT ")]
    assert lines, proc.stderr[-2000:]
    report = json.loads(lines[-1][len("REPORT "):])
    assert report["problems"] == []
    return report


def assert_writers_recovered(data_dir: Path, expected_tx: int) -> None:
    def check(base: KnowledgeBase) -> None:
        assert base.statistics()["tx"] == expected_tx
        assert base.statistics()["current_facts"] == expected_tx
        assert base.ask("triple(S, p, o), sub_atom(S, 0, _, _, bad)")["truth"] != "true"
        for t in range(THREADS):
            found = base.ask(f"triple(S, p, o), sub_atom(S, 0, _, _, w{t}_)", limit=1000)["solutions"]
            assert len(found) == expected_tx // THREADS

    with_kb(data_dir, check)
    (data_dir / SNAPSHOT).unlink(missing_ok=True)  # and from the journal alone
    with_kb(data_dir, check)


def test_concurrent_tells_get_distinct_tx_and_all_survive_reopen(data_dir):
    report = tell_concurrently(data_dir)
    total = THREADS * PER_THREAD
    txs = [tx for per_thread in report["results"] for tx in per_thread]
    assert sorted(txs) == list(range(1, total + 1))
    for per_thread in report["results"]:
        assert per_thread == sorted(per_thread), "a thread's own tells must commit in order"
    assert report["stats"]["tx"] == total
    assert_writers_recovered(data_dir, total)


def test_failing_tells_in_a_group_commit_do_not_disturb_the_others(data_dir):
    report = tell_concurrently(data_dir, bad_every=5)
    outcomes = [r for per_thread in report["results"] for r in per_thread]
    good = [r for r in outcomes if isinstance(r, int)]
    bad = [r for r in outcomes if not isinstance(r, int)]
    assert bad == ["instantiation_error"] * (THREADS * PER_THREAD // 5)
    assert sorted(good) == list(range(1, len(good) + 1)), "refused tells must not use tx numbers"
    assert_writers_recovered(data_dir, len(good))


def test_a_tell_whose_journal_commit_fails_is_reverted(data_dir):
    """The journal refuses the write (its database is closed under it): nothing stays."""
    kb = KnowledgeBase(data_dir=data_dir)
    try:
        kb.tell("triple(kept, p, o)")
        kb._journal.close()
        with pytest.raises(QueryError) as err:
            kb.tell("triple(lost, p, o)")
        assert err.value.type == "system_error"
        assert kb.ask("triple(lost, p, o)")["truth"] == "unknown"
        assert kb.ask("triple(kept, p, o)")["truth"] == "true"
        assert kb.statistics()["tx"] == 1
    finally:
        kb._journal = None
        kb.close()


def test_read_only_open_answers_and_writes_nothing(data_dir):
    with KnowledgeBase(data_dir=data_dir) as kb:
        kb.tell("triple(audited, p, o)")
        kb.untell("triple(audited, p, o)")
        kb.tell("triple(kept, p, o)")
    (data_dir / "snapshot.kbs").unlink()
    before = sorted((p.name, p.stat().st_mtime_ns, p.stat().st_size) for p in [data_dir, *data_dir.iterdir()])
    with KnowledgeBase(data_dir=data_dir, read_only=True) as kb:
        assert kb.ask("triple(kept, p, o)")["truth"] == "true"
        assert kb.ask("triple(audited, p, o)")["truth"] == "unknown"
        for write in (lambda: kb.tell("triple(x, p, o)"), lambda: kb.untell("triple(kept, p, o)"), kb.snapshot):
            with pytest.raises(QueryError) as err:
                write()
            assert err.value.type == "permission_error"
    after = sorted((p.name, p.stat().st_mtime_ns, p.stat().st_size) for p in [data_dir, *data_dir.iterdir()])
    assert after == before, "not even SQLite's -wal and -shm files are created"


def test_read_only_open_of_a_missing_directory_is_an_error(tmp_path):
    with pytest.raises(QueryError) as err:
        KnowledgeBase(data_dir=tmp_path / "absent", read_only=True)
    assert err.value.type == "existence_error"
    assert not (tmp_path / "absent").exists()
