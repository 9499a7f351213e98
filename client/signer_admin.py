"""`tracekb signers list|create|disable|unlock|password`: signing credentials through a running service.

Like `tracekb tokens`, it speaks the HTTP API (`--url`, `--token`: an admin's, or for
`password` the signer's own auditor or admin token), never edits `<data>/signers.json`,
which the running service holds.  A password is never an argument (a command line shows in
`ps` and in shell histories): it is asked for on the terminal, twice for a new one, or, when
stdin is not a terminal, read from stdin, one per line (`password`: the current one, then the
new one).  `list` prints JSON, the others one line on stderr; a failure is one line on stderr,
exit 1 (2 for a missing token or password).
"""

from __future__ import annotations

import argparse
import dataclasses
import getpass
import json
import sys

from .errors import KBError
from .sync_client import KBClient


class NoPassword(Exception):
    pass


def read_passwords(count: int, prompts: list[str]) -> list[str]:
    """`count` passwords from the terminal (each new one asked twice) or stdin's lines."""
    if not sys.stdin.isatty():
        lines = [sys.stdin.readline().rstrip("\r\n") for _ in range(count)]
        if not all(lines):
            raise NoPassword(f"expected {count} password line(s) on stdin")
        return lines
    out = []
    for prompt in prompts:
        first = getpass.getpass(prompt)
        if prompt.startswith("new") and getpass.getpass("again: ") != first:
            raise NoPassword("the two passwords differ")
        out.append(first)
    return out


def run(args: argparse.Namespace) -> int:
    """Runs `tracekb signers ACTION`; the exit code."""
    if not args.token:
        print(f"tracekb: signers {args.action} needs --token (or TRACEKB_TOKEN)", file=sys.stderr)
        return 2
    try:
        with KBClient(args.url, args.token, retries=0) as kb:
            if args.action == "list":
                print(json.dumps([dataclasses.asdict(s) for s in kb.list_signers()], indent=2))
                return 0
            if args.action == "create":
                (password,) = read_passwords(1, [f"new signing password for {args.signer}: "])
                made = kb.create_signer(args.signer, args.name, password, reason=args.reason)
                done = f"created signer {made.signer!r} ({made.printed_name})"
            elif args.action == "disable":
                kb.disable_signer(args.signer, args.reason)
                done = f"disabled signer {args.signer!r}"
            elif args.action == "unlock":
                kb.unlock_signer(args.signer, args.reason)
                done = f"unlocked signer {args.signer!r}"
            else:
                current, new = read_passwords(2, [f"current signing password of {args.signer}: ", "new password: "])
                kb.change_signer_password(args.signer, current, new)
                done = f"changed the password of signer {args.signer!r}"
    except NoPassword as exc:
        print(f"tracekb: signers {args.action}: {exc}", file=sys.stderr)
        return 2
    except KBError as exc:
        print(f"tracekb: signers {args.action}: {exc}".replace("\n", " "), file=sys.stderr)
        return 1
    print(f"tracekb: {done}", file=sys.stderr)
    return 0
