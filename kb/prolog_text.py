"""Python values as Prolog term text for the bridge.

The escaping is the client's (`tracekb.client.values`), defined once for both sides: what
a client writes into a query and what the engine writes into a request read back alike.
"""

from __future__ import annotations

from tracekb.client.values import atom, number as _number, string

__all__ = ["atom", "number", "string"]


def number(value: float) -> str:
    """`value` as a Prolog float that reads back to the same double.  Always a float, also
    for an int, since the engine's times and limits are floats and `5 = 5.0` fails."""
    return _number(float(value))
