"""Signing credentials (issue 18, item 2; 21 CFR Part 11 §11.50, §11.100, §11.200, §11.300).

A review signature needs more than the API token, which identifies the calling program: the
person signing re-authenticates at each signature with a credential of their own, a *signer*.
A signer has an id (unique forever, as token names are: the journal names it), a printed
name (the manifestation shows it), and a password that is kept only as an Argon2id hash.

- **KDF.** Argon2id from `cryptography` (OpenSSL), 19 MiB, 2 passes, 1 lane, 16 random salt
  bytes, 32 bytes out: OWASP's first recommended Argon2id setting.  Each record keeps the
  parameters it was hashed with, so that raising `ARGON2ID` later leaves old records
  verifiable.  A password is never stored, logged or journaled.
- **Lockout.** `MAX_FAILURES` (5) consecutive wrong passwords for one signer, each within
  `FAILURE_WINDOW` (15 minutes) of the first of them, lock the signer until an admin unlocks
  it; a right password resets the count, and so does a failure after the window (it starts a
  new count of one).  A locked signer is refused without its password being checked, so that
  guessing cannot go on behind the lock.
- **Unknown ids.** A signer id that does not exist costs one hash of a dummy password too, so
  that the time taken does not tell which ids exist; the reply is the same as for a wrong
  password.

The store is `<data>/signers.json` (mode 0600, written atomically and durably before a change
takes effect) or in memory; `clock` (Unix seconds) is injectable so that tests drive the
lockout window.  The service serialises signing (one signature at a time), so the check of a
password and the count of failures it leads to cannot interleave with another attempt.
"""

from __future__ import annotations

import base64
import functools
import hmac
import json
import os
import re
import secrets
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, Literal

from cryptography.hazmat.primitives.kdf.argon2 import Argon2id

from tracekb.kb.errors import QueryError
from tracekb.kb.files import write_durably
from tracekb.kb.trail.journal import rfc3339

#: OWASP Password Storage Cheat Sheet, Argon2id: m=19 MiB, t=2, p=1.  0.45 s on the 2-core
#: development machine under a load of 8: cheap for a person signing, dear for a guesser.
ARGON2ID = {"memory_cost": 19456, "iterations": 2, "lanes": 1, "length": 32}
SALT_BYTES = 16
MAX_FAILURES = 5
FAILURE_WINDOW = 15 * 60.0
MIN_PASSWORD = 8
MAX_PASSWORD = 1024
SIGNER_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.@\-]{0,99}\Z")

State = Literal["active", "locked", "disabled"]


@dataclass(frozen=True)
class Outcome:
    """What one failed password check did: the signer's consecutive failures now, and whether
    this failure locked it.  `counted` is False for an attempt that could not count (unknown id,
    locked, disabled)."""

    signer: str
    failures: int
    locked_now: bool
    counted: bool


class SignerError(Exception):
    """A signer operation refused; `type` is the error type of the HTTP reply, `outcome` (for a
    refused signing credential) what the attempt did to the count of failures."""

    type = "domain_error"
    outcome: Outcome | None = None

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.message = message


class SignerTaken(SignerError):
    type = "conflict_error"


class NoSuchSigner(SignerError):
    type = "existence_error"


class NotChangeable(SignerError):
    """Disabled already (for disable), not locked (for unlock), disabled (for a password change)."""

    type = "conflict_error"


class Unauthenticated(SignerError):
    """Unknown signer id or wrong password: one reply for both."""

    type = "signature_authentication_error"


class Locked(SignerError):
    type = "signer_locked"


class Disabled(SignerError):
    type = "signer_disabled"


@dataclass(frozen=True)
class _Record:
    signer: str
    printed_name: str
    kdf: dict[str, Any]  # {"algorithm": "argon2id", "salt": b64, "memory_cost", "iterations", "lanes", "length"}
    hash: str  # base64
    created: float
    password_changed: float
    disabled: float | None = None
    locked: float | None = None
    failures: int = 0
    first_failure: float | None = None  # of the current run of consecutive failures


