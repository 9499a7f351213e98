"""Telling vision verdicts to TraceKB.

`tell_verdict(ep, verdict, ...)` records one verdict through `Episode.verify`: a verification
action (a sub-event of the running traced action) with `tracebot:hasVerificationResult`, its
score, the check, its version and every metric as parameters, and each piece of evidence
(masks as `.npz`, poses as JSON) uploaded and linked by its SHA-256 digest. With `verifies`,
the verification also becomes *the* verification of a process step (`isVerifiedBy`, closed,
typed with `verification_class`, e.g. `tracebot:VerifyCanisterPose`), so the process rules
(rules/tracebot-process.swrl) decide the step's success from it.
"""

from __future__ import annotations

from collections.abc import Sequence

from ..blobs import Blob
from ..tracing import AsyncEpisode, Episode
from ..values import IRI
from .verdict import Verdict


def _types(verification_class: str | None) -> list[str]:
    return [] if verification_class is None else [verification_class]


def _evidence(verdict: Verdict) -> list[Blob]:
    return [Blob(e.data, media_type=e.media_type) for e in verdict.evidence]


def tell_verdict(episode: Episode, verdict: Verdict, *, name: str | None = None, participants: Sequence[str] = (),
                 verifies: str | None = None, verification_class: str | None = None, kind: str | None = None) -> IRI:
    """Record `verdict` in `episode` (see the module docstring); returns the verification action.

    `name` labels the action (default: the check's name); `participants` are what was verified
    (IRIs or names); `verifies` the process step it verifies; `verification_class` types it;
    `kind` (e.g. `"grasp"`, `"graspable"`) makes it set the run's fluents about the participants
    (`tracing.VERDICT_FLUENTS`).
    Durable like every traced tell: one tell, queued in the client's outbox (and its evidence
    in the blob spool) while the KB is unreachable."""
    return episode.verify(name or verdict.check, verdict.result, verdict.score, _evidence(verdict),
                          participants=participants, parameters=verdict.parameters(),
                          verifies=verifies, types=_types(verification_class), kind=kind)


async def atell_verdict(episode: AsyncEpisode, verdict: Verdict, *, name: str | None = None,
                        participants: Sequence[str] = (), verifies: str | None = None,
                        verification_class: str | None = None, kind: str | None = None) -> IRI:
    """`tell_verdict` for an `AsyncEpisode`."""
    return await episode.verify(name or verdict.check, verdict.result, verdict.score, _evidence(verdict),
                                participants=participants, parameters=verdict.parameters(),
                                verifies=verifies, types=_types(verification_class), kind=kind)
