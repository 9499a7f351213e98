"""Provenance and validation of learned models (issue 19, item 4), end to end on a real
`tracekb serve --gmp`: a verdict of the simulator-trained clamp model records its provenance,
decides nothing in GMP mode until a signer validates the model with a report that
`tracekb tactile validate` wrote from recordings, and then decides; the audit report shows both.
"""

from __future__ import annotations

import asyncio
import dataclasses
import hashlib
import json
import secrets
import sqlite3
import subprocess
import sys
import time
import warnings
from collections.abc import Iterator
from pathlib import Path

import httpx
import numpy as np
import pytest
from server import Server

from tracekb.client import AsyncKBClient, KBClient, KBError, to_text
from tracekb.client.tactile import ClampDetector, SegmentRecorder, TactileVerifier, model as tactile_model, simulator
from tracekb.client.tactile.model import SimulatedModelWarning
from tracekb.client.tactile.validation import validate, wilson

TRACEKB = Path(sys.executable).with_name("tracekb")
PASSWORD = "validation horse battery"


@pytest.fixture(scope="module")
def gmp(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Server, str, str, Path]]:
    """A GMP-mode server, its admin token, an auditor's token, and the signer `ada`."""
    root = tmp_path_factory.mktemp("validation")
    admin = secrets.token_urlsafe(24)
    with Server("--data", str(root / "data"), "--gmp", admin=admin) as srv:
        with KBClient(srv.url, admin) as kb:
            auditor = kb.create_token("qa-bench", "auditor").token
            kb.create_signer("ada", "Dr. Ada Auditor", PASSWORD, reason="QA lead")
        yield srv, admin, auditor, root / "data"


def _close_clamp(kb: KBClient, seed: int) -> tuple[str, str, str]:
    """A traced clamp closure verified by the shipped (simulator-trained) clamp model."""
    recorder = SegmentRecorder(["finger_r_distal"])
    with kb.episode(f"clamp-{seed}") as ep:
        verifier = TactileVerifier(ep, ClampDetector(), recorder)
        with ep.traceable(task="tracebot:ClosingClamp", participants=["clamp_1"]) as action:
            with verifier.watch(action) as check:
                recorder.push_piezo(simulator.clamp_trial(seed, True))
                recorder.push_frames(np.zeros((1, 50, 8, 8)))
    assert check.verdict is not None and check.verdict.result
    return ep.iri.local_name, to_text(action.iri), to_text(check.action)


def _lab_recordings(tmp: Path) -> list[Path]:
    """Stand-ins for a lab's own recordings: simulator sessions saved without the simulator's
    `simulated` mark (what the service checks); a real lab records them on its bench."""
    paths = []
    for seed in (41, 42):
        session = simulator.session(seed, "clamp", 8)
        path = tmp / f"lab-{seed}.tactile.npz"
        dataclasses.replace(session, info={"bench": "lab line 2", "operator": "test"}).save(path)
        paths.append(path)
    return paths


def test_the_shipped_model_warns_once_and_says_it_is_simulated() -> None:
    tactile_model._warned.clear()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        first, second = ClampDetector(), ClampDetector()
    assert [type(w.message) for w in caught] == [SimulatedModelWarning]
    assert "simulated data only" in str(caught[0].message)
    verdict = first.detect_signal(simulator.clamp_trial(5, True))
    assert verdict.provenance == {"model_digest": first.model.model_digest, "trained_on": "simulated"}
    assert verdict.evidence()["provenance"]["trained_on"] == "simulated"
    assert second.model.model_digest.startswith(second.model_version.split("@")[1])


def test_wilson_interval() -> None:
    assert wilson(0, 10)[0] == pytest.approx(0.0) and wilson(10, 10)[1] == pytest.approx(1.0)
    assert wilson(10, 10)[0] == pytest.approx(0.7225, abs=1e-3)  # 10 of 10 is not certainty
    low, high = wilson(95, 100)
    assert low == pytest.approx(0.8882, abs=1e-3) and high == pytest.approx(0.9785, abs=1e-3)


