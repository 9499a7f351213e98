"""The audit report, rendered by headless Chromium (Debian's /usr/bin/chromium) and read as a person would."""

from __future__ import annotations

import re
import shutil
import sqlite3
import subprocess
from collections.abc import Iterator
from datetime import datetime, timezone
from pathlib import Path

import neem_data
import pytest
from server import TRACEKB, Server

from tracekb.client import KBClient

playwright = pytest.importorskip("playwright.sync_api")

ADMIN = "report-admin-secret"
CHROMIUM = Path("/usr/bin/chromium")
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
COLOURS = {"succeeded": "rgb(46, 125, 50)", "passed": "rgb(46, 125, 50)", "failed": "rgb(198, 40, 40)"}

pytestmark = pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian chromium is not installed (make chromium)")


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Path, neem_data.Recorded, Path, tuple[str, float]]]:
    """A recorded, signed episode; the report fetched over HTTP; is_feasible of the grasp as of
    when the knowledge base learned of it (its first journal entry, found by reading the journal
    whole), which is later than its begin; the server stopped (its data left)."""
    root = tmp_path_factory.mktemp("report")
    srv = Server("--data", str(root / "data"), admin=ADMIN).start()
    try:
        rec = neem_data.record(srv.url, ADMIN, root / "outbox.sqlite")
        with KBClient(srv.url, ADMIN) as admin:
            auditor = admin.create_token("qa-workstation", "auditor").token
            admin.create_signer("ada", "Dr. Ada Auditor", "ada's signing password")
        with KBClient(srv.url, auditor) as kb:
            kb.sign(rec.id, "reviewed", signer="ada", password="ada's signing password")
            begin = kb.neem(rec.id)["children"][0]["begin"]
            page = root / "report.html"
            page.write_text(kb.report(rec.id))
            with sqlite3.connect(f"file:{root / 'data' / 'journal.sqlite'}?mode=ro", uri=True) as db:
                learned = min(t for t, changes in db.execute("SELECT time, changes FROM tx") if rec.grasp in changes)
            assert learned > begin  # the robot's clock read the begin before the tell left it
            assert kb.ask(f"has_type('{rec.grasp}', dul:'Action')", as_of=begin).truth == "unknown"
            feasible_then = kb.ask(f"is_feasible('{rec.grasp}')", as_of=learned).truth, learned
    finally:
        srv.stop()
    yield root / "data", rec, page, feasible_then


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    with playwright.sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)
        try:
            yield b
        finally:
            b.close()


def open_page(browser, path: Path):
    page = browser.new_page()
    page.goto(path.as_uri())
    return page


