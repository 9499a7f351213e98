"""examples/: the robot program a newcomer runs against `make run`, run here against a real server."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from server import Server

from tracekb.client import KBClient

ROOT = Path(__file__).resolve().parents[1]
ADMIN = "example-admin-secret"


def test_the_robot_program_records_a_run_and_is_refused_a_second_grasp(tmp_path: Path) -> None:
    with Server("--data", str(tmp_path / "data"), admin=ADMIN) as srv:
        with KBClient(srv.url, ADMIN) as admin:
            robot = admin.create_token("robot-1", "controller").token
        run = subprocess.run([sys.executable, str(ROOT / "examples" / "robot_program.py"), "--url", srv.url,
                              "--token", robot], capture_output=True, text=True, timeout=300, cwd=tmp_path)
        assert run.returncode == 0, run.stdout + run.stderr
        lines = run.stdout.splitlines()
        assert lines[0].startswith("grasp: feasible, ran, verified held"), run.stdout
        assert lines[1] == "second grasp: refused, is_feasible false", run.stdout
        assert lines[2].startswith("is_successful of the first grasp: true (rules: "), run.stdout
        episode = lines[3].split()[1].rstrip(":")
        with KBClient(srv.url, ADMIN) as auditor:
            record = auditor.neem(episode)
            assert record["label"] == "example sterility test", record
        no_token = subprocess.run([sys.executable, str(ROOT / "examples" / "robot_program.py"), "--url", srv.url],
                                  capture_output=True, text=True, timeout=300, cwd=tmp_path,
                                  env={"PATH": "/usr/bin:/bin"})
        assert no_token.returncode == 2 and no_token.stderr.count("\n") == 1, no_token.stderr
