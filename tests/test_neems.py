"""NEEMs over HTTP: episodes recorded by the client, trees, evidence blobs, roles, errors."""

from __future__ import annotations

import asyncio
import hashlib
import os
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import neem_data
import pytest
from server import Server, free_port

from tracekb.client import AsyncKBClient, Blob, KBClient, KBError
from tracekb.client.values import TRACEBOT

ADMIN = "neems-admin-secret"


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Server, neem_data.Recorded, dict[str, str], Path]]:
    root = tmp_path_factory.mktemp("neems")
    srv = Server("--data", str(root / "data"), admin=ADMIN).start()
    try:
        recorded = neem_data.record(srv.url, ADMIN, root / "outbox.sqlite")
        with KBClient(srv.url, ADMIN) as kb:
            tokens = {role: kb.create_token(f"{role}-1", role).token for role in ("controller", "auditor")}
        yield srv, recorded, tokens, root
    finally:
        srv.stop()


def get(srv: Server, path: str, token: str = ADMIN, **params: str) -> httpx.Response:
    return httpx.get(srv.url + path, params=params or None, headers={"Authorization": f"Bearer {token}"}, timeout=30)


def post(srv: Server, path: str, token: str = ADMIN, **kwargs: object) -> httpx.Response:
    return httpx.post(srv.url + path, headers={"Authorization": f"Bearer {token}", **kwargs.pop("headers", {})},
                      timeout=30, **kwargs)  # type: ignore[arg-type]


def test_a_client_episode_is_listed_with_time_status_and_counts(served) -> None:
    srv, rec, _, _ = served
    listed = {n["id"]: n for n in get(srv, "/neems").json()["neems"]}
    neem = listed[rec.id]
    assert neem["iri"] == rec.episode and neem["label"] == "sterility-test-7"
    assert neem["state"] == neem["status"] == "failed"  # the pour failed
    assert (neem["actions"], neem["succeeded"], neem["failed"]) == (4, 3, 1)
    assert (neem["verifications"], neem["verifications_passed"], neem["verifications_failed"]) == (2, 1, 1)
    assert neem["begin"] < neem["end"]


def test_the_tree_has_hierarchy_intervals_states_and_verdicts(served) -> None:
    srv, rec, _, _ = served
    tree = get(srv, f"/neems/{rec.id}").json()
    assert [c["iri"] for c in tree["children"]] == [rec.grasp, rec.pour, rec.seal]  # ordered by begin
    grasp, pour, seal = tree["children"]
    assert grasp["state"] == "succeeded" and grasp["inputs"] == {"force": 3.0}
    assert grasp["tasks"][0]["types"][-1].endswith("#Grasping")
    assert grasp["participants"][0]["roles"] == [TRACEBOT + "canister_role_7"]
    assert tree["begin"] <= grasp["begin"] < grasp["end"] <= pour["begin"] < pour["end"] <= tree["end"]
    assert pour["state"] == "failed" and pour["exception"] == "ValueError: spilled"
    (grasped,) = grasp["children"]
    assert grasped["iri"] == rec.grasped
    assert grasped["verification"] == {"result": True, "verdict": "passed", "score": 0.97,
                                       "evidence": [neem_data.TACTILE.reference]}
    assert seal["state"] == "succeeded" and seal["verification"]["verdict"] == "failed"  # it ran, and found false
    assert seal["verification"]["result"] is False and seal["verification"]["evidence"] == [neem_data.IMAGE.reference]


def test_evidence_is_stored_content_addressed_and_served_by_digest(served) -> None:
    srv, _, tokens, root = served
    for blob in neem_data.TACTILE, neem_data.IMAGE:
        assert (root / "data" / "blobs" / blob.sha256).read_bytes() == blob.data
        reply = get(srv, f"/blobs/{blob.sha256}", tokens["auditor"])
        assert reply.content == blob.data and reply.headers["content-type"].startswith(blob.media_type)
    with KBClient(srv.url, tokens["controller"]) as kb:
        data = b"force profile " + bytes(1000)
        sha = kb.put_blob(data, media_type="application/x-npy")
        assert sha == hashlib.sha256(data).hexdigest() and kb.get_blob(sha) == data
        assert kb.put_blob(data) == sha  # the same bytes are stored once
    bad = get(srv, "/blobs/not-a-digest")
    assert bad.status_code == 400 and bad.json()["error"]["type"] == "domain_error"
    missing = get(srv, "/blobs/" + "0" * 64)
    assert missing.status_code == 404 and missing.json()["error"]["type"] == "existence_error"
    empty = post(srv, "/blobs", tokens["controller"], content=b"")
    assert empty.status_code == 400 and empty.json()["error"]["type"] == "domain_error"


