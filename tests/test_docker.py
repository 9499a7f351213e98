"""The container files, checked without a Docker engine (none runs here)."""

from __future__ import annotations

import json
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCKERFILE = (ROOT / "docker" / "Dockerfile").read_text()
COMPOSE = (ROOT / "docker" / "compose.yaml").read_text()


def test_every_copied_path_exists() -> None:
    sources = [line.split()[1:-1] for line in DOCKERFILE.splitlines() if line.startswith("COPY ")]
    assert sources
    for paths in sources:
        for path in paths:
            assert (ROOT / path).exists(), path


def test_image_runs_the_readme_start_command_as_a_non_root_user() -> None:
    entry = re.search(r'^ENTRYPOINT (\[.*\])$', DOCKERFILE, re.M)
    assert entry is not None
    command = json.loads(entry.group(1))
    assert command[:2] == ["/opt/tracekb/.venv/bin/tracekb", "serve"]
    assert "--data" in command and "--port" in command
    readme = (ROOT / "README.md").read_text()
    assert "tracekb serve --data data --host 127.0.0.1 --port 8000" in readme
    makefile = (ROOT / "Makefile").read_text()
    assert "$(VENV)/bin/tracekb serve --data $(DATA) --host $(HOST) --port $(PORT)" in makefile
    user = re.search(r"^USER (\S+)$", DOCKERFILE, re.M)
    assert user is not None and user.group(1) != "root"
    assert "swi-prolog-nox" in DOCKERFILE
    assert "HEALTHCHECK" in DOCKERFILE and "/health" in DOCKERFILE


def test_compose_builds_this_dockerfile_and_publishes_on_loopback_only() -> None:
    assert "dockerfile: docker/Dockerfile" in COMPOSE
    assert re.search(r'-\s*"127\.0\.0\.1:8000:8000"', COMPOSE)
    assert re.search(r"-\s*tracekb-data:/data", COMPOSE)
    assert re.search(r"^\s*context: \.\.$", COMPOSE, re.M)


def test_build_context_leaves_out_local_builds() -> None:
    """The image compiles kb/engine/_swipl.c for itself; a host-built extension or venv copied in
    could be taken as up to date by the image's install."""
    ignored = (ROOT / ".dockerignore").read_text().splitlines()
    assert "**/*.so" in ignored and ".venv" in ignored
    assert re.search(r"^COPY .*\bsetup\.py\b", DOCKERFILE, re.M)
