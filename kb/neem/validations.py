"""Validations of learned models: the signed act that marks a model validated, and its status.

A learned model (a tactile detector) is identified by its digest, the hex SHA-256 its verdicts
carry as `tracebot:modelDigest`. A lab validates it on its own recordings
(`tracekb tactile validate` writes the report, `format` `REPORT_FORMAT`) and a signer marks it
validated with `POST /models/{digest}/validation`, re-authenticating with their password as for a
review signature. `validate` then journals, in one tell (actor: the API token's name; reason:
the signer's manifestation), a validation record:

| fact                                              | what                                   |
|---------------------------------------------------|----------------------------------------|
| `has_type(M, tracebot:'ModelValidation')`         | M, minted per act                      |
| `triple(M, tracebot:modelDigest, "hex")`          | the model validated                    |
| `triple(M, tracebot:validationStatus, "validated")` | what `kb_validation.pl` reads in GMP mode |
| `triple(M, tracebot:validationReport, "sha256:hex")` | the report's digest (its canonical JSON) |
| `triple(M, tracebot:validatedBy, "printed name (id)")` | the signer                           |
| `triple(M, tracebot:validationAccuracy, 0.97)`, `tracebot:validationTrials` | the report's figures |
| `triple(M, tracebot:validationRecordingsDigest, "hex")` | the recordings validated on         |

and a `model_validated` journal entry whose detail is the JSON of the signer, the meaning and
the whole report, so the report itself is in the audit trail. A report whose recordings are
all simulated is refused: validation is on the lab's own recordings. `POST /tell` and
`POST /untell` refuse any query naming `validationStatus` (403 `permission_error`), so the
status changes only through the signed act.
"""

from __future__ import annotations

import hashlib
import json
import re
import uuid
from typing import TYPE_CHECKING, Any

from tracekb.kb import prolog_text

if TYPE_CHECKING:
    from tracekb.kb.engine.knowledge_base import KnowledgeBase

REPORT_FORMAT = "tracekb-model-validation"
TRACEBOT = "http://www.semanticweb.org/smile/ontologies/2022/2/TraceBot#"
VALIDATED = "validated"
_HEX = re.compile(r"[0-9a-f]{64}\Z")


def canonical(report: dict[str, Any]) -> bytes:
    """The report's canonical JSON bytes (sorted keys, no spaces): what its digest is over."""
    return json.dumps(report, sort_keys=True, separators=(",", ":"), ensure_ascii=False).encode()


def report_digest(report: dict[str, Any]) -> str:
    return hashlib.sha256(canonical(report)).hexdigest()


def reserved(query: str) -> str | None:
    """Why an ordinary tell or untell of `query` is refused: it names `tracebot:validationStatus`,
    which only the signed act writes (else a writer token could mark a model validated)."""
    if "validationStatus" in query:
        return ("a model's validation status is written only by the signed act POST /models/{digest}/validation "
                "(a signer re-authenticating), not by a tell")
    return None


def problem(digest: str, report: Any) -> str | None:
    """Why `report` cannot validate the model `digest`, or None."""
    if not _HEX.match(digest):
        return f"a model digest is 64 lowercase hex digits, not {digest[:80]!r}"
    if not isinstance(report, dict) or report.get("format") != REPORT_FORMAT:
        return f"the report is not a validation report (format {REPORT_FORMAT!r}; tracekb tactile validate writes one)"
    if report.get("model_digest") != digest:
        return (f"the report validates model {str(report.get('model_digest'))[:80]!r}, the path names {digest}: "
                "a validation is bound to the model it names")
    for key, kind in (("accuracy", (int, float)), ("trials", int), ("recordings", list), ("recordings_digest", str)):
        if not isinstance(report.get(key), kind) or isinstance(report.get(key), bool):
            return f"the report lacks {key!r}"
    if not report["recordings"] or report["trials"] < 1:
        return "the report covers no recorded trial"
    if all(isinstance(r, dict) and r.get("simulated") for r in report["recordings"]):
        return "the report's recordings are all simulated: a model is validated on the lab's own recordings"
    return None


def validate(kb: KnowledgeBase, digest: str, report: dict[str, Any], signer: str, printed_name: str,
             actor: str, role: str, reason: str | None = None) -> dict[str, Any]:
    """Journal the validation of model `digest` by `report`, signed by `signer` (module docstring).

    The caller has checked `problem(digest, report)` and re-authenticated the signer. Returns
    `{"validation", "model_digest", "report_digest", "signer", "printed_name", "tx", "record_tx"}`."""
    record = TRACEBOT + "ModelValidation_" + uuid.uuid4().hex
    rd = report_digest(report)
    who = f"{printed_name} ({signer})"
    m, s = prolog_text.atom(record), prolog_text.string
    facts = [f"has_type({m}, tracebot:'ModelValidation')",
             f"triple({m}, tracebot:modelDigest, {s(digest)})",
             f"triple({m}, tracebot:validationStatus, {s(VALIDATED)})",
             f"triple({m}, tracebot:validationReport, {s('sha256:' + rd)})",
             f"triple({m}, tracebot:validatedBy, {s(who)})",
             f"triple({m}, tracebot:validationAccuracy, {prolog_text.number(float(report['accuracy']))})",
             f"triple({m}, tracebot:validationTrials, {int(report['trials'])})",
             f"triple({m}, tracebot:validationRecordingsDigest, {s(str(report['recordings_digest']))})"]
    manifest = f"model {digest[:12]} validated, signed by {who}; report sha256:{rd}"
    told = kb.tell("kb_project([" + ", ".join(facts) + "])", manifest + (f"; {reason.strip()}" if reason and
                                                                          reason.strip() else ""), actor, role)
    detail = json.dumps({"meaning": "validated", "model_digest": digest, "report_digest": rd, "signer": signer,
                         "printed_name": printed_name, "validation": record, "report": report},
                        sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    record_tx = kb.record("model_validated", actor, detail, reason, role)
    return {"validation": record, "model_digest": digest, "report_digest": rd, "signer": signer,
            "printed_name": printed_name, "tx": told["tx"], "record_tx": record_tx}


def status(kb: KnowledgeBase, digests: list[str]) -> dict[str, dict[str, Any]]:
    """Each model digest's validation status now: `{"status": "validated" | "not validated",
    "by", "report", "accuracy"}` (the newest validation record when there are several)."""
    out: dict[str, dict[str, Any]] = {}
    for digest in dict.fromkeys(digests):
        d = prolog_text.string(digest)
        reply = kb.ask(f"triple(M, tracebot:modelDigest, {d}), triple(M, tracebot:validationStatus, S), "
                       "triple(M, tracebot:validatedBy, B), triple(M, tracebot:validationReport, R), "
                       "triple(M, tracebot:validationAccuracy, A)", limit=100)
        rows = [r for r in reply["solutions"] if _text(r.get("S")) == VALIDATED]
        if rows:
            r = rows[-1]
            out[digest] = {"status": VALIDATED, "by": _text(r["B"]), "report": _text(r["R"]), "accuracy": r["A"]}
        else:
            out[digest] = {"status": "not validated", "by": None, "report": None, "accuracy": None}
    return out


def _text(value: Any) -> str:
    """A string literal as the answers give it (a plain string, or `{"@value": ...}`)."""
    return value.get("@value", "") if isinstance(value, dict) else str(value)
