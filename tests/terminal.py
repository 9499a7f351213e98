"""Driving the top level in a real terminal (pexpect) for the REPL tests."""

from __future__ import annotations

import time

import pexpect

LEAVE_WITHIN = 60.0  # seconds the top level may take to leave before the test calls it hung


def press_ctrl_d_until_it_leaves(child: pexpect.spawn) -> None:
    """Presses Ctrl-D at the prompt until the top level exits, then checks it exited 0.

    prompt_toolkit draws the prompt a moment before it puts the terminal in raw mode; a
    Ctrl-D that arrives in between is the terminal's end-of-file, not a key, and is lost.
    So the key is pressed again until the top level leaves, however loaded the machine."""
    deadline = time.monotonic() + LEAVE_WITHIN
    while True:
        try:
            child.send("\x04")
        except OSError:  # the terminal closed between the check and the key
            pass
        if child.expect([pexpect.EOF, pexpect.TIMEOUT], timeout=2) == 0:
            break
        assert time.monotonic() < deadline, f"the top level did not leave: {child.before[-500:]!r}"
    child.close()
    assert child.exitstatus == 0
