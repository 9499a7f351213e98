"""Request and reply bodies of the HTTP API (shared/spec/HTTP_API.md)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, SecretStr

from tracekb.client.values import from_json

from .auth import Role


class _Body(BaseModel):
    model_config = ConfigDict(extra="forbid")


class TellRequest(_Body):
    query: str = Field(min_length=1, description="A kb_project (or kb_unproject) goal, with or without the wrapper.")
    reason: str | None = Field(default=None, description="Why the change is made; journaled.")


class AskRequest(_Body):
    query: str = Field(min_length=1, description="A kb_call goal, with or without the wrapper.")
    limit: int = Field(default=100, ge=0, le=100_000, description="At most this many distinct solutions.")
    as_of: float | str | None = Field(
        default=None, description="Answer as the knowledge base knew it then: Unix seconds or an RFC 3339 time "
                                  "with its UTC offset (one without is refused: 400 domain_error)."
    )
    explain: bool | Literal["all"] = Field(
        default=False, description='Add why: true, the facts and the decisive missing atoms behind the truth value '
                                   '(QUERY_LANGUAGE.md section 5); "all", every missing atom of every rule body.'
    )
    min_tx: int | None = Field(
        default=None, ge=0, strict=True,
        description="Read your writes: answer only once transaction min_tx (a tell's `tx`) is applied.  A replica "
                    "waits for it within the ask's time limit, else 503 replica_behind; the primary refuses one "
                    "it has not committed (400 domain_error).")
    bindings: dict[str, Any] | None = Field(
        default=None, description="Values for some of the query's variables, by name, in the JSON value encoding "
                                  '({"@id": iri}, strings, numbers, booleans, {"@value", "@type"}, arrays): bound '
                                  "as data, never as query text, and left out of the solutions. The query text is "
                                  "compiled once and kept, so one text asked with many bindings is a prepared query."
    )

    def binding_values(self) -> dict[str, Any] | None:
        """The bindings as Python values (`tracekb.client.values.from_json`)."""
        return None if self.bindings is None else {name: from_json(v) for name, v in self.bindings.items()}


MAX_EXPIRES_IN = 10 * 366 * 86400  # ten years; "never" is leaving expires_in out


class TokenRequest(_Body):
    name: str = Field(min_length=1, max_length=200)
    role: Role
    expires_in: int | None = Field(default=None, ge=1, le=MAX_EXPIRES_IN, strict=True,
                                   description="Seconds from now until the token expires; none: it does not.")
    reason: str | None = Field(default=None, max_length=10_000, description="Why the token is made; journaled.")


class RevokeRequest(_Body):
    reason: str = Field(min_length=1, max_length=10_000, description="Why the token is revoked; journaled.")


class RotateRequest(_Body):
    expires_in: int | None = Field(default=None, ge=1, le=MAX_EXPIRES_IN, strict=True,
                                   description="Seconds from now until the new secret expires; none: as before.")
    reason: str | None = Field(default=None, max_length=10_000, description="Why the secret is replaced; journaled.")


class TellReply(BaseModel):
    ok: bool
    tx: int
    bindings: dict[str, Any]


class AskReply(BaseModel):
    truth: Literal["true", "false", "unknown"]
    solutions: list[dict[str, Any]]
    explanation: dict[str, Any] | None = None


class TokenReply(BaseModel):
    token: str
    name: str
    role: Role
    expires: str | None = Field(default=None, description="RFC 3339 UTC; null: never.")


class TokenInfo(BaseModel):
    name: str
    role: Role
    state: Literal["active", "expired", "revoked"]
    created: str | None = Field(description="RFC 3339 UTC; null for a token made before issue 18.")
    expires: str | None = Field(description="RFC 3339 UTC; null: never.")
    last_used: str | None = Field(description="RFC 3339 UTC, to within a minute (kept in memory, written "
                                              "every minute and at shutdown); null: never used.")
    revoked: str | None = Field(description="RFC 3339 UTC; null: not revoked.")
    environment: bool = Field(description="The TRACEKB_ADMIN_TOKEN admin, which HTTP cannot revoke or rotate.")


class TokenList(BaseModel):
    tokens: list[TokenInfo]


class TokenRevoked(BaseModel):
    name: str
    revoked: str = Field(description="RFC 3339 UTC.")


class Health(BaseModel):
    status: Literal["ok"]
    gmp: bool = Field(description="Whether the service runs with --gmp; the client's traced actions then refuse "
                                  "a class the loaded ontology does not define.")
    replayed_at_start: int | None = Field(default=None, description="A replica: the journal entries its start "
                                                                    "replayed after its snapshot cache (all "
                                                                    "without one).")
    # A replica's only (tracekb serve --replica-of):
    replica_of: str | None = Field(default=None, description="A replica: the primary's database, password redacted.")
    position: int | None = Field(default=None, description="A replica: the last transaction it has applied.")
    lag_entries: int | None = Field(default=None, description="A replica: transactions committed, not yet applied.")
    lag_seconds: float | None = Field(default=None, description="A replica: seconds since the oldest of them "
                                                                "was committed (0 when none).")
    listening: bool | None = Field(default=None, description="A replica: whether the primary's notifications wake "
                                                             "it (else it polls every --follow-interval).")


class ErrorDetail(BaseModel):
    type: str = Field(description="The kind of the error, e.g. syntax_error, existence_error.")
    message: str


class ErrorReply(BaseModel):
    error: ErrorDetail


# -- NEEMs and evidence (service/neems.py) -------------------------------------------------


class NeemCreate(_Body):
    name: str = Field(min_length=1, max_length=500, description="The episode's label (rdfs:label).")
    begin: float | None = Field(default=None, strict=True, ge=0, le=253402300799,
                                description="Unix seconds (up to year 9999); default now.")


class NeemCreated(BaseModel):
    id: str = Field(description="The local name of the episode's IRI; the {id} of the other /neems paths.")
    iri: str
    tx: int


class NeemEnd(_Body):
    end: float | None = Field(default=None, strict=True, ge=0, le=253402300799,
                              description="Unix seconds (up to year 9999); default now.")
    exception: str | None = Field(default=None, max_length=10_000, description="What ended the episode, if it failed.")


class NeemEnded(BaseModel):
    tx: int
    checkpoint: dict[str, Any] | None = Field(description="The checkpoint signed at the end ({size, root, note}); null in memory.")


EpisodeState = Literal["succeeded", "failed", "running"]
EPISODE_STATE = ("The episode's execution state (kb/neem/outcomes.py): running without an end, failed with an "
                 "exception or a failed action, else succeeded.")


class NeemSummary(BaseModel):
    id: str
    iri: str
    label: Any = None
    begin: float | None
    end: float | None
    state: EpisodeState = Field(description=EPISODE_STATE)
    status: EpisodeState = Field(description="The same word as state (its older name).")
    exception: Any = None
    actions: int
    succeeded: int
    failed: int
    verifications: int
    verifications_passed: int
    verifications_failed: int


class NeemList(BaseModel):
    neems: list[NeemSummary]


class NeemTask(BaseModel):
    iri: str
    types: list[str]


class NeemParticipant(BaseModel):
    iri: str
    types: list[str]
    roles: list[str]


class NeemVerification(BaseModel):
    result: Any = Field(description="tracebot:hasVerificationResult as told (usually a boolean).")
    verdict: Literal["passed", "failed", "undecided"] = Field(
        description="The result in words: passed (true), failed (false), undecided (no boolean result).")
    score: Any = None
    evidence: list[Any] = Field(description='tracebot:hasEvidence values; blobs as "sha256:<hex>".')


class NeemNode(BaseModel):
    id: str
    iri: str
    label: Any = None
    types: list[str]
    tasks: list[NeemTask]
    participants: list[NeemParticipant]
    performed_by: list[str]
    begin: float | None
    end: float | None
    state: str = Field(description="The execution state (kb/neem/outcomes.py): succeeded, failed, cancelled, "
                                   "paused, pending, running (SOMA's Active, or no end yet) or unknown (ended, "
                                   "no state told). A verification action that ran has succeeded, whatever its verdict.")
    exception: Any = None
    inputs: dict[str, Any]
    outputs: dict[str, Any]
    verification: NeemVerification | None
    children: list[NeemNode]


class Neem(NeemNode):
    state: EpisodeState = Field(description=EPISODE_STATE)  # type: ignore[assignment]
    status: EpisodeState = Field(description="The same word as state (its older name).")
    actions: int
    succeeded: int
    failed: int
    verifications: int
    verifications_passed: int
    verifications_failed: int
    signatures: list[Manifestation] = Field(default_factory=list,
                                            description="Its review signatures (made by as_of, when given).")


class BlobStored(BaseModel):
    sha256: str
    size: int
    media_type: str
    reference: str = Field(description='How a verification links it: triple(A, tracebot:hasEvidence, "sha256:<hex>").')


class NeemImported(BaseModel):
    id: str
    iri: str
    facts: int
    tx: int | None
    audit: dict[str, Any] | None = Field(
        description='The check of the archive\'s audit bundle, {"verified": true, "entries": n}; null without one.')


class SignRequest(_Body):
    meaning: Literal["reviewed", "approved"]
    episode: str = Field(min_length=1, max_length=2000,
                         description="The episode signed: its id (as in the path) or IRI. It binds the request "
                                     "to its record: the same body sent for another episode is refused (400).")
    signer: str = Field(min_length=1, max_length=100, description="The signer's id (POST /signers).")
    password: SecretStr = Field(description="The signer's password, checked at each signature; never stored or logged.")
    digest: str | None = Field(default=None, pattern=r"^[0-9a-f]{64}$",
                               description="The record as reviewed (GET /neems/{id}/signatures: record.digest); "
                                           "when given and the record changed since, 409 conflict_error.")


class ModelValidationRequest(_Body):
    signer: str = Field(min_length=1, max_length=100, description="The signer's id (POST /signers).")
    password: SecretStr = Field(description="The signer's password, checked at each act; never stored or logged.")
    report: dict[str, Any] = Field(description="The validation report `tracekb tactile validate` wrote (its JSON); "
                                               "its `model_digest` must be the path's.")
    reason: str | None = Field(default=None, max_length=2000, description="Journaled with the act.")


class ModelValidation(BaseModel):
    """A model marked validated (issue 19): the validation record and its journal entries."""

    validation: str = Field(description="The validation record's IRI.")
    model_digest: str
    report_digest: str = Field(description="Hex SHA-256 of the report's canonical JSON.")
    signer: str
    printed_name: str
    tx: int = Field(description="The journal entry of the record's facts.")
    record_tx: int = Field(description="The `model_validated` journal entry holding the whole report.")


class Manifestation(BaseModel):
    """A review signature as every view of the signed record shows it (Part 11 §11.50)."""

    tx: int = Field(description="The signature's journal entry.")
    signed: str = Field(description="When it was signed, RFC 3339 UTC.")
    printed_name: str | None = Field(description="The signer's printed name; null before issue 18 (no signer).")
    signer: str | None
    meaning: str
    program: str = Field(description="The API token's name: the program the signer used.")
    role: str
    digest: str = Field(description="Hex SHA-256 of the signed entries' leaf hashes.")
    entries: int
    valid: bool = Field(description="The digest still matches the signed entries, and they concern the episode.")
    problem: str | None
    text: str = Field(description="The manifestation in one line: printed name (signer), meaning, time.")


class Signature(Manifestation):
    model_config = ConfigDict(extra="allow")
    utc: str = Field(description="The same as signed.")
    name: str = Field(description="The API token's name (as program).")
    episode: str
    existing: bool = Field(description="True: the same signer had signed this unchanged record with this "
                                       "meaning already; this is that signature, nothing was journaled.")


class SignatureList(BaseModel):
    episode: str
    record: dict[str, Any] | None = Field(description='What a signature would cover now: {"entries", "digest"}; '
                                                      "null in memory.")
    signatures: list[Manifestation]


class SignerCreate(_Body):
    signer: str = Field(min_length=1, max_length=100, pattern=r"^[A-Za-z0-9][A-Za-z0-9_.@\-]*$",
                        description="The signer's id, unique forever.")
    printed_name: str = Field(min_length=1, max_length=200, description="Shown with every signature.")
    password: SecretStr = Field(description="8 to 1024 characters; kept only as an Argon2id hash.")
    reason: str | None = Field(default=None, max_length=10_000, description="Why; journaled.")


class SignerChange(_Body):
    reason: str = Field(min_length=1, max_length=10_000, description="Why; journaled.")


class PasswordChange(_Body):
    password: SecretStr = Field(description="The current password.")
    new_password: SecretStr = Field(description="8 to 1024 characters.")


class SignerInfo(BaseModel):
    signer: str
    printed_name: str
    state: Literal["active", "locked", "disabled"]
    created: str
    password_changed: str
    failures: int = Field(description="Consecutive failed signing attempts now.")
    locked: str | None
    disabled: str | None


class SignerList(BaseModel):
    signers: list[SignerInfo]


def error_responses(extra: dict[int, str]) -> dict[int | str, dict[str, Any]]:
    """OpenAPI `responses` for the error replies: 401, 403 and 413, plus `extra` (status: description)."""
    common = {401: "Missing or unknown token.", 403: "The token's role may not do this.",
              413: "The body is larger than the configured limit.", **extra}
    return {status: {"model": ErrorReply, "description": text} for status, text in sorted(common.items())}


def request_body(model: type[BaseModel]) -> dict[str, Any]:
    """OpenAPI `openapi_extra` documenting `model` as the JSON body of an endpoint that reads
    and validates its body itself, after authorizing the caller."""
    schema = model.model_json_schema()
    return {"requestBody": {"required": True, "content": {"application/json": {"schema": schema}}}}


Neem.model_rebuild()  # its signatures' model comes after it
