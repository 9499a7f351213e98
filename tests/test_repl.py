"""The auditor's top level, driven through a real pseudo-terminal (pexpect)."""

from __future__ import annotations

import os
import secrets
import stat
import sys
import time
from pathlib import Path

import httpx
import pexpect
import pytest
from server import Server, start
from terminal import press_ctrl_d_until_it_leaves

from tracekb.kb import KnowledgeBase

TRACEKB = str(Path(sys.executable).with_name("tracekb"))


@pytest.fixture
def store(tmp_path: Path) -> tuple[Path, float]:
    """A data directory with a few facts, one of them untold after time `t`."""
    data = tmp_path / "data"
    with KnowledgeBase(data_dir=data) as kb:
        kb.tell("[triple(a, p, b), triple(a, p, c), triple(tracebot:c1, rdf:type, tracebot:'Canister'),"
                " is_episode(tracebot:ep1), \\+ triple(a, p, z)]")
        t = time.time()
        time.sleep(0.01)
        kb.untell("triple(a, p, c)")
    return data, t


def spawn(*args: str, home: Path) -> pexpect.spawn:
    env = dict(os.environ, HOME=str(home), TERM="dumb")
    child = pexpect.spawn(TRACEKB, ["repl", *args], env=env, encoding="utf-8", timeout=60, dimensions=(40, 160))
    child.expect(r"\?- ")
    return child


def finish(child: pexpect.spawn) -> None:
    child.sendline(":help")
    child.expect(r"leave \(or Ctrl-D\)\s+\?- ")
    press_ctrl_d_until_it_leaves(child)


def test_solutions_one_by_one_truth_values_and_commands(store: tuple[Path, float], tmp_path: Path) -> None:
    data, before_untell = store
    child = spawn("--data", str(data), home=tmp_path)
    child.sendline("triple(a, p, X).")
    child.expect(r"X = b\.")
    child.expect(r"\?- ")
    child.sendline(f":as_of {before_untell}")
    child.expect("asking as of")
    child.sendline("triple(a, p, X).")
    child.expect("X = b ")
    child.send(";")
    child.expect(r"X = c\.")
    child.sendline(":as_of now")
    child.expect("asking about now")
    child.sendline("triple(a, p, q).")
    child.expect(r"unknown\.")
    child.sendline(":why")
    child.expect(r"missing\s+triple\(a, p, q\)")
    child.sendline("triple(a, p, z).")
    child.expect(r"false\.")
    child.sendline(":why")
    child.expect(r"refuted by\s+\\\+ triple\(a, p, z\)")
    child.sendline("triple(tracebot:c1, rdf:type, C).")
    child.expect(r"C = tracebot:'Canister'\.")
    child.sendline(":neems")
    child.expect(r"tracebot:ep1  \(no label\)  no begin  running")
    child.sendline("triple(a,")
    child.expect(r"\|    ")
    child.sendline("p, b).")
    child.expect(r"true\.")
    child.sendline("shell(ls).")
    child.expect("ERROR: existence_error")
    child.sendline(":help")
    child.expect(r":as_of TIME.*leave \(or Ctrl-D\)\s+\?- ")  # all of it: finish() waits for the next one
    finish(child)
    assert "triple(a, p, X)." in (tmp_path / ".tracekb_history").read_text()


def test_stopping_after_the_first_solution(store: tuple[Path, float], tmp_path: Path) -> None:
    data, before_untell = store
    child = spawn("--data", str(data), home=tmp_path)
    child.sendline(f":as_of {before_untell}")
    child.sendline("triple(a, p, X).")
    child.expect("X = b ")
    child.send("\r")
    child.expect(r"\.\s+\?- ")
    finish(child)


def test_completion_of_prefixes_and_ontology_names(store: tuple[Path, float], tmp_path: Path) -> None:
    data, _ = store
    with KnowledgeBase(data_dir=data) as kb:
        kb.tell("triple(tracebot:'Canister', rdf:type, owl:'Class')")
    child = spawn("--data", str(data), home=tmp_path)
    # Without completion this would ask is_class(tracebot:Can), which is false.
    child.send("is_class(tracebot:Can")
    time.sleep(0.3)
    child.send("\t")
    time.sleep(0.3)
    child.sendline(").")
    child.expect(r"true\.")
    finish(child)


def test_a_running_service_through_its_http_api(tmp_path: Path) -> None:
    admin = secrets.token_urlsafe(16)
    srv: Server = start("--memory", admin=admin)
    try:
        headers = {"Authorization": f"Bearer {admin}"}
        httpx.post(srv.url + "/tell", json={"query": "triple(robot, holds, canister)"}, headers=headers)
        auditor = httpx.post(srv.url + "/tokens", json={"name": "inspector", "role": "auditor"},
                             headers=headers).json()["token"]
        child = spawn("--url", srv.url, "--token", auditor, home=tmp_path)
        child.sendline("triple(robot, holds, X).")
        child.expect(r"X = canister\.")
        child.sendline(":as_of 2026-12-16T16:50:00")
        child.expect("ERROR: domain_error: as_of '2026-12-16T16:50:00' has no UTC offset")
        child.sendline("triple(robot, holds, X).")
        child.expect(r"X = canister\.")
        finish(child)
    finally:
        srv.stop()


