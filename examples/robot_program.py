"""A robot program against TraceKB: one sterility-test run recorded as a NEEM, with its
world state, a grasp asked before it runs, and the verdicts that decide what follows.

Start the service in one terminal, then run this in another:

    make run
    .venv/bin/python examples/robot_program.py            # reads ./data/admin.token

`--url` and `--token` (or TRACEKB_TOKEN) point it elsewhere; a robot should have a
controller's token (`curl ... /tokens`, README). The robot's own motions are stand-ins here;
everything the KB is told and asked is real. It prints what happened and how an auditor reads
it afterwards.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from tracekb.client import ActionNotFeasible, KBClient, KBError, soma, tracebot

CANISTER = "canister_1"


def move_gripper_to(obj: str) -> None:
    """The robot's own code (a stand-in)."""
    time.sleep(0.05)


def sterility_test_run(kb: KBClient) -> str:
    """Records one run; returns the episode's id."""
    with kb.episode("example sterility test", batch="B-2026-12", lot="L-42", sample="S-1",
                    operator="example") as ep:
        # The vision client saw the canister; the tactile check says the gripper holds nothing.
        ep.tell_fluent("Free_graspable", CANISTER, True)

        # Ask before acting: the grasp runs only if the run's world state makes it feasible.
        with ep.traceable(soma.Grasping, types=[tracebot.PlanStep], objects=[CANISTER],
                          check_feasible=True) as grasp:
            move_gripper_to(CANISTER)
            # The tactile grasp checker says the canister is held: a verdict that decides the
            # grasp's success and updates the world state (the canister is no longer free).
            ep.verify("canister held", True, score=0.97, participants=[CANISTER], kind="grasp",
                      verifies=grasp)
        print(f"grasp: feasible, ran, verified held ({grasp.iri})")

        # The same grasp again is refused: the world state now says the canister is held.
        try:
            with ep.traceable(soma.Grasping, types=[tracebot.PlanStep], objects=[CANISTER],
                              check_feasible=True):
                move_gripper_to(CANISTER)
        except ActionNotFeasible as refused:
            print(f"second grasp: refused, is_feasible {refused.truth}")

        answer = kb.ask(f"is_successful('{grasp.iri}')", explain=True)
        rules = sorted({item["rule"] for item in answer.explanation["because"] if "rule" in item})
        print(f"is_successful of the first grasp: {answer.truth} (rules: {', '.join(rules)})")
        return ep.iri.rsplit("#", 1)[1]  # the NEEM's id: its IRI's local name


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--url", default="http://127.0.0.1:8000", help="the service (default: make run's)")
    parser.add_argument("--token", default=os.environ.get("TRACEKB_TOKEN"),
                        help="a controller's bearer token (default: TRACEKB_TOKEN, else ./data/admin.token)")
    args = parser.parse_args(argv)
    token = args.token or _admin_token(Path("data") / "admin.token")
    if token is None:
        print("robot_program: no token: pass --token, set TRACEKB_TOKEN, or start `make run` here first",
              file=sys.stderr)
        return 2
    try:
        with KBClient(args.url, token) as kb:
            episode = sterility_test_run(kb)
            neem = kb.neem(episode)
    except KBError as exc:
        print(f"robot_program: {exc}", file=sys.stderr)
        return 1
    print(f"episode {episode}: {neem['actions']} actions recorded")
    print(f"an auditor reads it with: .venv/bin/tracekb report {episode} --html report.html "
          f"--data data (or `tracekb repl`, `:neems`)")
    return 0


def _admin_token(path: Path) -> str | None:
    return path.read_text().strip() if path.is_file() else None


if __name__ == "__main__":
    sys.exit(main())
