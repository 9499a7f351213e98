"""Signers and review signatures over HTTP (issue 18, item 2; Part 11 §11.50, §11.100, §11.200).

| method and path                  | roles          | does                                              |
|----------------------------------|----------------|---------------------------------------------------|
| `POST /signers`                  | admin          | a signer: id, printed name, password              |
| `GET /signers`                   | admin          | every signer, never a hash                        |
| `DELETE /signers/{id}`           | admin          | disables it for good (body: reason)               |
| `POST /signers/{id}/unlock`      | admin          | unlocks it after a lockout (body: reason)         |
| `POST /signers/{id}/password`    | auditor, admin | the signer changes their password (current, new)  |
| `POST /neems/{id}/sign`          | auditor, admin | a review signature, the signer re-authenticating  |
| `GET /neems/{id}/signatures`     | every role     | the signatures' manifestations and the record now |
| `POST /models/{digest}/validation` | auditor, admin | marks a learned model validated, the signer re-authenticating (`kb.neem.validations`) |

The API token names the program (journaled as actor); the signer id and password in the
body name the person, checked at every signature (`service.signers`).  A signing request
is bound to its record twice: its body names the episode (the same body sent to another
episode's path is refused before any password is checked, 400 `domain_error`), and the
signature entry binds the episode's IRI and the digest of its entries (`KnowledgeBase.sign_episode`);
`digest` in the body, when given, must be the record's digest now (409 otherwise).

A repeated signature (same signer, same meaning, same unchanged record) is idempotent: the
password is checked as always, then the existing signature comes back, 200, `"existing": true`,
and nothing is journaled.

What is journaled (actor the API token's name unless said otherwise; never a password):
`signer_created`, `signer_disabled`, `signer_unlocked`, `signer_password_changed` (with the
admin's reason); each wrong password for an existing signer, `signature_failure` with the count
(`signer 'ada' on POST /neems/E/sign: wrong password, 2 of 5 consecutive`; at most five per
signer before it locks), and `signer_locked` when the fifth locks it; attempts that cannot
count towards a lockout (an unknown signer id, a locked or disabled signer) take the bounded
path of failed logins (`service.auth_failures`, op `signature_failure`, actor `tracekb`, keyed by
the token's name: per minute the first per token at once, the rest in a `signature_failure_summary`).
"""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable
from typing import Any

from fastapi import APIRouter, Depends, Request
from fastapi.responses import JSONResponse

from tracekb.kb import KnowledgeBase
from tracekb.kb.errors import NotFound
from tracekb.kb.neem import episodes, signatures, validations

from .auth import Principal
from .auth_failures import AuthFailures
from .models import (
    ModelValidation,
    ModelValidationRequest,
    PasswordChange,
    Signature,
    SignatureList,
    SignerChange,
    SignerCreate,
    SignerInfo,
    SignerList,
    SignRequest,
    error_responses,
    request_body,
)
from .signers import Locked, SignerError, SignerStore

Runner = Callable[..., Awaitable[Any]]
Check = Callable[[Request], Awaitable[Principal]]
BodyOf = Callable[[Request, Any], Awaitable[Any]]

STATUS = {"signature_authentication_error": 403, "signer_disabled": 403, "signer_locked": 423,
          "existence_error": 404, "conflict_error": 409}
SIGN_ERRORS = error_responses({400: "Bad body, or the body names another episode than the path.",
                               403: "Role not allowed, or the signer id or password is wrong "
                                    "(signature_authentication_error), or the signer is disabled.",
                               404: "No such episode.", 409: "The record changed since the digest given.",
                               423: "The signer is locked after repeated failures; an admin unlocks it."})
VALIDATION_ERRORS = error_responses({400: "Bad body, or the report is not one of this model on recorded data.",
                                     403: "Role not allowed, or the signer id or password is wrong.",
                                     423: "The signer is locked after repeated failures."})
SIGNER_ERRORS = error_responses({400: "Bad body (id, printed name, password or reason).", 404: "No such signer.", 409: "The id is taken, or the signer is not in a "
                                                              "state this change applies to."})


def refused(status: int, type: str, message: str) -> JSONResponse:
    return JSONResponse({"error": {"type": type, "message": message}}, status_code=status)


def signer_error(exc: SignerError) -> JSONResponse:
    return refused(STATUS.get(exc.type, 400), exc.type, exc.message)


