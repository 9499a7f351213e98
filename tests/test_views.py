"""The README's robot example, run exactly as printed against a real server, and every view of
the episode it records: one outcome vocabulary (kb/neem/outcomes.py) in the list, the tree,
the report, the exports and the REPL; and the class check of the client's traced actions."""

from __future__ import annotations

import io
import json
import os
import re
import tarfile
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pexpect
import pytest
from server import TRACEKB, Server, free_port
from terminal import press_ctrl_d_until_it_leaves

from tracekb.client import KBClient, UnknownClassError, UnknownClassWarning, soma, tracebot

ADMIN = "views-admin-secret"
README = Path(__file__).resolve().parents[1] / "README.md"
PRINTED_URL = '"http://127.0.0.1:8000"'


def readme_example() -> str:
    """The README's robot example: the Python block of its section on the client."""
    text = README.read_text()
    section = text[text.index("### Python"):]
    start = section.index("```python\n") + len("```python\n")
    return section[start:section.index("\n```", start)] + "\n"


class Counting(httpx.HTTPTransport):
    """A real HTTP transport that keeps the query text of every `/ask` it sends."""

    def __init__(self) -> None:
        super().__init__()
        self.asks: list[str] = []

    def handle_request(self, request: httpx.Request) -> httpx.Response:
        if request.url.path == "/ask":
            self.asks.append(json.loads(request.content)["query"])
        return super().handle_request(request)


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Server, str, list[warnings.WarningMessage]]]:
    """A real server on which the README example ran; its controller token and the warnings
    the example raised."""
    root = tmp_path_factory.mktemp("views")
    srv = Server("--data", str(root / "data"), admin=ADMIN).start()
    try:
        with KBClient(srv.url, ADMIN, outbox=root / "admin-outbox.sqlite") as admin:
            token = admin.create_token("robot-1", "controller").token
        code = readme_example()
        assert code.count(PRINTED_URL) == 1  # the one change: the test server's free port
        old = os.environ.get("XDG_DATA_HOME")
        os.environ["XDG_DATA_HOME"] = str(root / "xdg")  # where the example's default outbox goes
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                exec(compile(code.replace(PRINTED_URL, repr(srv.url)), str(README), "exec"), {"token": token})
        finally:
            if old is None:
                os.environ.pop("XDG_DATA_HOME")
            else:
                os.environ["XDG_DATA_HOME"] = old
        yield srv, token, caught
    finally:
        srv.stop()


def get(srv: Server, path: str, **params: str) -> httpx.Response:
    reply = httpx.get(srv.url + path, params=params or None, headers={"Authorization": f"Bearer {ADMIN}"}, timeout=60)
    assert reply.status_code == 200, reply.text
    return reply


def the_episode(srv: Server) -> dict[str, Any]:
    (listed,) = [n for n in get(srv, "/neems").json()["neems"] if n["label"] == "sterility-test-42"]
    return listed


def nodes(tree: dict[str, Any]) -> Iterator[dict[str, Any]]:
    for child in tree["children"]:
        yield child
        yield from nodes(child)


def test_the_readme_example_runs_as_printed_with_real_classes(served) -> None:
    srv, _, caught = served
    assert [str(w.message) for w in caught] == []  # no unknown class, nothing skipped
    tree = get(srv, f"/neems/{the_episode(srv)['id']}").json()
    by_label = {n["label"]: n for n in nodes(tree)}
    assert set(by_label) == {"pick_and_place", "grasp", "open_lid", "canister_grasped", "seal_intact"}
    assert [c["label"] for c in by_label["pick_and_place"]["children"]] == ["grasp"]
    assert by_label["grasp"]["tasks"][0]["types"][-1] == soma.Grasping
    assert by_label["open_lid"]["exception"] == "RuntimeError: lid stuck"


