"""Python client of TraceKB: the HTTP contract, traceable actions, and a durable outbox.

```python
from tracekb.client import KBClient, soma

with KBClient("http://127.0.0.1:8000", token) as kb:
    kb.tell('kb_project(triple(tracebot:canister_1, tracebot:hasColor, "white"))')
    kb.ask("triple(tracebot:canister_1, P, O)").solutions

    with kb.episode("sterility-test-42") as ep:
        @ep.traceable(task=soma.Grasping, participants=["canister_1"])
        def grasp(obj, force=3.0): ...
        grasp("canister_1")
        ep.verify("canister_grasped", True, score=0.97, participants=["canister_1"])
```

Modules: `values` (Python values to query text and back), `namespaces`, `errors`, `results`,
`retry`, `outbox`, `blobs` (evidence and its spool), `neem` (the tells that record episodes and actions), `tracing`
(episodes, `traceable`, `verify`), `sync_client`, `async_client`.
"""

from .async_client import AsyncKBClient
from .blobs import Blob
from .errors import ActionNotFeasible, FeasibilityWarning, KBError, UnknownClassError, UnknownClassWarning
from .namespaces import Namespace, dul, owl, rdf, rdfs, soma, tracebot, xsd
from .outbox import Outbox
from .results import AskResult, SignerInfo, TellResult, TokenInfo, TokenResult
from .sync_client import KBClient
from .tracing import Action, AsyncEpisode, Episode, Traceable, current_action, current_episode, traceable
from .values import IRI, Term, TypedLiteral, Var, from_json, resource, to_text

__all__ = [
    "Action", "ActionNotFeasible", "AskResult", "AsyncEpisode", "Blob", "AsyncKBClient", "Episode",
    "FeasibilityWarning", "IRI", "KBClient", "KBError",
    "Namespace", "Outbox", "SignerInfo", "TellResult", "Term", "TokenInfo", "TokenResult", "Traceable", "TypedLiteral", "Var",
    "current_action", "current_episode", "dul", "from_json", "owl", "rdf", "rdfs", "resource", "soma",
    "to_text", "tracebot", "traceable", "xsd", "UnknownClassError", "UnknownClassWarning",
]