def test_evidence_recorded_offline_is_uploaded_before_its_verification(served, tmp_path: Path) -> None:
    srv, _, tokens, _ = served
    outbox = tmp_path / "robot.sqlite"
    evidence = Blob(b"offline tactile " + bytes(range(200)), "application/x-npy")
    with KBClient(f"http://127.0.0.1:{free_port()}", tokens["controller"], outbox=outbox, timeout=0.5) as offline:
        with offline.episode("offline-run") as ep:
            action = ep.verify("cap_closed", True, score=0.9, evidence=[evidence])
        assert offline.pending() == 3 and [b.sha256 for b in offline.blobs.pending()] == [evidence.sha256]
        assert (tmp_path / "robot.blobs" / evidence.sha256).read_bytes() == evidence.data
    with KBClient(srv.url, tokens["controller"], outbox=outbox) as online:
        assert online.flush() == 3
        assert online.blobs.pending() == [] and online.get_blob(evidence.sha256) == evidence.data
        found = online.ask(f"triple('{action}', tracebot:hasEvidence, D)").solutions
        assert [s["D"] for s in found] == [evidence.reference]


def test_the_async_client_records_evidence_and_reads_neems(served, tmp_path: Path) -> None:
    srv, _, tokens, _ = served
    blob = Blob(b"async torque profile 1,2,3", "text/csv")

    async def robot() -> None:
        async with AsyncKBClient(srv.url, tokens["controller"], outbox=tmp_path / "async.sqlite") as kb:
            async with kb.episode("async-run") as ep:
                await ep.verify("torque_ok", True, score=0.8, evidence=[blob])
            assert kb.blobs.pending() == [] and await kb.get_blob(blob.sha256) == blob.data
            sha = await kb.put_blob(b"more evidence")
            assert await kb.get_blob(sha) == b"more evidence"
            id = ep.iri.local_name
            assert id in {n["id"] for n in await kb.neems()}
            (check,) = (await kb.neem(id))["children"]
            assert check["verification"] == {"result": True, "verdict": "passed", "score": 0.8,
                                             "evidence": [blob.reference]}
            assert (await kb.export(id, "turtle")).startswith(b"@prefix")

    asyncio.run(robot())


def test_post_neems_creates_an_episode_and_ending_it_signs_a_checkpoint(served) -> None:
    srv, _, tokens, _ = served
    made = post(srv, "/neems", tokens["controller"], json={"name": "manual run", "begin": time.time() - 5})
    assert made.status_code == 201
    id = made.json()["id"]
    assert made.json()["iri"].endswith("#" + id)
    listed = {n["id"]: n for n in get(srv, "/neems").json()["neems"]}
    assert listed[id]["status"] == "running" and listed[id]["label"] == "manual run" and listed[id]["actions"] == 0
    ended = post(srv, f"/neems/{id}/end", tokens["controller"], json={})
    assert ended.status_code == 200
    assert ended.json()["checkpoint"]["size"] == ended.json()["tx"]  # the checkpoint covers the end
    assert get(srv, f"/neems/{id}").json()["state"] == "succeeded"


def test_as_of_answers_as_the_knowledge_base_knew_it_then(served) -> None:
    srv, rec, _, _ = served
    before = get(srv, "/neems", as_of="2020-01-01T00:00:00Z").json()["neems"]
    assert before == []
    assert get(srv, f"/neems/{rec.id}", as_of="2020-01-01T00:00:00Z").status_code == 404
    assert rec.id in {n["id"] for n in get(srv, "/neems", as_of=str(time.time())).json()["neems"]}


def test_roles(served) -> None:
    srv, rec, tokens, _ = served
    auditor, controller = tokens["auditor"], tokens["controller"]
    assert post(srv, "/neems", auditor, json={"name": "x"}).status_code == 403
    assert post(srv, "/blobs", auditor, content=b"x").status_code == 403
    assert post(srv, "/neems/import", auditor, content=b"x").status_code == 403
    assert post(srv, f"/neems/{rec.id}/sign", controller, json={"meaning": "approved"}).status_code == 403
    assert get(srv, f"/neems/{rec.id}", auditor).status_code == 200
    assert get(srv, "/neems", "wrong-token").status_code == 401
    assert httpx.get(srv.url + "/neems").status_code == 401


def test_signing_records_the_auditor_and_binds_the_episode(served) -> None:
    srv, rec, tokens, _ = served
    with KBClient(srv.url, ADMIN) as admin:
        admin.create_signer("ann", "Ann Auditor", "anns password")
    with KBClient(srv.url, tokens["auditor"]) as kb:
        signature = kb.sign(rec.id, "reviewed", signer="ann", password="anns password")
    assert signature["meaning"] == "reviewed" and signature["name"] == "auditor-1" and signature["utc"].endswith("Z")
    assert signature["printed_name"] == "Ann Auditor"  # the person; tests/test_signatures.py has the rest
    assert len(signature["digest"]) == 64 and signature["tx"] > 0
    bad = post(srv, f"/neems/{rec.id}/sign", tokens["auditor"],
               json={"meaning": "liked", "episode": rec.id, "signer": "ann", "password": "anns password"})
    assert bad.status_code == 400