def hash_password(password: str, salt: bytes | None = None, params: dict[str, Any] | None = None) -> tuple[dict[str, Any], str]:
    """The KDF record and base64 hash of `password` (new random salt, `ARGON2ID` by default)."""
    salt = os.urandom(SALT_BYTES) if salt is None else salt
    p = {**ARGON2ID, **(params or {})}
    derived = Argon2id(salt=salt, length=p["length"], iterations=p["iterations"], lanes=p["lanes"],
                       memory_cost=p["memory_cost"]).derive(password.encode("utf-8"))
    kdf = {"algorithm": "argon2id", "salt": base64.b64encode(salt).decode(), **p}
    return kdf, base64.b64encode(derived).decode()


def _matches(password: str, kdf: dict[str, Any], expected: str) -> bool:
    if kdf.get("algorithm") != "argon2id":
        return False
    params = {k: kdf[k] for k in ARGON2ID}
    _, found = hash_password(password, base64.b64decode(kdf["salt"]), params)
    return hmac.compare_digest(found, expected)


@functools.cache
def _dummy() -> tuple[dict[str, Any], str]:
    """A record no password matches, for unknown ids (made on first use: it costs a hash)."""
    return hash_password(secrets.token_urlsafe(16))


def check_password(password: str) -> None:
    """`SignerError` (domain_error) for a password too short or too long."""
    if not MIN_PASSWORD <= len(password) <= MAX_PASSWORD:
        raise SignerError(f"a signing password has {MIN_PASSWORD} to {MAX_PASSWORD} characters")


