"""`tracekb tokens list|create|revoke|rotate`: token administration through a running service.

It goes through the HTTP API (an admin's `--url` and `--token`), never edits
`<data>/tokens.json`: the service holds the tokens in memory and is the data directory's
one writer, so an edit beside it would be a second writer, and a revocation would not
take effect until the service restarted.  Through the API a change takes effect on the
next request and is journaled with the admin's token name as who.

A new secret (create, rotate) is the only line on stdout, so that `$(tracekb tokens ...)`
captures it; what it is goes to stderr.  `list` prints the tokens as JSON.  A failure is
one line on stderr and exit 1.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys

from .errors import KBError
from .sync_client import KBClient


def run(args: argparse.Namespace) -> int:
    """Runs `tracekb tokens ACTION`; the exit code."""
    if not args.token:
        print(f"tracekb: tokens {args.action} needs --token (or TRACEKB_TOKEN), an admin's", file=sys.stderr)
        return 2
    try:
        with KBClient(args.url, args.token, retries=0) as kb:
            if args.action == "list":
                print(json.dumps([dataclasses.asdict(t) for t in kb.list_tokens()], indent=2))
                return 0
            if args.action == "revoke":
                when = kb.revoke_token(args.name, args.reason)
                print(f"tracekb: revoked token {args.name!r} at {when}", file=sys.stderr)
                return 0
            if args.action == "create":
                made = kb.create_token(args.name, args.role, expires_in=args.expires_in, reason=args.reason)
            else:
                made = kb.rotate_token(args.name, expires_in=args.expires_in, reason=args.reason)
    except KBError as exc:
        print(f"tracekb: tokens {args.action}: {exc}".replace("\n", " "), file=sys.stderr)
        return 1
    expiry = f", expires {made.expires}" if made.expires else ""
    verb = "created" if args.action == "create" else "rotated"
    print(f"tracekb: {verb} token {made.name!r} with role {made.role}{expiry}; its secret is shown only now",
          file=sys.stderr)
    print(made.token)
    return 0