def test_the_report_shows_timeline_verdicts_feasibility_signatures_and_integrity(recorded, browser) -> None:
    _, rec, path, (feasible_then, learned) = recorded
    page = open_page(browser, path)
    try:
        assert page.locator("h1").inner_text() == "Audit report: sterility-test-7"
        assert page.locator("#episode-state").inner_text() == "failed"  # the pour failed
        assert page.locator("#counts").inner_text() == \
            "4 actions: 3 succeeded, 1 failed; 2 verifications: 1 passed, 1 failed"
        bars = page.locator(".gantt .bar")  # actions: coloured by their execution state
        assert [bars.nth(i).get_attribute("data-state") for i in range(bars.count())] == ["succeeded", "failed"]
        markers = page.locator(".gantt .marker")  # verifications: coloured by their verdict
        assert [markers.nth(i).get_attribute("data-verdict") for i in range(markers.count())] == ["passed", "failed"]
        for shape, word in [*((bars.nth(i), "data-state") for i in range(2)),
                            *((markers.nth(i), "data-verdict") for i in range(2))]:
            colour = shape.evaluate("e => getComputedStyle(e).backgroundColor")
            assert colour == COLOURS[shape.get_attribute(word)]
            assert shape.is_visible() and shape.bounding_box()["width"] > 0
        seal = page.locator(f"ul.tree li[data-action='{rec.seal.rsplit('#', 1)[1]}']")
        assert seal.locator(".state").first.inner_text() == "succeeded"  # it ran ...
        assert seal.locator(".verdict-badge").first.inner_text() == "verdict failed"  # ... and found false
        rows = page.locator("tr.verification")
        assert rows.count() == 2
        assert [rows.nth(i).locator(".verdict").inner_text() for i in range(2)] == ["passed", "failed"]
        assert neem_data.TACTILE.reference in rows.nth(0).inner_text()
        assert neem_data.IMAGE.reference in rows.nth(1).inner_text()
        assert "stored, content matches" in rows.nth(1).inner_text()
        feasibility = page.locator("tr.feasibility")  # only the grasp, a plan step, has a feasibility rule
        assert feasibility.count() == 1
        grasp = feasibility.first
        assert grasp.get_attribute("data-action") == rec.grasp.rsplit("#", 1)[1]
        assert grasp.locator("td").nth(1).inner_text() == datetime.fromtimestamp(learned, timezone.utc).strftime(
            "%Y-%m-%dT%H:%M:%S.%f")[:-3] + "Z"  # when the knowledge base learned of the grasp, not its begin
        assert grasp.locator("td").nth(2).inner_text() == feasible_then  # the as-of answer, as the KB gives it
        assert grasp.locator("td").nth(3).inner_text() == ("Precondition:Grasping, Precondition:Grasping:Observed, "
                                                          "Precondition:Grasping:NotFree")
        because = grasp.locator("td").nth(4).inner_text()
        assert because != "–" and "RemoveKit" not in because  # only what the rule that applies found or missed
        no_rule = page.locator("#no-feasibility-rule").inner_text()
        assert no_rule.startswith("No feasibility rule applies to ") and "pour" in no_rule
        assert "canister_grasped" in no_rule and "seal_intact" in no_rule
        signature = page.locator("tr.signature")
        assert signature.count() == 1
        text = signature.inner_text()
        assert "Dr. Ada Auditor" in text and "auditor" in text and "reviewed" in text and "valid" in text
        # the manifestation (Part 11 §11.50): printed name, signer id and program, meaning, UTC time
        assert page.locator("tr.signature .printed-name").inner_text() == "Dr. Ada Auditor"
        assert "signer ada, through qa-workstation" in text
        assert page.locator("#integrity-status").inner_text() == "VERIFIED"
        assert page.get_by_text("all verify").is_visible()
        tree = page.locator("ul.tree").inner_text()
        assert "ValueError: spilled" in tree and "canister_1 as canister_role_7" in tree
    finally:
        page.close()