def test_every_view_of_the_episode_uses_the_same_words_and_counts(served, tmp_path: Path) -> None:
    srv, _, _ = served
    listed = the_episode(srv)
    id = listed["id"]
    tree = get(srv, f"/neems/{id}").json()
    actions = {n["label"]: n for n in nodes(tree)}
    states = {k: n["state"] for k, n in actions.items()}
    verdicts = {k: n["verification"]["verdict"] for k, n in actions.items() if n["verification"] is not None}
    # The one vocabulary: execution states for every action (a verification that ran succeeded),
    # verdicts for the verifications, the episode's state in the words of execution states.
    assert states == {"pick_and_place": "succeeded", "grasp": "succeeded", "open_lid": "failed",
                      "canister_grasped": "succeeded", "seal_intact": "succeeded"}
    assert verdicts == {"canister_grasped": "passed", "seal_intact": "failed"}
    counts = {"actions": 5, "succeeded": 4, "failed": 1, "verifications": 2, "verifications_passed": 1,
              "verifications_failed": 1}

    # GET /neems and the tree's root
    assert listed["state"] == listed["status"] == tree["state"] == tree["status"] == "failed"  # open_lid failed
    assert {k: listed[k] for k in counts} == counts == {k: tree[k] for k in counts}

    # the report
    page = get(srv, f"/neems/{id}/report").text
    assert re.search(r'id="episode-state">(\w+)<', page).group(1) == "failed"
    assert re.search(r'id="counts">([^<]+)<', page).group(1) == \
        "5 actions: 4 succeeded, 1 failed; 2 verifications: 1 passed, 1 failed"
    bars = re.findall(r'class="bar state-(\w+)" data-state="(\w+)"', page)
    assert sorted(s for s, t in bars if s == t) == sorted(s for k, s in states.items() if k not in verdicts)
    markers = re.findall(r'class="marker verdict-bg-(\w+)" data-verdict="(\w+)" data-state="(\w+)"', page)
    assert markers == [("passed", "passed", "succeeded"), ("failed", "failed", "succeeded")]
    badges = re.findall(r'<li data-action="(\w+)"><strong>([^<]+)</strong>\s*<span class="badge state state-(\w+)"', page)
    assert {label: state for _, label, state in badges} == {**states, "sterility-test-42": "failed"}
    assert re.findall(r'verdict-badge verdict-bg-(\w+)" title="verdict">verdict (\w+)<', page) == \
        [("passed", "passed"), ("failed", "failed")]
    assert re.findall(r'<span class="verdict verdict-\w+">(\w+)</span>', page) == ["passed", "failed"]
    for word in ("completed", "rejected", "PASS", "FAIL"):
        assert word not in page

    # the exports: PROV's execution states and verdicts, KnowRob's neem.json
    prov = get(srv, f"/neems/{id}/export", format="prov-json").json()
    activity_states = {a["prov:label"]: a["soma:hasExecutionState"] for a in prov["activity"].values()}
    assert activity_states == {**states, "sterility-test-42": "failed"}
    verdict_of = {e: v["tracebot:verdict"] for e, v in prov["entity"].items() if "tracebot:verdict" in v}
    assert sorted(verdict_of.values()) == sorted(verdicts.values())
    with tarfile.open(fileobj=io.BytesIO(get(srv, f"/neems/{id}/export", format="knowrob").content)) as tar:
        meta = json.loads(tar.extractfile(f"{id}/neem.json").read())
    assert meta["state"] == meta["status"] == "failed"

    # the REPL's :neems prints what GET /neems lists
    env = dict(os.environ, HOME=str(tmp_path), TERM="dumb")
    child = pexpect.spawn(str(TRACEKB), ["repl", "--url", srv.url, "--token", ADMIN], env=env, encoding="utf-8",
                          timeout=60, dimensions=(40, 400))
    child.expect(r"\?- ")
    child.sendline(":neems")
    child.expect(re.compile(r"\"sterility-test-42\"\s+begin\s+\S+(.*?)\?- ", re.DOTALL))
    line = " ".join(child.match.group(1).split())  # rich wraps long lines at the terminal's width
    assert line == "failed 5 actions: 4 succeeded, 1 failed; 2 verifications: 1 passed, 1 failed"  # as the report says
    press_ctrl_d_until_it_leaves(child)


