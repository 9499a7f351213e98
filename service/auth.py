"""Bearer tokens and roles, and their lifecycle (issue 18).

Tokens are random (`tkb_` and `secrets.token_urlsafe(32)`; the prefix keeps a
token from starting with `-`, which a command line would take for an option,
and lets secret scanners spot one).  Only their SHA-256 is kept,
in `<data>/tokens.json` (mode 0600) or in memory.  Authentication compares the
presented token's digest with every stored digest in constant time, so the
time taken does not depend on which token matched.

A token's name is what the journal records as the actor of everything done with
it, so names are unique: a second token with a taken name is refused
(`NameTaken`), and the name of the TRACEKB_ADMIN_TOKEN admin is reserved.  A
revoked token keeps its name for the same reason: its record stays, marked revoked,
and the name is never given again.

Lifecycle: a token may expire (`expires`, Unix seconds, set at creation or rotation),
be revoked, or be rotated (a new secret for the same name and role; the old secret
is refused at once, no grace period).  Presenting a revoked, expired or rotated-away
secret raises `Refused` with the reason, instead of the None of an unknown token.
When each token was last used is kept in memory and written by `flush_usage`, which
the service calls every minute and at shutdown, never per request: an fsync per
request would cost more than the request.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import logging
import secrets
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, Literal, get_args

from tracekb.kb.files import write_durably
from tracekb.kb.trail.journal import rfc3339

log = logging.getLogger("tracekb.service")

#: Who may do what: controllers tell and ask, auditors ask and sign reviews, admins do both
#: and manage tokens.  The one definition; the API models and the routes use these names.
Role = Literal["controller", "auditor", "admin"]
ROLES: tuple[Role, ...] = get_args(Role)
WRITERS: tuple[Role, ...] = ("controller", "admin")
READERS: tuple[Role, ...] = ROLES
TOKEN_PREFIX = "tkb_"
ENV_ADMIN_NAME = "admin (TRACEKB_ADMIN_TOKEN)"


class NameTaken(ValueError):
    """A token with this name exists already (or the name is reserved)."""

    def __init__(self, name: str) -> None:
        super().__init__(f"a token named {name!r} exists already; each program needs a name of its own, "
                         "so that the journal tells them apart")
        self.name = name


class NoSuchToken(LookupError):
    """No token has this name."""

    def __init__(self, name: str) -> None:
        super().__init__(f"no token is named {name!r}")
        self.name = name


class NotChangeable(ValueError):
    """The token cannot be changed: it is revoked."""


class FromEnvironment(NotChangeable):
    """The token is the TRACEKB_ADMIN_TOKEN admin, which only the service's environment withdraws."""


class Refused(Exception):
    """A known secret that no longer authenticates; `type` is `token_revoked`, `token_expired`
    or `token_rotated`, `name` the token's name."""

    def __init__(self, type: str, name: str, message: str) -> None:
        super().__init__(message)
        self.type = type
        self.name = name
        self.message = message


@dataclass(frozen=True)
class Principal:
    """Who made a request."""

    name: str
    role: str


@dataclass(frozen=True)
class _TokenRecord:
    name: str
    role: str
    sha256: str
    created: float | None = None  # None: stored before issue 18
    expires: float | None = None
    revoked: float | None = None
    retired: tuple[str, ...] = ()  # digests of the secrets rotation replaced
    last_used: float | None = None  # as last flushed; newer uses are in TokenStore._used

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> _TokenRecord:
        return cls(**{**data, "retired": tuple(data.get("retired", ()))})


def digest(token: str) -> str:
    return hashlib.sha256(token.encode("utf-8")).hexdigest()


def write_private(path: Path, text: str) -> None:
    """Writes text to path with mode 0600, atomically."""
    write_durably(path, text.encode("utf-8"), mode=0o600)


def _time(seconds: float | None) -> str | None:
    return None if seconds is None else rfc3339(seconds)


def new_secret() -> str:
    return TOKEN_PREFIX + secrets.token_urlsafe(32)


