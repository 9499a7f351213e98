"""Python values to query-language text, and reply JSON back to Python values.

Encoding (`to_text`), the only way the client puts a value into a query:

| Python value                | query text                          |
|-----------------------------|-------------------------------------|
| `IRI("http://x#A")`         | `'http://x#A'` (quoted atom)        |
| `str`                       | `"..."` (double-quoted string)      |
| `bool`                      | `'true'^^xsd:boolean`               |
| `int`                       | `42`, `-3`                          |
| `float`                     | `1.5`, `1.0e-10`, `1.0Inf`, `1.5NaN`|
| `TypedLiteral(v, dt)`       | `'v'^^'dt'` (dt: IRI or `xsd:name`) |
| `list` / `tuple`            | `[a, b]` (items encoded alike)      |
| `Var("X")`                  | `X`                                 |
| `Term("foo(bar)")`          | `foo(bar)`, verbatim                |

A plain `str` is always a string literal, never a name: only `IRI`, `Var` and `Term` reach
the query as something other than data, and each says so in its type. Booleans are written
as typed literals because a bare `true` is a resource unless the property is already known to
be a datatype property. `resource()` is the separate, explicit rule for turning a *name*
(a full IRI, `prefix:local`, or a bare local name) into a resource.

Decoding (`from_json`) is the contract's JSON value encoding read back (`to_json` writes it, for
the values bound to a query's variables): `{"@id": iri}` is an
`IRI`, `{"@value", "@type"}` a `TypedLiteral`, `{"term": text}` a `Term`, arrays are lists, and
strings, numbers and booleans stay what they are. Decoded values encode back to equal terms.

Times (`timestamp`): an `as_of` is Unix seconds or an RFC 3339 date-time *with* its UTC offset
(`2026-12-16T16:50:00Z`, `...+01:00`). A time without an offset, or a date alone, would be read
in the host's time zone, so the same question would get different answers on different hosts:
both are refused. The engine, the service, the command line, the REPL and the clients all check
with this one function, so a refusal reads the same wherever it is made.
"""

from __future__ import annotations

import datetime as dt
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

TRACEBOT = "http://www.semanticweb.org/smile/ontologies/2022/2/TraceBot#"
XSD = "http://www.w3.org/2001/XMLSchema#"

_VARIABLE = re.compile(r"[A-Z_][A-Za-z0-9_]*\Z")
_PREFIXED = re.compile(r"([a-z][A-Za-z0-9_]*):(.+)\Z", re.DOTALL)
_CONTROL = re.compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f\x7f]")
_SECONDS = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?\Z")
_DATE_TIME = re.compile(r"(\d{4}-\d{2}-\d{2})[Tt ](\d{2}:\d{2}:\d{2})(?:\.(\d+))?([Zz]|[+-]\d{2}:\d{2})?\Z")
_DATE = re.compile(r"\d{4}-\d{2}-\d{2}\Z")


class IRI(str):
    """A full IRI; written into queries as a quoted atom."""

    __slots__ = ()

    def __repr__(self) -> str:
        return f"IRI({str.__repr__(self)})"

    @property
    def local_name(self) -> str:
        """The part after the last `#` or `/`."""
        return re.split(r"[#/]", self)[-1]


@dataclass(frozen=True)
class TypedLiteral:
    """A literal with an explicit datatype IRI, e.g. `TypedLiteral("5.1", XSD + "float")`."""

    value: str
    datatype: str


@dataclass(frozen=True)
class Term:
    """Query text inserted verbatim. The caller vouches that it is well formed and safe."""

    text: str

    def __str__(self) -> str:
        return self.text


@dataclass(frozen=True)
class Var:
    """A query variable; the name must be a Prolog variable name (`X`, `Action`, `_G1`)."""

    name: str

    def __post_init__(self) -> None:
        if not _VARIABLE.match(self.name):
            raise ValueError(f"not a variable name: {self.name!r}")


_PLAIN = re.compile(r"[^'\"\\\x00-\x1f\x7f]*\Z")


def _escape(text: str, quote: str) -> str:
    if _PLAIN.match(text):  # most IRIs and texts: nothing to escape
        return text
    out = text.replace("\\", "\\\\").replace(quote, "\\" + quote)
    out = out.replace("\n", "\\n").replace("\t", "\\t").replace("\r", "\\r")
    return _CONTROL.sub(lambda m: "\\x%x\\" % ord(m.group()), out)


def atom(text: str) -> str:
    """`text` as a quoted atom: `'it''s'` is written `'it\\'s'`."""
    return "'" + _escape(text, "'") + "'"


def string(text: str) -> str:
    """`text` as a double-quoted string literal, every special character escaped."""
    return '"' + _escape(text, '"') + '"'


def number(value: int | float) -> str:
    """An int exactly; a float as text that reads back to the same double."""
    if isinstance(value, bool):
        raise TypeError("a bool is not a number here; use to_text()")
    if isinstance(value, int):
        return str(value)
    if math.isnan(value):
        return "1.5NaN"
    if math.isinf(value):
        return "1.0Inf" if value > 0 else "-1.0Inf"
    text = repr(float(value))
    mantissa, _, exponent = text.partition("e")
    if "." not in mantissa:
        mantissa += ".0"
    return f"{mantissa}e{exponent}" if exponent else mantissa