class SignerStore:
    """The signers; persistent when given a path.  Thread-safe; KDF work happens outside its lock."""

    def __init__(self, path: Path | None = None, clock: Callable[[], float] = time.time, *,
                 max_failures: int = MAX_FAILURES, window: float = FAILURE_WINDOW) -> None:
        self._path = path
        self._clock = clock
        self.max_failures = max_failures
        self.window = window
        self._lock = threading.Lock()
        self._records: dict[str, _Record] = {}
        if path is not None and path.is_file():
            try:
                for r in json.loads(path.read_text()):
                    self._records[r["signer"]] = _Record(**r)
            except (ValueError, TypeError, KeyError) as exc:
                raise QueryError("syntax_error", f"cannot read the signers in {path}: {exc!r}") from None
            os.chmod(path, 0o600)

    def __contains__(self, signer: object) -> bool:
        return signer in self._records

    def create(self, signer: str, printed_name: str, password: str) -> float:
        """A new signer; returns when it was made.  `SignerTaken` when the id is (or was) in use,
        `SignerError` for a bad id, name or password."""
        if not isinstance(signer, str) or not SIGNER_ID.match(signer):
            raise SignerError("a signer id is 1 to 100 letters, digits and _ . @ -, starting with a letter or digit")
        if not printed_name.strip() or len(printed_name) > 200 or any(c < " " for c in printed_name):
            raise SignerError("a printed name is 1 to 200 printable characters")
        check_password(password)
        if signer in self._records:  # before the hash: a taken id costs nothing
            raise SignerTaken(f"a signer {signer!r} exists already; ids are never given twice")
        kdf, digest = hash_password(password)
        now = self._clock()
        with self._lock:
            if signer in self._records:
                raise SignerTaken(f"a signer {signer!r} exists already; ids are never given twice")
            self._put(_Record(signer, printed_name.strip(), kdf, digest, now, now))
        return now

    def authenticate(self, signer: str, password: str) -> tuple[str, str]:
        """(signer id, printed name) when `password` is the signer's.  Raises `Unauthenticated`
        (unknown id, wrong password), `Locked` or `Disabled`, each with `.outcome` (`Outcome`).
        A right password resets the count of failures."""
        record = self._records.get(signer)
        if record is None:
            _matches(password, *_dummy())  # as long as a real check
            raise self._failed(Unauthenticated("unknown signer or wrong password"), signer, counted=False)
        if record.locked is not None:
            raise self._failed(Locked(f"signer {signer!r} is locked since {rfc3339(record.locked)} after "
                                      f"{record.failures} failed attempts; an admin must unlock it"),
                               signer, counted=False, failures=record.failures)
        right = _matches(password, record.kdf, record.hash)
        with self._lock:
            record = self._records[signer]
            if not right:
                now = self._clock()
                fresh = record.first_failure is None or now - record.first_failure > self.window
                failures = 1 if fresh else record.failures + 1
                locked = now if failures >= self.max_failures else None
                self._put(replace(record, failures=failures, first_failure=now if fresh else record.first_failure,
                                  locked=locked))
                error = Unauthenticated("unknown signer or wrong password")
                error.outcome = Outcome(signer, failures, locked is not None, True)
                raise error
            if record.disabled is not None:  # after the password: only its holder learns this
                raise self._failed(Disabled(f"signer {signer!r} was disabled at {rfc3339(record.disabled)}"),
                                   signer, counted=False, failures=record.failures)
            if record.failures:
                self._put(replace(record, failures=0, first_failure=None))
        return record.signer, record.printed_name

    def set_password(self, signer: str, password: str, new_password: str) -> float:
        """Replaces the signer's password after checking the current one (errors as `authenticate`)."""
        check_password(new_password)
        self.authenticate(signer, password)
        kdf, digest = hash_password(new_password)
        now = self._clock()
        with self._lock:
            self._put(replace(self._records[signer], kdf=kdf, hash=digest, password_changed=now))
        return now

    def disable(self, signer: str) -> float:
        """Disables the signer for good (its id stays taken); `NoSuchSigner`, `NotChangeable`."""
        with self._lock:
            record = self._get(signer)
            if record.disabled is not None:
                raise NotChangeable(f"signer {signer!r} was disabled at {rfc3339(record.disabled)}")
            now = self._clock()
            self._put(replace(record, disabled=now))
        return now

    def unlock(self, signer: str) -> int:
        """Unlocks a locked signer and resets its count; returns the failures it had.
        `NoSuchSigner`, `NotChangeable` when it is not locked."""
        with self._lock:
            record = self._get(signer)
            if record.locked is None:
                raise NotChangeable(f"signer {signer!r} is not locked")
            self._put(replace(record, locked=None, failures=0, first_failure=None))
        return record.failures

    def listing(self) -> list[dict[str, Any]]:
        """Every signer, disabled ones too, never a hash: signer, printed_name, state, created,
        password_changed, failures, locked, disabled (RFC 3339 UTC or None)."""
        out = []
        for r in self._records.values():
            state: State = "disabled" if r.disabled is not None else "locked" if r.locked is not None else "active"
            out.append({"signer": r.signer, "printed_name": r.printed_name, "state": state,
                        "created": rfc3339(r.created), "password_changed": rfc3339(r.password_changed),
                        "failures": r.failures, "locked": r.locked and rfc3339(r.locked),
                        "disabled": r.disabled and rfc3339(r.disabled)})
        return out

    def _failed(self, error: SignerError, signer: str, *, counted: bool, failures: int = 0) -> SignerError:
        error.outcome = Outcome(signer, failures, False, counted)
        return error

    def _get(self, signer: str) -> _Record:
        record = self._records.get(signer)
        if record is None:
            raise NoSuchSigner(f"no signer {signer!r}")
        return record

    def _put(self, record: _Record) -> None:
        records = {**self._records, record.signer: record}
        if self._path is not None:  # first: a failed write changes nothing
            write_durably(self._path, json.dumps([asdict(r) for r in records.values()], indent=2).encode(),
                          mode=0o600)
        self._records = records