class Signing:
    """The signer store, the one-at-a-time signing lock and the bounded journal of failures
    that cannot count towards a lockout.  `start`/`close` belong to the app's lifespan."""

    def __init__(self, kb: KnowledgeBase, signers: SignerStore, run: Runner, *, window: float = 60.0) -> None:
        self.kb = kb
        self.signers = signers
        self.run = run
        # One signature at a time: a password check and the count of failures it leads to
        # cannot interleave with another attempt, nor a duplicate check with another signature.
        self.lock = asyncio.Lock()

        async def journal(op: str, detail: str) -> None:
            await run(kb.record, op, "tracekb", detail, role="system")

        self.uncounted = AuthFailures(journal, window=window, op="signature_failure")
        self._task: asyncio.Task[None] | None = None

    def start(self) -> None:
        async def close_windows() -> None:
            while True:
                left = self.uncounted.seconds_left()
                await asyncio.sleep(min(1.0, self.uncounted.window) if left is None else left + 0.01)
                try:
                    await self.uncounted.flush_due()
                except Exception:
                    pass  # logged by AuthFailures; the next window tries again

        self._task = asyncio.create_task(close_windows())

    async def close(self) -> None:
        if self._task is not None:
            self._task.cancel()
        await self.uncounted.close()

    async def authenticate(self, who: Principal, what: str, signer: str, password: str) -> tuple[str, str] | JSONResponse:
        """(signer id, printed name), or the refusal to send, journaled (module docstring)."""
        try:
            return await asyncio.to_thread(self.signers.authenticate, signer, password)
        except SignerError as exc:
            outcome = exc.outcome
            if outcome is not None and outcome.counted:
                await self.run(self.kb.record, "signature_failure", who.name,
                               f"signer {signer!r} on {what}: wrong password, {outcome.failures} of "
                               f"{self.signers.max_failures} consecutive", role=who.role)
                if outcome.locked_now:
                    await self.run(self.kb.record, "signer_locked", who.name,
                                   f"signer {signer!r} locked after {outcome.failures} consecutive failures "
                                   f"within {self.signers.window:.0f} s", role=who.role)
                    exc = Locked(f"signer {signer!r} is locked now after {outcome.failures} failed attempts; "
                                 "an admin must unlock it")
            else:
                await self.uncounted.failed(repr(who.name)[:100], what, f"{exc.type} {signer[:100]!r}")
            return signer_error(exc)


