"""The client side installs alone: a fresh venv with only tracekb-client, on a PATH that has
no SWI-Prolog and no C compiler, records a traced episode against a running server."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import venv
from collections.abc import Iterator
from pathlib import Path

import pytest
from server import Server

from tracekb.client import KBClient

ROOT = Path(__file__).resolve().parents[1]
ADMIN = "client-install-admin-secret"

ROBOT = """
import json, sys
from tracekb.client import KBClient, soma

with KBClient(sys.argv[1], sys.argv[2], outbox=sys.argv[3]) as kb:
    with kb.episode("installed-alone") as ep:
        @ep.traceable(task=soma.Grasping, participants=["canister_1"])
        def grasp(obj, force=3.0):
            return "held"

        grasp("canister_1")
        ep.verify("canister_grasped", True, score=0.9, participants=["canister_1"])
    print(json.dumps({"episode": ep.iri.local_name, "pending": kb.pending()}))
"""


@pytest.fixture(scope="module")
def client_venv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A venv with `pip install client/` only, built with neither swipl nor a compiler reachable."""
    home = tmp_path_factory.mktemp("client-venv")
    venv.create(home / "venv", with_pip=True)
    python = home / "venv" / "bin" / "python"
    bare = {"PATH": str(python.parent), "HOME": str(home), "CC": "false", "CXX": "false",
            "PIP_DISABLE_PIP_VERSION_CHECK": "1", "PIP_NO_INPUT": "1"}
    bare.update({k: v for k, v in os.environ.items() if k.startswith("PIP_") or k == "SSL_CERT_FILE"})
    installed = subprocess.run([str(python), "-m", "pip", "install", "-q", str(ROOT / "client")],
                               env=bare, capture_output=True, text=True, timeout=600)
    assert installed.returncode == 0, installed.stderr
    return python


def run_in(python: Path, code: str, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(python), "-c", code, *args], capture_output=True, text=True, timeout=120,
                          cwd=python.parents[2], env={"PATH": str(python.parent), "HOME": str(python.parents[2])})


def test_only_the_client_and_its_three_dependencies_are_installed(client_venv: Path) -> None:
    listed = subprocess.run([str(client_venv), "-m", "pip", "list", "--format", "json"],
                            capture_output=True, text=True, timeout=120)
    names = {p["name"].lower() for p in json.loads(listed.stdout)}
    assert "tracekb-client" in names and "httpx" in names
    assert not names & {"tracekb", "pyswip", "rdflib", "fastapi", "numpy", "scipy", "trimesh", "cryptography"}


def test_the_engine_is_missing_and_nothing_else(client_venv: Path) -> None:
    probe = run_in(client_venv, """
import importlib, pkgutil, tracekb.client
names = [m.name for m in pkgutil.walk_packages(tracekb.client.__path__, "tracekb.client.")
         if not m.name.startswith(("tracekb.client.tactile", "tracekb.client.vision"))]
for name in names:
    importlib.import_module(name)
try:
    import tracekb.kb
except ModuleNotFoundError as exc:
    print("engine missing:", exc.name)
print(len(names), "modules")
""")
    assert probe.returncode == 0, probe.stderr
    assert "engine missing: tracekb.kb" in probe.stdout
    assert int(probe.stdout.split()[-2]) >= 10


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    data = tmp_path_factory.mktemp("client-install-data")
    with Server("--data", str(data / "data"), admin=ADMIN) as srv:
        yield srv


def test_a_client_only_install_records_a_traced_episode(client_venv: Path, server: Server, tmp_path: Path) -> None:
    with KBClient(server.url, ADMIN) as admin:
        token = admin.create_token("robot-installed-alone", "controller").token
    ran = run_in(client_venv, ROBOT, server.url, token, str(tmp_path / "outbox.sqlite"))
    assert ran.returncode == 0, ran.stderr
    result = json.loads(ran.stdout)
    assert result["pending"] == 0
    with KBClient(server.url, ADMIN) as admin:
        listed = {n["id"]: n for n in admin.neems()}
        neem = listed[result["episode"]]
        assert neem["label"] == "installed-alone"
        assert (neem["actions"], neem["verifications"], neem["verifications_passed"], neem["verifications_failed"]) \
            == (2, 1, 1, 0)
        tree = admin.neem(result["episode"])
    (grasp,) = [c for c in tree["children"] if c["inputs"]]
    assert grasp["state"] == "succeeded" and grasp["inputs"] == {"obj": "canister_1", "force": 3.0}
    assert grasp["tasks"][0]["types"][-1] == "http://www.ease-crc.org/ont/SOMA.owl#Grasping"


def test_the_server_is_not_reachable_through_the_old_top_level_names() -> None:
    """Run from outside the checkout, `import kb` fails after make while `import tracekb.kb` works."""
    code = ("import importlib.util as u; "
            "print([n for n in ('kb', 'client', 'service', 'bench', 'tracekb_ros') if u.find_spec(n)], "
            "u.find_spec('tracekb.kb') is not None, u.find_spec('tracekb.client') is not None)")
    ran = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd="/")
    assert ran.returncode == 0, ran.stderr
    assert ran.stdout.split() == ["[]", "True", "True"]


def test_the_client_install_has_the_repl_over_http(client_venv: Path) -> None:
    repl = client_venv.with_name("tracekb-repl")
    env = {"PATH": str(client_venv.parent), "HOME": str(client_venv.parents[2])}
    helped = subprocess.run([str(repl), "--help"], capture_output=True, text=True, timeout=120, env=env)
    assert helped.returncode == 0 and "--url" in helped.stdout
    refused = subprocess.run([str(repl), "--url", "http://127.0.0.1:9"], capture_output=True, text=True,
                             timeout=120, env=env)
    assert refused.returncode == 2 and refused.stderr.strip() == "tracekb-repl: needs --token (or TRACEKB_TOKEN)"
