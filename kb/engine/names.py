"""Resolving the names of a rule file (QUERY_LANGUAGE.md section 6) against the store."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from tracekb.kb.errors import QueryError

Resolver = Callable[[str, "str | None"], str]


def resolver(local_names: dict[str, Any]) -> Resolver:
    """A resolver over the reply of the `local_names` request.

    It resolves `<IRI>` to IRI, `prefix:local` through the store's prefixes, and a bare
    name to namespace#Name if that is known, else to the one known IRI with that local
    name, else to namespace#Name as a new name; `existence_error` when none applies."""
    known = {iri for _, iri in local_names["resources"]}
    by_local: dict[str, list[str]] = {}
    for local, iri in local_names["resources"]:
        by_local.setdefault(local, []).append(iri)
    prefixes = dict(local_names["prefixes"])

    def resolve(name: str, namespace: str | None) -> str:
        if name.startswith("<") and name.endswith(">"):
            return name[1:-1]
        prefix, colon, local = name.partition(":")
        if colon and not local.startswith("//"):
            if prefix not in prefixes:
                raise QueryError("existence_error", f"unknown prefix {prefix!r} in {name!r}")
            return prefixes[prefix] + local
        if namespace is not None and namespace + name in known:
            return namespace + name
        candidates = sorted(set(by_local.get(name, [])))
        if len(candidates) == 1:
            return candidates[0]
        if len(candidates) > 1:
            raise QueryError("existence_error", f"ambiguous name {name!r}: {', '.join(candidates)}")
        if namespace is not None:
            return namespace + name
        raise QueryError("existence_error", f"unknown name {name!r} and no namespace declared")

    return resolve