@pytest.mark.parametrize("path, status, kind", [
    ("/neems/no-such-episode", 404, "existence_error"),
    ("/neems/bad%20id", 400, "domain_error"),
    ("/neems/no-such-episode/export?format=turtle", 404, "existence_error"),
    ("/neems/no-such-episode/report", 404, "existence_error"),
])
def test_precise_errors_for_reads(served, path: str, status: int, kind: str) -> None:
    srv, _, _, _ = served
    reply = get(srv, path)
    assert (reply.status_code, reply.json()["error"]["type"]) == (status, kind)


def test_precise_errors_for_exports_and_imports(served) -> None:
    srv, rec, _, _ = served
    unknown = get(srv, f"/neems/{rec.id}/export", format="csv")
    assert unknown.status_code == 400 and unknown.json()["error"]["type"] == "domain_error"
    assert "turtle" in unknown.json()["error"]["message"]
    missing = get(srv, f"/neems/{rec.id}/export")
    assert missing.status_code == 400 and missing.json()["error"]["type"] == "instantiation_error"
    garbage = post(srv, "/neems/import", content=b"this is not a tar archive" * 40)
    assert garbage.status_code == 400 and garbage.json()["error"]["type"] == "syntax_error"
    # one line saying what was expected, not tarfile's attempt at each compression (issue 17)
    assert garbage.json()["error"]["message"] == ("expected a KnowRob export: a tar, as "
                                                  "GET /neems/{id}/export?format=knowrob gives it")
    with pytest.raises(KBError) as refused, KBClient(srv.url, ADMIN) as kb:
        kb.import_neem(b"")
    assert refused.value.status == 400


def test_knowrob_style_queries_over_a_recorded_neem(served) -> None:
    srv, rec, _, _ = served
    with KBClient(srv.url, ADMIN) as kb:
        for query, count in neem_data.queries(rec.episode).items():
            answer = kb.ask(query)
            assert (answer.truth, len(answer.solutions)) == ("true", count), query
        (failed,) = kb.ask(f"has_subevent('{rec.episode}', A), action_failed(A)").solutions
        assert failed["A"] == rec.pour


def test_openapi_documents_the_neem_endpoints(served) -> None:
    srv, _, _, _ = served
    schema = get(srv, "/openapi.json").json()
    for path in ("/neems", "/neems/{id}", "/neems/{id}/export", "/neems/import", "/neems/{id}/sign",
                 "/neems/{id}/report", "/blobs", "/blobs/{sha256}", "/neems/{id}/end"):
        assert path in schema["paths"], path
    assert "NeemNode" in schema["components"]["schemas"]
    assert schema["paths"]["/neems"]["get"]["responses"]["200"]["content"]["application/json"]["schema"]["$ref"].endswith("NeemList")


def test_a_service_in_memory_removes_its_blobs_when_it_stops(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # Each `tracekb serve --memory` left a tracekb-blobs-* directory, with every blob sent to it,
    # in the temporary directory for good.
    monkeypatch.setenv("TMPDIR", str(tmp_path))  # the server's; this process's tempfile has its own already
    server = Server("--memory", admin="admin-secret").start()
    try:
        [root] = list(tmp_path.glob("tracekb-blobs-*"))
        sent = httpx.post(server.url + "/blobs", content=b"evidence", headers={"Authorization": "Bearer admin-secret"})
        assert sent.status_code in (200, 201), sent.text
        assert hashlib.sha256(b"evidence").hexdigest() in {p.name for p in root.iterdir()}
    finally:
        server.stop()
    assert not root.exists()


def test_an_app_in_memory_whose_lifespan_never_ran_removes_its_blobs_at_exit(tmp_path: Path) -> None:
    # bench.ask_cold builds the app and calls it without its lifespan: each run left a directory.
    code = ("from tracekb.kb import KnowledgeBase; from tracekb.service.app import create_app; "
            "from tracekb.service.auth import TokenStore; import glob, sys; "
            "app = create_app(KnowledgeBase(), TokenStore(None)); "
            "print(len(glob.glob(sys.argv[1] + '/tracekb-blobs-*')))")
    done = subprocess.run([sys.executable, "-c", code, str(tmp_path)], env={**os.environ, "TMPDIR": str(tmp_path)},
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "1"  # made while it ran
    assert not list(tmp_path.glob("tracekb-blobs-*"))
