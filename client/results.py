"""Typed replies of the HTTP API (values decoded with `values.from_json`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .values import from_json


@dataclass(frozen=True)
class TellResult:
    """Reply of `/tell` and `/untell`: `bindings` are the variables the projection bound."""

    ok: bool
    tx: int
    bindings: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_json(cls, body: dict[str, Any]) -> TellResult:
        bindings = body.get("bindings") or {}
        return cls(bool(body["ok"]), int(body["tx"]), {k: from_json(v) for k, v in bindings.items()})


@dataclass(frozen=True)
class AskResult:
    """Reply of `/ask`: `truth` is `"true"`, `"false"` or `"unknown"`.

    Deliberately not usable as a bool: `unknown` is neither.
    """

    truth: str
    solutions: list[dict[str, Any]] = field(default_factory=list)
    explanation: dict[str, Any] | None = None

    @classmethod
    def from_json(cls, body: dict[str, Any]) -> AskResult:
        solutions = [{k: from_json(v) for k, v in s.items()} for s in body.get("solutions") or []]
        return cls(str(body["truth"]), solutions, body.get("explanation"))

    @property
    def is_true(self) -> bool:
        return self.truth == "true"

    @property
    def is_false(self) -> bool:
        return self.truth == "false"

    @property
    def is_unknown(self) -> bool:
        return self.truth == "unknown"

    def __bool__(self) -> bool:
        raise TypeError("an AskResult is three-valued; test .is_true, .is_false or .is_unknown")

    def values(self, var: str) -> list[Any]:
        """The values of `var` over all solutions, in order."""
        return [s[var] for s in self.solutions if var in s]


@dataclass(frozen=True)
class TokenResult:
    """Reply of `POST /tokens` and `POST /tokens/{name}/rotate`: the secret, shown only here.
    `expires` is RFC 3339 UTC, None for never."""

    token: str
    name: str
    role: str
    expires: str | None = None

    @classmethod
    def from_json(cls, body: dict[str, Any]) -> TokenResult:
        return cls(str(body["token"]), str(body["name"]), str(body["role"]), body.get("expires"))


@dataclass(frozen=True)
class TokenInfo:
    """One token of `GET /tokens` (never its secret); times are RFC 3339 UTC or None.
    `state` is `active`, `expired` or `revoked`; `environment` marks the TRACEKB_ADMIN_TOKEN admin."""

    name: str
    role: str
    state: str
    created: str | None
    expires: str | None
    last_used: str | None
    revoked: str | None
    environment: bool

    @classmethod
    def from_json(cls, body: dict[str, Any]) -> TokenInfo:
        return cls(str(body["name"]), str(body["role"]), str(body["state"]), body.get("created"),
                   body.get("expires"), body.get("last_used"), body.get("revoked"), bool(body.get("environment")))


@dataclass(frozen=True)
class SignerInfo:
    """One signer of `GET /signers` (never a password or its hash); times are RFC 3339 UTC or None.
    `state` is `active`, `locked` or `disabled`; `failures` counts consecutive failed signing attempts."""

    signer: str
    printed_name: str
    state: str
    created: str
    password_changed: str
    failures: int
    locked: str | None
    disabled: str | None

    @classmethod
    def from_json(cls, body: dict[str, Any]) -> SignerInfo:
        return cls(str(body["signer"]), str(body["printed_name"]), str(body["state"]), str(body["created"]),
                   str(body["password_changed"]), int(body["failures"]), body.get("locked"), body.get("disabled"))