def test_the_top_level_refuses_a_missing_directory(tmp_path: Path) -> None:
    child = pexpect.spawn(TRACEKB, ["repl", "--data", str(tmp_path / "absent")], encoding="utf-8", timeout=60)
    child.expect("existence_error")
    child.expect(pexpect.EOF)
    child.close()
    assert child.exitstatus == 1


def test_a_bad_as_of_is_refused_at_once_and_the_history_is_private(store: tuple[Path, float], tmp_path: Path) -> None:
    data, before_untell = store
    (tmp_path / ".tracekb_history").write_text("")
    (tmp_path / ".tracekb_history").chmod(0o644)  # as an older version made it
    child = spawn("--data", str(data), home=tmp_path)
    child.sendline(":as_of yesterday")
    child.expect("ERROR: domain_error: as_of 'yesterday' is neither")
    child.sendline("triple(a, p, c).")  # asked about now: the refused setting was not kept
    child.expect(r"unknown\.")
    child.sendline(":as_of 2026-12-16")
    child.expect("is a date, not a time")
    child.sendline(f":as_of {before_untell}")
    child.expect("asking as of")
    child.sendline("triple(a, p, c).")
    child.expect(r"true\.")
    finish(child)
    assert stat.S_IMODE((tmp_path / ".tracekb_history").stat().st_mode) == 0o600
    assert ":as_of yesterday" in (tmp_path / ".tracekb_history").read_text()


def test_a_new_history_file_is_private(store: tuple[Path, float], tmp_path: Path) -> None:
    data, _ = store
    child = spawn("--data", str(data), home=tmp_path)
    child.sendline("triple(a, p, b).")
    child.expect(r"true\.")
    finish(child)
    assert stat.S_IMODE((tmp_path / ".tracekb_history").stat().st_mode) == 0o600


def test_halt_leaves_as_in_swipl(store: tuple[Path, float], tmp_path: Path) -> None:
    data, _ = store
    child = spawn("--data", str(data), home=tmp_path)
    child.sendline("halt.")
    child.expect(pexpect.EOF)
    child.close()
    assert child.exitstatus == 0
    assert "ERROR" not in child.before


def test_a_wrong_token_is_refused_at_start(tmp_path: Path) -> None:
    srv: Server = start("--memory", admin=secrets.token_urlsafe(16))
    try:
        child = pexpect.spawn(TRACEKB, ["repl", "--url", srv.url, "--token", "tkb_wrong"],
                              env=dict(os.environ, HOME=str(tmp_path), TERM="dumb"), encoding="utf-8", timeout=60)
        child.expect(pexpect.EOF)
        child.close()
    finally:
        srv.stop()
    assert child.exitstatus == 1
    assert child.before.strip() == f"tracekb: {srv.url}: authentication_error: missing or unknown bearer token"


def test_neems_lists_label_begin_and_status_and_says_when_there_are_none(tmp_path: Path) -> None:
    admin = secrets.token_urlsafe(16)
    srv: Server = start("--memory", admin=admin)
    try:
        child = spawn("--url", srv.url, "--token", admin, home=tmp_path)
        child.sendline(":neems")
        child.expect(r"no episodes\.\s+\?- ")
        created = httpx.post(srv.url + "/neems", json={"name": "sterility-test-1", "begin": 1797411600.5},
                             headers={"Authorization": f"Bearer {admin}"}).json()
        child.sendline(":neems")
        # rich wraps long lines at the terminal's width: any white space between the columns
        child.expect(r"tracebot:'?" + created["id"] + r"'?\s+\"sterility-test-1\"\s+begin\s+2026-12-16T09:00:00.500000Z\s+running")
        finish(child)
    finally:
        srv.stop()


def test_why_shows_valid_and_belief_times_as_dates(tmp_path: Path) -> None:
    data = tmp_path / "data"
    with KnowledgeBase(data_dir=data) as kb:
        kb.tell("[triple(a, p, b), triple(a, q, c) during [1797411600, 1797415200]]")
    child = spawn("--data", str(data), home=tmp_path)
    child.sendline("triple(a, p, b).")
    child.expect(r"true\.")
    child.sendline(":why")
    child.expect(r"fact\s+triple\(a, p, b\)\s+valid\s+\[since\s+ever,\s+open\],\s+believed\s+since\s+20\d\d-\d\d-\d\dT[\d:.]+Z")
    child.sendline("triple(a, q, c) during [1797412000, 1797413000].")
    child.expect(r"true\.")
    child.sendline(":why")
    child.expect(r"valid\s+\[2026-12-16T09:00:00Z,\s+2026-12-16T10:00:00Z\],\s+believed\s+since")
    finish(child)


def test_keys_typed_at_the_more_prompt_are_not_lost(store: tuple[Path, float], tmp_path: Path) -> None:
    data, before_untell = store
    child = spawn("--data", str(data), home=tmp_path)
    child.sendline(f":as_of {before_untell}")
    child.expect("asking as of")
    child.sendline("triple(a, p, X).")
    child.expect("X = b ")
    child.send("x")  # not an action: swipl says so and asks again
    child.expect(r"Unknown action: 'x' \(h for help\)")
    child.expect(r"Action\? ")
    child.send("\r")  # then Enter stops, as in swipl
    child.expect(r"\.\s+\?- ")
    child.sendline(":as_of now")
    child.expect("asking about now")
    finish(child)
