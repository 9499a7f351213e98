"""Bearer tokens and roles.

Tokens are random (`tkb_` and `secrets.token_urlsafe(32)`; the prefix keeps a
token from starting with `-`, which a command line would take for an option,
and lets secret scanners spot one).  Only their SHA-256 is kept,
in `<data>/tokens.json` (mode 0600) or in memory.  Authentication compares the
presented token's digest with every stored digest in constant time, so the
time taken does not depend on which token matched.

A token's name is what the journal records as the actor of everything done with
it, so names are unique: a second token with a taken name is refused
(`NameTaken`), and the name of the TRACEKB_ADMIN_TOKEN admin is reserved.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import logging
import secrets
import threading
from dataclasses import asdict, dataclass
from pathlib import Path

from kb.files import write_durably

log = logging.getLogger("tracekb.service")

ROLES = ("controller", "auditor", "admin")
TOKEN_PREFIX = "tkb_"
ENV_ADMIN_NAME = "admin (TRACEKB_ADMIN_TOKEN)"


class NameTaken(ValueError):
    """A token with this name exists already (or the name is reserved)."""

    def __init__(self, name: str) -> None:
        super().__init__(f"a token named {name!r} exists already; each program needs a name of its own, "
                         "so that the journal tells them apart")
        self.name = name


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


def digest(token: str) -> str:
    return hashlib.sha256(token.encode("utf-8")).hexdigest()


def write_private(path: Path, text: str) -> None:
    """Writes text to path with mode 0600, atomically."""
    write_durably(path, text.encode("utf-8"), mode=0o600)


class TokenStore:
    """The known tokens; persistent when given a path."""

    def __init__(self, path: Path | None = None) -> None:
        self._path = path
        self._lock = threading.Lock()
        self._records: list[_TokenRecord] = []
        if path is not None and path.is_file():
            self._records = [_TokenRecord(**r) for r in json.loads(path.read_text())]
        names = [r.name for r in self._records]
        for name in sorted({n for n in names if names.count(n) > 1}):
            # Stored before names had to be unique; what those tokens did cannot be told apart.
            log.warning("%d tokens share the name %r in %s; their journal entries cannot be told apart",
                        names.count(name), name, path)

    def __len__(self) -> int:
        return len(self._records)

    def __contains__(self, name: object) -> bool:
        return any(r.name == name for r in self._records)

    def add_secret(self, name: str, role: str, token: str, persist: bool = True) -> None:
        """Accepts an existing secret (e.g. TRACEKB_ADMIN_TOKEN) as a token; `NameTaken` if the name is."""
        self._add(_TokenRecord(name, role, digest(token)), persist)

    def create(self, name: str, role: str) -> str:
        """A new random token for name with role; only its digest is kept.  `NameTaken` when a token
        has that name, or it is the reserved name of the TRACEKB_ADMIN_TOKEN admin."""
        if role not in ROLES:
            raise ValueError(f"unknown role {role!r}")
        if name == ENV_ADMIN_NAME:
            raise NameTaken(name)
        token = TOKEN_PREFIX + secrets.token_urlsafe(32)
        self._add(_TokenRecord(name, role, digest(token)), persist=True)
        return token

    def free_name(self, base: str) -> str:
        """`base`, or `base-2`, `base-3`, ... whichever no token has yet."""
        name, n = base, 1
        while name in self:
            n += 1
            name = f"{base}-{n}"
        return name

    def authenticate(self, token: str) -> Principal | None:
        presented = digest(token)
        found: _TokenRecord | None = None
        for record in self._records:
            if hmac.compare_digest(presented, record.sha256):
                found = record
        return Principal(found.name, found.role) if found else None

    def _add(self, record: _TokenRecord, persist: bool) -> None:
        with self._lock:
            if record.name in self:
                raise NameTaken(record.name)
            records = [*self._records, record]
            if persist and self._path is not None:  # written first: a failed write adds nothing
                persistent = [r for r in records if r.name != ENV_ADMIN_NAME]
                write_private(self._path, json.dumps([asdict(r) for r in persistent], indent=2))
            self._records = records