def test_an_unvalidated_model_decides_nothing_in_gmp_mode_until_a_signer_validates_it(gmp, tmp_path: Path) -> None:
    srv, admin, auditor, data = gmp
    with KBClient(srv.url, admin, outbox=tmp_path / "outbox.sqlite") as kb:
        episode, step, verification = _close_clamp(kb, 9101)
        digest = tactile_model.load_default("clamp").model_digest
        # the verdict records the model and what it was trained on
        assert kb.ask(f"triple({verification}, tracebot:modelDigest, D)").values("D") == [digest]
        assert kb.ask(f"triple({verification}, tracebot:trainedOn, T)").values("T") == ["simulated"]
        # stored and readable, but in GMP mode it does not decide the step
        assert kb.ask(f"triple({verification}, tracebot:hasVerificationResult, true)").is_true
        answer = kb.ask(f"is_successful({step})", explain=True)
        assert answer.truth == "unknown"
        why = [item for item in answer.explanation["because"] if "unvalidated_model" in item]
        assert why and why[0]["unvalidated_model"] == digest and "not validated" in why[0]["reason"]
        assert why[0]["rule"] == "Success:CloseClamp"
        page = kb.report(episode)
        assert "simulated</strong> data" in page and "not validated" in page

        # the lab validates it on its recordings: the CLI writes the report
        model_file = tmp_path / "clamp.npz"
        tactile_model.load_default("clamp").save(model_file)
        recordings = _lab_recordings(tmp_path)
        done = subprocess.run([str(TRACEKB), "tactile", "validate", str(model_file), *map(str, recordings),
                               "--out", str(tmp_path / "report")], capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        report = json.loads((tmp_path / "report.json").read_text())
        assert report["model_digest"] == digest and report["trials"] == 16
        assert sum(map(sum, report["confusion"])) == 16
        assert report["accuracy_ci95"][0] <= report["accuracy"] <= report["accuracy_ci95"][1]
        assert "confusion matrix" in (tmp_path / "report.txt").read_text()

        def mark(body: dict, token: str = auditor, model: str = digest) -> httpx.Response:
            return httpx.post(f"{srv.url}/models/{model}/validation", json=body,
                              headers={"Authorization": f"Bearer {token}"}, timeout=60)

        async def wrong_password() -> None:
            async with AsyncKBClient(srv.url, auditor) as qa:
                await qa.validate_model(digest, report, signer="ada", password="a guess")

        with pytest.raises(KBError) as refused_async:
            asyncio.run(wrong_password())
        assert refused_async.value.status == 403
        # a writer token cannot mark it validated with a plain tell
        forged = httpx.post(f"{srv.url}/tell", headers={"Authorization": f"Bearer {admin}"}, timeout=60,
                            json={"query": f'kb_project([triple(tracebot:m1, tracebot:modelDigest, "{digest}"), '
                                           'triple(tracebot:m1, tracebot:validationStatus, "validated")])'})
        assert forged.status_code == 403 and forged.json()["error"]["type"] == "permission_error"
        signed = {"signer": "ada", "password": PASSWORD, "report": report, "reason": "IQ/OQ run 7"}
        # refused: a wrong password, another model's path, a report on simulated recordings
        assert mark({**signed, "password": "not it"}).status_code == 403
        other = mark(signed, model="0" * 64)
        assert other.status_code == 400 and other.json()["error"]["type"] == "domain_error"
        simulated = validate(tactile_model.load_default("clamp"), [_simulated(tmp_path)])
        refused = mark({**signed, "report": simulated})
        assert refused.status_code == 400 and "simulated" in refused.json()["error"]["message"]
        assert kb.ask(f"is_successful({step})").truth == "unknown"
        # signed: now the verdict decides, and the report names the signer
        with KBClient(srv.url, auditor) as qa, pytest.raises(KBError) as wrong_model:
            qa.validate_model("f" * 64, report, signer="ada", password=PASSWORD)
        assert wrong_model.value.status == 400 and wrong_model.value.type == "domain_error"

        def mark_validated(password: str, *extra: str) -> subprocess.CompletedProcess[str]:
            return subprocess.run([str(TRACEKB), "tactile", "mark-validated", str(tmp_path / "report.json"),
                                   "--signer", "ada", "--url", srv.url, *extra], input=password + "\n",
                                  capture_output=True, text=True, timeout=120)

        untokened = mark_validated(PASSWORD)
        assert untokened.returncode == 2 and "needs --token" in untokened.stderr
        wrong = mark_validated("not the password", "--token", auditor)
        assert wrong.returncode == 1 and len(wrong.stderr.strip().splitlines()) == 1 and "403" in wrong.stderr
        before = time.time()
        done = mark_validated(PASSWORD, "--token", auditor, "--reason", "IQ/OQ run 7")
        assert done.returncode == 0, done.stderr
        assert done.stdout.startswith(f"model {digest[:12]} validated, signed by Dr. Ada Auditor (ada)")
        assert kb.ask(f"is_successful({step})").is_true
        assert kb.ask(f"is_successful({step})", as_of=before).truth == "unknown"  # what was known then
        page = kb.report(episode)
        assert "validated</span> by Dr. Ada Auditor (ada)" in page
    # journaled: the facts with the signer's manifestation, and the whole report
    with sqlite3.connect(f"{data.resolve().as_uri()}/journal.sqlite?mode=ro", uri=True) as db:
        rows = db.execute("SELECT actor, op, reason, query FROM tx WHERE op = 'model_validated'").fetchall()
        told = db.execute("SELECT reason FROM tx WHERE reason LIKE 'model % validated, signed by%'").fetchall()
    assert len(rows) == 1 and rows[0][0] == "qa-bench" and rows[0][2] == "IQ/OQ run 7"
    assert json.loads(rows[0][3])["report"] == report
    assert len(told) == 1 and "Dr. Ada Auditor (ada)" in told[0][0]


def _simulated(tmp: Path) -> Path:
    path = tmp / "sim.tactile.npz"
    simulator.session(7, "clamp", 4).save(path)
    return path


def test_validate_errors_are_one_line_and_exit_1(tmp_path: Path) -> None:
    model_file = tmp_path / "clamp.npz"
    tactile_model.load_default("clamp").save(model_file)
    recording = _simulated(tmp_path)
    cases = [[str(model_file), str(tmp_path / "missing.npz")],   # no such recording
             [str(recording), str(recording)],                   # a recording is not a model
             [str(model_file), str(model_file)]]                 # a model is not a recording
    for args in cases:
        done = subprocess.run([str(TRACEKB), "tactile", "validate", *args], capture_output=True, text=True,
                              timeout=120)
        lines = [line for line in done.stderr.splitlines() if line.startswith("tracekb tactile:")]
        assert done.returncode == 1 and len(lines) == 1 and "Traceback" not in done.stderr, (args, done.stderr)
    printed = subprocess.run([str(TRACEKB), "tactile", "validate", str(model_file), str(recording), "--json"],
                             capture_output=True, text=True, timeout=120)
    assert printed.returncode == 0
    assert json.loads(printed.stdout)["recordings"][0]["simulated"] is True


def test_a_trained_model_records_its_training_data(tmp_path: Path) -> None:
    pytest.importorskip("torch")
    from tracekb.client.tactile.cli import main as tactile_cli
    from tracekb.client.tactile.validation import dataset_digest

    simulated = _simulated(tmp_path)
    lab = _lab_recordings(tmp_path)
    cases = [("simulated", [simulated]), ("recorded", lab), ("mixed", [simulated, lab[0]])]
    for kind, files in cases:
        out = tmp_path / f"{kind}.npz"
        assert tactile_cli(["train", "clamp", str(out), *map(str, files), "--copies", "2", "--epochs", "1"]) == 0
        trained = tactile_model.load(out)
        digests = [hashlib.sha256(f.read_bytes()).hexdigest() for f in files]
        assert trained.provenance == tactile_model.Provenance(kind, dataset_digest(digests))
        verdict = ClampDetector(trained).detect_signal(simulator.clamp_trial(3, True))
        assert verdict.provenance["trained_on"] == kind and verdict.provenance["dataset_digest"] == dataset_digest(digests)
    # the order and names of the files do not change the data set's digest
    assert dataset_digest(["b", "a"]) == dataset_digest(["a", "b"]) != dataset_digest(["a"])
