"""The `tracekb` command line: JSON on stdout, one clear line and exit 1 on bad input."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

TRACEKB = Path(sys.executable).with_name("tracekb")


def tracekb(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(TRACEKB), *args], capture_output=True, text=True, timeout=60, env=env)


def test_tell_then_ask_through_the_data_directory(data_dir: Path) -> None:
    told = tracekb("tell", "triple(canister_1, color, \"white\")", "--data", str(data_dir))
    assert told.returncode == 0, told.stderr
    assert json.loads(told.stdout)["tx"] == 1
    asked = tracekb("ask", "triple(canister_1, color, X)", "--data", str(data_dir))
    assert asked.returncode == 0
    assert json.loads(asked.stdout) == {"truth": "true", "solutions": [{"X": "white"}]}


def test_bad_query_is_one_line_and_exit_1(data_dir: Path) -> None:
    assert tracekb("tell", "triple(a, b, c)", "--data", str(data_dir)).returncode == 0
    result = tracekb("ask", "triple(a, b", "--data", str(data_dir))
    assert result.returncode == 1
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("tracekb: syntax_error:")


def test_as_of_needs_its_utc_offset_whatever_the_host_time_zone(data_dir: Path) -> None:
    assert tracekb("tell", "triple(a, p, b)", "--data", str(data_dir)).returncode == 0
    answers = set()
    for zone in ("UTC", "Europe/Berlin"):
        env = dict(os.environ, TZ=zone)
        refused = tracekb("ask", "triple(a, p, b)", "--data", str(data_dir), "--as-of", "2026-12-16T16:50:00", env=env)
        assert refused.returncode == 1 and refused.stdout == ""
        lines = refused.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("tracekb: domain_error: as_of '2026-12-16T16:50:00' has no UTC offset")
        date_only = tracekb("ask", "true", "--data", str(data_dir), "--as-of", "2026-12-16", env=env)
        assert date_only.returncode == 1 and "is a date, not a time" in date_only.stderr
        asked = tracekb("ask", "triple(a, p, b)", "--data", str(data_dir), "--as-of", "2100-01-01T00:00:00+01:00", env=env)
        assert asked.returncode == 0, asked.stderr
        answers.add(asked.stdout)
    assert len(answers) == 1


def test_ask_on_a_missing_directory_is_one_line_and_creates_nothing(data_dir: Path) -> None:
    result = tracekb("ask", "triple(a, b, X)", "--data", str(data_dir))
    assert result.returncode == 1 and result.stdout == ""
    [line] = result.stderr.strip().splitlines()
    assert line.startswith("tracekb: existence_error: cannot open the journal in ")
    assert not data_dir.exists()


def test_serve_on_a_damaged_tokens_or_signers_file_is_one_line(tmp_path: Path) -> None:
    for name, content, what in (("tokens.json", "not json", "tokens"),
                                ("signers.json", '[{"signer": "qa", "surprise": 1}]', "signers")):
        data_dir = tmp_path / name
        data_dir.mkdir()
        (data_dir / name).write_text(content)
        result = tracekb("serve", "--data", str(data_dir), "--port", "0")
        assert result.returncode == 1
        errors = [line for line in result.stderr.strip().splitlines() if "error" in line]
        assert errors == [errors[0]] and errors[0].startswith(f"tracekb: syntax_error: cannot read the {what} in "), \
            result.stderr
        assert "Traceback" not in result.stderr