def _signature(path: Path) -> tuple[int, int, int]:
    """What tells a replaced or rewritten file from the one read: inode, size, modification time."""
    stat = path.stat()
    return stat.st_ino, stat.st_size, stat.st_mtime_ns


class TokenStore:
    """The known tokens; persistent when given a path.  `clock` (Unix seconds) decides expiry."""

    def __init__(self, path: Path | None = None, clock: Callable[[], float] = time.time) -> None:
        self._path = path
        self._clock = clock
        self._lock = threading.Lock()
        self._records: list[_TokenRecord] = []
        self._used: dict[str, float] = {}  # name -> last use not yet written
        self._read_as: tuple[int, int, int] | None = None  # the file's (inode, size, mtime) when read
        if path is not None and path.is_file():
            self._read_as = _signature(path)
            self._records = [_TokenRecord.from_json(r) for r in json.loads(path.read_text())]
        names = [r.name for r in self._records]
        for name in sorted({n for n in names if names.count(n) > 1}):
            # Stored before names had to be unique; what those tokens did cannot be told apart.
            log.warning("%d tokens share the name %r in %s; their journal entries cannot be told apart",
                        names.count(name), name, path)

    def __len__(self) -> int:
        return len(self._records)

    def reload(self) -> bool:
        """Reads the token file again if it was replaced or changed since it was read: a read
        replica's copy of its primary's, copied again after a token was revoked or rotated
        there, is in effect from then on.  The TRACEKB_ADMIN_TOKEN admin stays.  Whether it
        read it; a file that cannot be read or parsed (a copy still being written) changes
        nothing, and is read at a later call."""
        if self._path is None:
            return False
        try:
            signature = _signature(self._path)
            if signature == self._read_as:
                return False
            records = [_TokenRecord.from_json(r) for r in json.loads(self._path.read_text())]
        except (OSError, ValueError, TypeError, KeyError) as exc:
            log.debug("tokens: %s not read again yet: %s", self._path, exc)
            return False
        with self._lock:
            self._records = [*records, *(r for r in self._records if r.name == ENV_ADMIN_NAME)]
            self._read_as = signature
        log.info("tokens: read %s again (%d tokens)", self._path, len(records))
        return True

    def __contains__(self, name: object) -> bool:
        return any(r.name == name for r in self._records)

    def add_secret(self, name: str, role: str, token: str, persist: bool = True) -> None:
        """Accepts an existing secret (e.g. TRACEKB_ADMIN_TOKEN) as a token; `NameTaken` if the name is."""
        with self._lock:
            self._add(_TokenRecord(name, role, digest(token), created=self._clock()), persist)

    def create(self, name: str, role: str, expires_in: float | None = None) -> tuple[str, float | None]:
        """A new random token for name with role, and when it expires (None: never); only its
        digest is kept.  `NameTaken` when a token has (or had) that name, or it is the reserved
        name of the TRACEKB_ADMIN_TOKEN admin."""
        if role not in ROLES:
            raise ValueError(f"unknown role {role!r}")
        if name == ENV_ADMIN_NAME:
            raise NameTaken(name)
        token = new_secret()
        now = self._clock()
        expires = None if expires_in is None else now + expires_in
        with self._lock:
            self._add(_TokenRecord(name, role, digest(token), created=now, expires=expires), persist=True)
        return token, expires

    def revoke(self, name: str) -> float:
        """Revokes the token named `name`: refused from the next request on; returns when.
        `NoSuchToken`, `NotChangeable` when it is revoked already or is the TRACEKB_ADMIN_TOKEN admin."""
        with self._lock:
            record = self._changeable(name)
            now = self._clock()
            self._replace(record, replace(record, revoked=now))
        return now

    def rotate(self, name: str, expires_in: float | None = None) -> tuple[str, str, float | None]:
        """A new secret for the token named `name`, its role (unchanged) and when it expires
        (`expires_in` from now, else as before).  The old secret is refused at once.
        Errors as `revoke`."""
        token = new_secret()
        with self._lock:
            record = self._changeable(name)
            expires = record.expires if expires_in is None else self._clock() + expires_in
            self._replace(record, replace(record, sha256=digest(token), expires=expires,
                                          retired=(*record.retired, record.sha256)))
        return token, record.role, expires

    def listing(self) -> list[dict[str, Any]]:
        """Every token, revoked ones too, without its secret: name, role, state (`active`,
        `expired` or `revoked`), created, expires, last_used, revoked (RFC 3339 or None) and
        whether it comes from TRACEKB_ADMIN_TOKEN."""
        now = self._clock()
        out = []
        for r in self._records:
            state = "revoked" if r.revoked is not None else "expired" if self._expired(r, now) else "active"
            out.append({"name": r.name, "role": r.role, "state": state, "created": _time(r.created),
                        "expires": _time(r.expires), "last_used": _time(self._used.get(r.name, r.last_used)),
                        "revoked": _time(r.revoked), "environment": r.name == ENV_ADMIN_NAME})
        return out

    def free_name(self, base: str) -> str:
        """`base`, or `base-2`, `base-3`, ... whichever no token has yet."""
        name, n = base, 1
        while name in self:
            n += 1
            name = f"{base}-{n}"
        return name

    def authenticate(self, token: str) -> Principal | None:
        """The principal of a valid token, None for an unknown one; `Refused` for a revoked,
        expired or rotated-away one.  Notes the use (see `flush_usage`)."""
        presented = digest(token)
        found: _TokenRecord | None = None
        retired: _TokenRecord | None = None
        for record in self._records:  # every digest compared: the time says nothing about which matched
            if hmac.compare_digest(presented, record.sha256):
                found = record
            for old in record.retired:
                if hmac.compare_digest(presented, old):
                    retired = record
        now = self._clock()
        if found is None:
            if retired is not None:
                raise Refused("token_rotated", retired.name,
                              f"token {retired.name!r} was rotated; this secret is no longer valid")
            return None
        if found.revoked is not None:
            raise Refused("token_revoked", found.name,
                          f"token {found.name!r} was revoked at {rfc3339(found.revoked)}")
        if self._expired(found, now):
            raise Refused("token_expired", found.name,
                          f"token {found.name!r} expired at {rfc3339(found.expires or 0)}")
        self._used[found.name] = now
        return Principal(found.name, found.role)

    def flush_usage(self) -> None:
        """Writes the last uses noted since the last flush (an fsync; call it off the event loop)."""
        with self._lock:
            if not self._used:
                return
            used, self._used = self._used, {}
            records = [replace(r, last_used=used.get(r.name, r.last_used)) for r in self._records]
            try:
                self._write(records)
            except OSError:
                self._used = {**used, **self._used}  # tried again at the next flush
                raise
            self._records = records

    @staticmethod
    def _expired(record: _TokenRecord, now: float) -> bool:
        return record.expires is not None and now >= record.expires

    def _changeable(self, name: str) -> _TokenRecord:
        if name == ENV_ADMIN_NAME:
            raise FromEnvironment(f"{name!r} is the secret in the service's environment; unset "
                                "TRACEKB_ADMIN_TOKEN and restart the service to withdraw it")
        record = next((r for r in self._records if r.name == name), None)
        if record is None:
            raise NoSuchToken(name)
        if record.revoked is not None:
            raise NotChangeable(f"token {name!r} was revoked at {rfc3339(record.revoked)}")
        return record

    def _replace(self, old: _TokenRecord, new: _TokenRecord) -> None:
        records = [new if r is old else r for r in self._records]
        self._write(records)  # first: a failed write changes nothing
        self._records = records

    def _add(self, record: _TokenRecord, persist: bool) -> None:
        if record.name in self:
            raise NameTaken(record.name)
        records = [*self._records, record]
        if persist:
            self._write(records)
        self._records = records

    def _write(self, records: list[_TokenRecord]) -> None:
        if self._path is None:
            return
        persistent = [{**asdict(r), "last_used": self._used.get(r.name, r.last_used)}
                      for r in records if r.name != ENV_ADMIN_NAME]
        write_private(self._path, json.dumps(persistent, indent=2))
