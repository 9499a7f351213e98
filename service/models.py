"""Request and reply bodies of the HTTP API (shared/spec/HTTP_API.md)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

Role = Literal["controller", "auditor", "admin"]


class _Body(BaseModel):
    model_config = ConfigDict(extra="forbid")


class TellRequest(_Body):
    query: str = Field(min_length=1, description="A kb_project (or kb_unproject) goal, with or without the wrapper.")
    reason: str | None = Field(default=None, description="Why the change is made; journaled.")


class AskRequest(_Body):
    query: str = Field(min_length=1, description="A kb_call goal, with or without the wrapper.")
    limit: int = Field(default=100, ge=0, le=100_000, description="At most this many distinct solutions.")
    as_of: float | str | None = Field(
        default=None, description="Answer as the knowledge base knew it then: Unix seconds or RFC 3339."
    )
    explain: bool = Field(default=False, description="Add the facts and missing atoms behind the truth value.")


class TokenRequest(_Body):
    name: str = Field(min_length=1, max_length=200)
    role: Role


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


class Health(BaseModel):
    status: Literal["ok"]


class ErrorDetail(BaseModel):
    type: str = Field(description="The kind of the error, e.g. syntax_error, existence_error.")
    message: str


class ErrorReply(BaseModel):
    error: ErrorDetail