def test_an_unknown_class_warns_once_naming_the_nearest_known_class(served, tmp_path: Path) -> None:
    srv, token, _ = served
    transport = Counting()
    with KBClient(srv.url, token, outbox=tmp_path / "outbox.sqlite", transport=transport) as kb:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            with kb.episode("typo") as ep:
                @ep.traceable(task=tracebot.Grasping)  # the README's old example: no such class
                def grasp() -> None: ...

                @ep.traceable(task=tracebot.Grasping, name="again")
                def again() -> None: ...

                grasp()
                again()
                ep.verify("looked", True, types=["tracebot:VerifyCanisterPose"])  # a real one: no warning
        kb.flush()
        unknown = [w for w in caught if issubclass(w.category, UnknownClassWarning)]
        assert len(unknown) == 1 and len(caught) == 1, [str(w.message) for w in caught]
        message = str(unknown[0].message)
        assert message.startswith("tracebot:Grasping is not a class") and "did you mean soma:Grasping?" in message
        assert unknown[0].filename == __file__  # the robot's line, not the client's
        asked = [q for q in transport.asks if q.startswith("is_class(")]
        assert sorted(asked) == sorted([f"is_class('{tracebot.Grasping}')", "is_class(tracebot:'VerificationTask')",
                                        "is_class(tracebot:'VerifyCanisterPose')", "is_class(C)"])
        # open-world: the actions were recorded with the class as given
        tree = kb.neem(ep.iri.local_name)
        assert [c["label"] for c in tree["children"]] == ["test_an_unknown_class_warns_once_naming_the_nearest_known_"
                                                          "class.<locals>.grasp", "again", "looked"]
        assert tree["children"][0]["tasks"][0]["types"][-1] == tracebot.Grasping


def test_gmp_refuses_an_unknown_class_before_anything_of_the_action_is_told(tmp_path: Path) -> None:
    srv = Server("--data", str(tmp_path / "data"), "--gmp", admin=ADMIN).start()
    try:
        with KBClient(srv.url, ADMIN, outbox=tmp_path / "outbox.sqlite") as kb:
            assert kb.health() == {"status": "ok", "gmp": True}
            with kb.episode("gmp run") as ep:
                with pytest.raises(UnknownClassError) as refused:
                    ep.traceable(task="tracebot:Grasping")
                assert refused.value.cls == "tracebot:Grasping" and refused.value.suggestion == "soma:Grasping"
                assert "--gmp" in str(refused.value)
                with pytest.raises(UnknownClassError):
                    ep.verify("seal_intact", False, types=["tracebot:VerifySealIntact"])

                @ep.traceable(task=soma.Grasping)
                def grasp() -> None: ...

                grasp()
            kb.flush()
            tree = kb.neem(ep.iri.local_name)
            assert [c["label"] for c in tree["children"]] == [grasp.__qualname__]  # only the known class
            assert kb.outbox.rejected() == []
    finally:
        srv.stop()


def test_an_unreachable_kb_skips_the_check_with_one_warning_and_queues(tmp_path: Path) -> None:
    url = f"http://127.0.0.1:{free_port()}"  # nobody listens there
    with KBClient(url, ADMIN, outbox=tmp_path / "outbox.sqlite", timeout=5, retries=0) as kb:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            with kb.episode("offline") as ep:
                @ep.traceable(task="tracebot:Grasping")
                def grasp() -> None: ...

                grasp()
                ep.verify("looked", True)
        assert [w.category for w in caught] == [UserWarning]
        assert "cannot be asked now" in str(caught[0].message) and "'offline'" in str(caught[0].message)
        assert kb.pending() == 5  # episode start, action start and end, verification, episode end
