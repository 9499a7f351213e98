"""The server's wheel: what a non-editable install (a container, a lab's own index) gets."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

from tracekb.service.server import BUNDLED_ONTOLOGIES, BUNDLED_RULES, bundled

ROOT = Path(__file__).resolve().parents[1]


def test_the_wheel_carries_the_bundled_ontology_rules_and_scenarios(tmp_path: Path) -> None:
    # Built from a copy of the tracked files: setuptools would reuse what an earlier build left
    # in the checkout's build/, which may hold files the packaging no longer names.
    source = tmp_path / "source"
    tracked = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, check=True, capture_output=True).stdout
    for name in filter(None, tracked.decode().split("\0")):
        if (ROOT / name).is_file():
            (source / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, source / name)
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
                    "-w", str(tmp_path), str(source)], check=True, capture_output=True, timeout=600)
    (wheel,) = tmp_path.glob("tracekb-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    expected = {f"tracekb/ontology/{f.name}" for f in (ROOT / "ontology").glob("*.ttl")}
    expected |= {f"tracekb/rules/{f.name}" for f in (ROOT / "rules").glob("*.swrl")}
    expected |= {f"tracekb/rules/scenarios/{f.name}" for f in (ROOT / "rules" / "scenarios").glob("*.yaml")}
    assert expected and expected <= names, sorted(expected - names)
    interfaces = ROOT / "service" / "ros" / "interfaces"
    expected = {"tracekb/service/ros/interfaces/" + str(f.relative_to(interfaces)) for f in interfaces.rglob("*")
                if f.is_file()}
    assert expected <= names, sorted(expected - names)  # ROS generates the message classes from them
    assert "tracekb/kb/prolog/kb_api.pl" in names
    assert not any(name.startswith("tracekb/client/") for name in names)  # tracekb-client's


def test_the_service_finds_them_through_the_installed_packages() -> None:
    assert [f.name for f in BUNDLED_ONTOLOGIES] == ["tracebot-process.ttl"]
    assert [f.name for f in BUNDLED_RULES] == ["tracebot-process.swrl"]
    assert bundled("tracekb.nothing_here", "*") == ()