def router(kb: KnowledgeBase, signing: Signing, *, admin: Check, signer_role: Check, reader: Check,
           body_of: BodyOf) -> APIRouter:
    """The signer and signature routes (module docstring)."""
    api = APIRouter(tags=["signatures"])
    run, signers = signing.run, signing.signers

    # -- signers (admin) -----------------------------------------------------------------

    @api.get("/signers", response_model=SignerList, responses=SIGNER_ERRORS)
    async def list_signers(who: Principal = Depends(admin)) -> dict[str, Any]:
        return {"signers": signers.listing()}

    @api.post("/signers", response_model=SignerInfo, responses=SIGNER_ERRORS, openapi_extra=request_body(SignerCreate))
    async def create_signer(request: Request, who: Principal = Depends(admin)) -> Any:
        body: SignerCreate = await body_of(request, SignerCreate)
        try:
            await asyncio.to_thread(signers.create, body.signer, body.printed_name, body.password.get_secret_value())
        except SignerError as exc:
            return signer_error(exc)
        await run(kb.record, "signer_created", who.name, f"signer {body.signer!r}, printed name "
                  f"{body.printed_name.strip()!r}", reason=body.reason, role=who.role)
        return _info(signers, body.signer)

    @api.delete("/signers/{signer}", response_model=SignerInfo, responses=SIGNER_ERRORS,
                openapi_extra=request_body(SignerChange))
    async def disable_signer(signer: str, request: Request, who: Principal = Depends(admin)) -> Any:
        body: SignerChange = await body_of(request, SignerChange)
        try:
            signers.disable(signer)
        except SignerError as exc:
            return signer_error(exc)
        await run(kb.record, "signer_disabled", who.name, f"signer {signer!r}", reason=body.reason, role=who.role)
        return _info(signers, signer)

    @api.post("/signers/{signer}/unlock", response_model=SignerInfo, responses=SIGNER_ERRORS,
              openapi_extra=request_body(SignerChange))
    async def unlock_signer(signer: str, request: Request, who: Principal = Depends(admin)) -> Any:
        body: SignerChange = await body_of(request, SignerChange)
        async with signing.lock:
            try:
                failures = signers.unlock(signer)
            except SignerError as exc:
                return signer_error(exc)
        await run(kb.record, "signer_unlocked", who.name, f"signer {signer!r}, locked after {failures} failures",
                  reason=body.reason, role=who.role)
        return _info(signers, signer)

    @api.post("/signers/{signer}/password", response_model=SignerInfo, responses=SIGN_ERRORS,
              openapi_extra=request_body(PasswordChange))
    async def change_password(signer: str, request: Request, who: Principal = Depends(signer_role)) -> Any:
        body: PasswordChange = await body_of(request, PasswordChange)
        async with signing.lock:
            checked = await signing.authenticate(who, f"{request.method} {request.url.path}", signer,
                                                 body.password.get_secret_value())
            if isinstance(checked, JSONResponse):
                return checked
            try:
                await asyncio.to_thread(signers.set_password, signer, body.password.get_secret_value(),
                                        body.new_password.get_secret_value())
            except SignerError as exc:
                return signer_error(exc)
        await run(kb.record, "signer_password_changed", who.name, f"signer {signer!r}", role=who.role)
        return _info(signers, signer)

    # -- signatures -------------------------------------------------------------------------

    @api.get("/neems/{id}/signatures", response_model=SignatureList,
             responses=error_responses({404: "No such episode."}))
    async def list_signatures(id: str, who: Principal = Depends(reader)) -> Any:
        def read() -> dict[str, Any]:
            data = episodes.facts(kb, episodes.resolve(kb, id))
            now = None if kb.data_dir is None else signatures.record(kb, data)
            return {"episode": data.iri, "record": now and {"entries": now["entries"], "digest": now["digest"]},
                    "signatures": signatures.manifestations(kb, data.iri)}

        try:
            return await run(read)
        except NotFound as exc:
            return refused(404, "existence_error", exc.message)

    @api.post("/neems/{id}/sign", response_model=Signature, responses=SIGN_ERRORS,
              openapi_extra=request_body(SignRequest))
    async def sign(id: str, request: Request, who: Principal = Depends(signer_role)) -> Any:
        body: SignRequest = await body_of(request, SignRequest)
        if body.episode != id and episodes.local_name(body.episode) != id:
            return refused(400, "domain_error", f"the body signs episode {body.episode!r}, the path is {id!r}: a "
                                                "signature request is bound to the record it names")
        async with signing.lock:
            checked = await signing.authenticate(who, f"{request.method} {request.url.path}", body.signer,
                                                 body.password.get_secret_value())
            if isinstance(checked, JSONResponse):
                return checked
            signer, printed_name = checked

            def sign_it() -> dict[str, Any] | JSONResponse:
                data = episodes.facts(kb, episodes.resolve(kb, id))
                if ":" in body.episode and body.episode != data.iri:
                    return refused(400, "domain_error", f"the body signs {body.episode}, the path's episode is "
                                                        f"{data.iri}")
                now = signatures.record(kb, data)
                existing = signatures.duplicate(kb.signatures(data.iri), signer, body.meaning, now["seqs"])
                if existing is not None:
                    return _reply(existing, True)
                if body.digest is not None and body.digest != now["digest"]:
                    return refused(409, "conflict_error", "the record changed since it was reviewed: its digest is "
                                                          f"{now['digest']}, not {body.digest}")
                nodes = [data.iri, *(n for n in data.nodes if n != data.iri)]
                made = kb.sign_episode(data.iri, body.meaning, who.name, who.role, now["seqs"], nodes,
                                       {"signer": signer, "printed_name": printed_name})
                return _reply({**made, "valid": True, "problem": None}, False)

            try:
                return await run(sign_it)
            except NotFound as exc:
                return refused(404, "existence_error", exc.message)

    @api.post("/models/{digest}/validation", response_model=ModelValidation, responses=VALIDATION_ERRORS,
              openapi_extra=request_body(ModelValidationRequest))
    async def validate_model(digest: str, request: Request, who: Principal = Depends(signer_role)) -> Any:
        body: ModelValidationRequest = await body_of(request, ModelValidationRequest)
        wrong = validations.problem(digest, body.report)
        if wrong is not None:  # before any password is checked, as a signature bound to another record
            return refused(400, "domain_error", wrong)
        async with signing.lock:
            checked = await signing.authenticate(who, f"{request.method} {request.url.path}", body.signer,
                                                 body.password.get_secret_value())
            if isinstance(checked, JSONResponse):
                return checked
            signer, printed_name = checked
            return await run(validations.validate, kb, digest, body.report, signer, printed_name, who.name,
                             who.role, body.reason)

    return api


def _reply(sig: dict[str, Any], existing: bool) -> dict[str, Any]:
    """A signature as `POST /neems/{id}/sign` answers: the manifestation, and the fields it always had."""
    return {**signatures.manifestation(sig), "utc": sig["utc"], "name": sig["name"], "episode": sig["episode"],
            "seqs": sig["seqs"], "existing": existing}


def _info(signers: SignerStore, signer: str) -> dict[str, Any]:
    return next(s for s in signers.listing() if s["signer"] == signer)