def test_tracekb_report_writes_the_page_and_shows_a_tampered_journal(recorded, browser, tmp_path: Path) -> None:
    data, rec, _, _ = recorded
    out = tmp_path / "cli.html"
    done = subprocess.run([str(TRACEKB), "report", rec.id, "--html", str(out), "--data", str(data)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    page = open_page(browser, out)
    try:
        assert page.locator("#integrity-status").inner_text() == "VERIFIED"
        assert page.locator(".gantt .bar").count() == 2 and page.locator(".gantt .marker").count() == 2
    finally:
        page.close()
    with sqlite3.connect(data / "journal.sqlite") as db:  # an edit behind TraceKB's back
        db.execute("UPDATE tx SET reason = 'edited' WHERE seq = (SELECT max(seq) FROM tx WHERE op = 'project')")
    done = subprocess.run([str(TRACEKB), "report", rec.id, "--html", str(out), "--data", str(data)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    page = open_page(browser, out)
    try:
        assert page.locator("#integrity-status").inner_text() == "NOT VERIFIED"
        assert page.locator(".problem").count() >= 1
    finally:
        page.close()
    missing = subprocess.run([str(TRACEKB), "report", "Episode_nope", "--html", str(out), "--data", str(data)],
                             capture_output=True, text=True, timeout=120)
    assert missing.returncode == 1 and missing.stderr.count("\n") == 1 and "no episode" in missing.stderr


def test_a_forged_verification_row_is_marked_not_verified(recorded, browser, tmp_path: Path) -> None:
    data, rec, _, _ = recorded
    forged = tmp_path / "data"
    shutil.copytree(data, forged)
    with sqlite3.connect(forged / "journal.sqlite") as db:  # the failed seal check turned into a pass
        (seq, query, changes), = db.execute("SELECT seq, query, changes FROM tx WHERE changes LIKE ? AND changes LIKE ?",
                                            (f"%{rec.seal}%", "%hasVerificationResult',^^(false%")).fetchall()
        db.execute("UPDATE tx SET query = ?, changes = ? WHERE seq = ?",
                   (query.replace("false", "true"), changes.replace("hasVerificationResult',^^(false",
                                                                    "hasVerificationResult',^^(true"), seq))
    for name in ("snapshot.kbs", "snapshot.kbs.sha256"):  # so that the forged entry is replayed
        (forged / name).unlink(missing_ok=True)
    out = tmp_path / "forged.html"
    done = subprocess.run([str(TRACEKB), "report", rec.id, "--html", str(out), "--data", str(forged)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    page = open_page(browser, out)
    try:
        assert page.locator("#integrity-status").inner_text() == "NOT VERIFIED"
        rows = page.locator("tr.verification")
        assert [rows.nth(i).locator(".verdict").inner_text() for i in range(2)] == ["passed", "passed"]  # forged
        grasped, seal = rows.nth(0), rows.nth(1)
        assert seal.get_attribute("data-action") == rec.seal.rsplit("#", 1)[1]
        marker = seal.locator(".row-status")
        assert marker.is_visible() and marker.inner_text() == "NOT VERIFIED"
        assert f"entry {seq}" in seal.locator(".row-problem").first.inner_text()
        assert seal.evaluate("e => getComputedStyle(e).backgroundColor") != "rgba(0, 0, 0, 0)"
        assert grasped.locator(".row-status").count() == 0  # its entries still verify
    finally:
        page.close()


PDFTOPPM = shutil.which("pdftoppm")
TIMESTAMP = re.compile(r"\d{4}-\d{2}-\d{2}T\d{2}:\d{2}:\d{2}(?:\.\d{1,6})?Z")


def _overlap(a: dict[str, float], b: dict[str, float]) -> bool:
    return a["x"] < b["x"] + b["width"] and b["x"] < a["x"] + a["width"] and \
        a["y"] < b["y"] + b["height"] and b["y"] < a["y"] + a["height"]


@pytest.mark.parametrize("width", [1280, 420])
def test_the_report_reads_at_a_desktop_and_a_phone_width(recorded, browser, tmp_path: Path, width: int) -> None:
    """What a person sees, checked on the rendered page: nothing wider than the screen,
    markers one can see, tick labels apart, timestamps on one line."""
    _, _, path, _ = recorded
    page = browser.new_page(viewport={"width": width, "height": 900})
    try:
        page.goto(path.as_uri())
        shot = tmp_path / f"report-{width}.png"
        page.screenshot(path=str(shot), full_page=True)
        assert shot.read_bytes().startswith(b"\x89PNG") and shot.stat().st_size > 10_000
        assert page.evaluate("document.documentElement.scrollWidth") <= width  # no horizontal overflow
        tracks = page.locator(".gantt .track")
        for shape in (".gantt .marker", ".gantt .bar"):
            found = page.locator(shape)
            assert found.count() == 2
            for i in range(2):
                box = found.nth(i).bounding_box()
                row = found.nth(i).locator("xpath=..").bounding_box()
                assert found.nth(i).is_visible() and box["height"] >= 8 and box["width"] >= (8 if "marker" in shape else 3)
                assert row["x"] - box["width"] <= box["x"] and box["x"] + box["width"] <= row["x"] + row["width"] + box["width"]
        rows = [tracks.nth(i).bounding_box() for i in range(tracks.count())]
        assert all(not _overlap(a, b) for a, b in zip(rows, rows[1:]))
        labels = [b for b in (page.locator(".tick-label").nth(i) for i in range(page.locator(".tick-label").count()))
                  if b.is_visible()]
        assert len(labels) >= (2 if width > 700 else 1)  # narrow: only the major ticks' labels
        boxes = [b.bounding_box() for b in labels + [page.locator(".axis-ends .ts").nth(i) for i in range(2)]]
        assert all(0 <= b["x"] and b["x"] + b["width"] <= width for b in boxes)
        assert all(not _overlap(a, b) for i, a in enumerate(boxes) for b in boxes[i + 1:])
        stamps = page.locator(".ts")
        assert stamps.count() >= 10
        lines = stamps.evaluate_all("es => es.map(e => e.getClientRects().length)")
        assert set(lines) == {1}  # not one timestamp broken over two lines
    finally:
        page.close()


@pytest.mark.skipif(PDFTOPPM is None, reason="poppler-utils is not installed (make poppler)")
def test_the_report_prints_to_an_a4_pdf_with_its_colours(recorded, tmp_path: Path) -> None:
    """Printed by headless Chromium as an auditor's browser would, then read back with poppler."""
    _, _, path, _ = recorded
    pdf = tmp_path / "report.pdf"
    done = subprocess.run([str(CHROMIUM), *ARGS, "--no-pdf-header-footer", f"--print-to-pdf={pdf}", path.as_uri()],
                          capture_output=True, text=True, timeout=180)
    assert done.returncode == 0 and pdf.exists(), done.stderr[-2000:]
    info = subprocess.run(["pdfinfo", str(pdf)], capture_output=True, text=True, timeout=60, check=True).stdout
    pages = int(re.search(r"^Pages:\s+(\d+)", info, re.M).group(1))
    assert 1 <= pages <= 4
    assert re.search(r"^Page size:.*\(A4\)", info, re.M), info
    first = subprocess.run(["pdftotext", "-f", "1", "-l", "1", "-layout", str(pdf), "-"], capture_output=True,
                           text=True, timeout=60, check=True).stdout
    assert "Audit report: sterility-test-7" in first and "Timeline" in first
    assert "4 actions: 3 succeeded, 1 failed; 2 verifications: 1 passed, 1 failed" in " ".join(first.split())
    text = subprocess.run(["pdftotext", "-layout", str(pdf), "-"], capture_output=True, text=True, timeout=60,
                          check=True).stdout
    for heading in ("Action tree", "Verifications", "Signatures", "Integrity"):
        assert heading in text
    starts = re.findall(r"\d{4}-\d{2}-\d{2}T", text)
    assert len(starts) >= 10 and len(TIMESTAMP.findall(text)) == len(starts)  # every date whole on its line
    # Rasterised, the first page shows the bars in their colours: printing keeps backgrounds.
    subprocess.run([PDFTOPPM, "-r", "40", "-f", "1", "-l", "1", str(pdf), str(tmp_path / "page")],
                   check=True, timeout=60)
    (ppm,) = tmp_path.glob("page*.ppm")
    width, height, pixels = _ppm(ppm.read_bytes())
    colours = {tuple(pixels[i:i + 3]) for i in range(0, len(pixels), 3)}
    for name, rgb in (("succeeded", (46, 125, 50)), ("failed", (198, 40, 40))):
        assert any(all(abs(c - r) <= 24 for c, r in zip(px, rgb)) for px in colours), f"no {name} colour on page 1"


def _ppm(data: bytes) -> tuple[int, int, bytes]:
    """Width, height and RGB bytes of a binary PPM (P6, 8 bits), as pdftoppm writes it."""
    fields = re.match(rb"P6\s+(\d+)\s+(\d+)\s+(\d+)\s", data)
    assert fields is not None and fields.group(3) == b"255"
    return int(fields.group(1)), int(fields.group(2)), data[fields.end():]
