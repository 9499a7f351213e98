"""The OpenAPI schema checked against the running app with schemathesis.

`st run` calls every operation with generated bodies, valid and invalid, and
undeclared methods: the service must never answer 5xx, every reply must match
the documented status codes and bodies, and 405 replies name the allowed
methods.  One check is left out: a query is free text, so a body the schema
accepts can still be a query Prolog refuses with 400 (syntax_error,
existence_error...), which is the contract, not a defect.
"""

from __future__ import annotations

import secrets
import subprocess
import sys
from pathlib import Path

from server import start

ST = Path(sys.executable).with_name("st")


def test_the_running_service_follows_its_openapi_schema(tmp_path: Path) -> None:
    admin = secrets.token_urlsafe(16)
    srv = start("--memory", "--time-limit", "0.5", admin=admin)
    try:
        run = subprocess.run(
            [str(ST), "run", srv.url + "/openapi.json", "-H", f"Authorization: Bearer {admin}",
             "--max-examples", "30", "--seed", "1", "--exclude-checks", "positive_data_acceptance"],
            capture_output=True, text=True, timeout=300, cwd=tmp_path)
    finally:
        srv.stop()
    assert run.returncode == 0, run.stdout[-4000:]
    # issue 18 added GET /tokens, DELETE /tokens/{name}, rotate; then GET and POST /signers,
    # DELETE /signers/{signer}, unlock, password and GET /neems/{id}/signatures; issue 19
    # POST /models/{digest}/validation
    assert "Tested: 26" in run.stdout
