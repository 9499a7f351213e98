"""Writing Python values as Prolog term text for the bridge."""

from __future__ import annotations

import re

_ESCAPES = {"\\": "\\\\", "\n": "\\n", "\t": "\\t", "\r": "\\r"}
_CONTROL = re.compile(r"[\x00-\x1f\x7f]")


def _escape(text: str, quote: str) -> str:
    out = text.replace("\\", "\\\\").replace(quote, "\\" + quote)
    out = out.replace("\n", "\\n").replace("\t", "\\t").replace("\r", "\\r")
    return _CONTROL.sub(lambda m: "\\x%x\\" % ord(m.group()), out)


def atom(text: str) -> str:
    """A quoted Prolog atom."""
    return "'" + _escape(text, "'") + "'"


def string(text: str) -> str:
    """A double-quoted Prolog string."""
    return '"' + _escape(text, '"') + '"'


def number(value: float) -> str:
    """A float as Prolog reads it back to the same double."""
    text = repr(float(value))
    if "inf" in text:
        return "1.0Inf" if value > 0 else "-1.0Inf"
    if "e" in text and "." not in text.split("e")[0]:
        mantissa, exponent = text.split("e")
        text = f"{mantissa}.0e{exponent}"
    return text