def to_text(value: Any) -> str:
    """Query text for `value` (see the module table). Other types raise `TypeError`."""
    if isinstance(value, IRI):
        return atom(value)
    if isinstance(value, str):
        return string(value)
    if isinstance(value, bool):
        return "'true'^^xsd:boolean" if value else "'false'^^xsd:boolean"
    if isinstance(value, (int, float)):
        return number(value)
    if isinstance(value, TypedLiteral):
        return f"{atom(value.value)}^^{resource(value.datatype, XSD)}"
    if isinstance(value, Var):
        return value.name
    if isinstance(value, Term):
        return value.text
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(to_text(item) for item in value) + "]"
    raise TypeError(f"cannot write a {type(value).__name__} into a query: {value!r}")


def resource(name: str, default_namespace: str = TRACEBOT) -> str:
    """Query text for a resource *name*.

    - an `IRI`, or a string containing `://` or starting with `urn:`: that full IRI;
    - `prefix:local` (lower-case prefix such as `tracebot:canister_1`, `soma:Grasping`):
      `prefix:'local'`, expanded by the server (an unknown prefix is the server's
      `existence_error`);
    - anything else (`canister_1`): a local name in `default_namespace` (TraceBot).
    """
    if isinstance(name, IRI) or "://" in name or name.startswith("urn:"):
        return atom(name)
    match = _PREFIXED.match(name)
    if match:
        return f"{match.group(1)}:{atom(match.group(2))}"
    return atom(default_namespace + name)


def to_json(value: Any) -> Any:
    """A value as the contract encodes it in JSON (the inverse of `from_json`), for the `bindings`
    of an ask: an `IRI` is `{"@id": iri}`, a `TypedLiteral` `{"@value", "@type"}`, a float that
    JSON cannot hold (inf, nan) an xsd:double literal, lists are arrays; strings, bools, ints and
    other floats stay what they are.  A `Var`, a `Term` or another type raises `TypeError`: a
    bound value is data, never query text."""
    if isinstance(value, IRI):
        return {"@id": str(value)}
    if isinstance(value, (str, bool, int)):
        return value
    if isinstance(value, float):
        if math.isfinite(value):
            return value
        return {"@value": "NaN" if math.isnan(value) else "INF" if value > 0 else "-INF", "@type": XSD + "double"}
    if isinstance(value, TypedLiteral):
        return {"@value": value.value, "@type": value.datatype}
    if isinstance(value, (list, tuple)):
        return [to_json(item) for item in value]
    raise TypeError(f"a bound value must be an IRI, a string, a number, a bool, a typed literal or a list of "
                    f"them, not {type(value).__name__}")


def from_json(value: Any) -> Any:
    """A reply value (contract encoding) as a Python value; see the module docstring."""
    if isinstance(value, list):
        return [from_json(item) for item in value]
    if isinstance(value, Mapping):
        if "@id" in value:
            return IRI(value["@id"])
        if "@value" in value and "@type" in value:
            return TypedLiteral(str(value["@value"]), str(value["@type"]))
        if "term" in value:
            return Term(str(value["term"]))
        return {key: from_json(item) for key, item in value.items()}
    return value


def timestamp(value: float | int | str | dt.datetime) -> float:
    """Unix seconds from an `as_of`: a finite number (also as text), an RFC 3339 date-time with
    its UTC offset, or a `datetime` with a time zone.

    Raises `TypeError` for a value of another type and `ValueError` for anything else, with
    the message the service sends back (as `type_error` and `domain_error`)."""
    if isinstance(value, dt.datetime):
        if value.utcoffset() is None:
            raise ValueError(f"as_of {value.isoformat()} has no time zone; give one, e.g. tzinfo=datetime.timezone.utc")
        return value.timestamp()
    if isinstance(value, str):
        if _SECONDS.match(value):
            value = float(value)
        else:
            return _rfc3339(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError("as_of must be Unix seconds or an RFC 3339 time")
    if not math.isfinite(value):
        raise ValueError(f"as_of must be a finite number of Unix seconds, not {value!r}")
    return float(value)


def _rfc3339(text: str) -> float:
    match = _DATE_TIME.match(text)
    shown = repr(text if len(text) <= 80 else text[:80] + "...")
    if match is None:
        if _DATE.match(text):
            raise ValueError(f"as_of {shown} is a date, not a time; give an RFC 3339 time with its offset, "
                             f"e.g. {text}T00:00:00Z")
        raise ValueError(f"as_of {shown} is neither Unix seconds nor an RFC 3339 time such as 2026-12-16T16:50:00Z")
    date, clock, fraction, offset = match.groups()
    if offset is None:
        raise ValueError(f"as_of {shown} has no UTC offset, so it would be read in the host's time zone; "
                         f"RFC 3339 needs one, e.g. {date}T{clock}Z or {date}T{clock}+01:00")
    # fromisoformat reads at most microseconds; finer digits cannot change a transaction time.
    micro = "." + (fraction + "00000")[:6] if fraction else ""
    try:
        return dt.datetime.fromisoformat(f"{date}T{clock}{micro}{'+00:00' if offset in 'Zz' else offset}").timestamp()
    except ValueError as exc:
        raise ValueError(f"as_of {shown} is not a valid RFC 3339 time: {exc}") from None
