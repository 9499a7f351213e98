"""Telling tactile verdicts to TraceKB: the glue between a detector and `Episode.verify`.

A verdict becomes one verification action (`Episode.verify`): a sub-event of the action that
runs, typed `tracebot:Verify` and the verification class of its task (e.g.
`tracebot:DetectClampClosure`), with `tracebot:hasVerificationResult`,
`tracebot:hasVerificationScore`, the modality `"tactile"`, the model and its version as
parameters, and as evidence, stored by digest, the verdict's JSON and the raw recording it was
computed from (`tracebot:hasEvidence "sha256:<hex>"`). When the verified action is given, the
verified action's link (`isVerifiedBy`, closed: this is its verification) comes in a second tell
together with the model's provenance (`tracebot:modelDigest`, `tracebot:trainedOn`,
`tracebot:trainingDataDigest`, `client.neem.provenance_facts`), so no reader ever sees the link
without the provenance (a service in GMP mode lets a verdict of an unvalidated model decide
nothing, and must never see one undecorated); a tell before them may type the action with its
process step (e.g. `tracebot:CloseClamp`), so the rules of `rules/tracebot-process.swrl` decide
`is_successful` from it.

```python
recorder = SegmentRecorder(["finger_r_distal"])          # the sensor driver pushes into it
with kb.episode("sterility-test-42") as ep:
    verifier = TactileVerifier(ep, ClampDetector(), recorder)
    with ep.traceable(task="tracebot:ClosingClamp", participants=["clamp_1"]) as action:
        with verifier.watch(action, participants=["clamp_1"]) as check:
            robot.close_clamp()                          # buffered meanwhile
    check.verdict.result                                 # also told to the KB
```
"""

from __future__ import annotations

import inspect
import json
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

from .. import neem
from ..blobs import Blob
from ..tracing import VERIFICATION_TASK
from ..values import IRI, resource
from .detector import Verdict
from .recording import Recording, SegmentRecorder

if TYPE_CHECKING:
    from ..tracing import Action, AsyncEpisode, Episode

RECORDING_MEDIA_TYPE = "application/vnd.tracekb.tactile-recording+npz"
VERDICT_MEDIA_TYPE = "application/json"

# The process ontology's verification and step classes for each detector (Table 3.1).
VERIFICATION_CLASSES = {
    "clamp_click": "tracebot:DetectClampClosure",
    "needle_insertion": "tracebot:VerifyNeedleForceProfile",
}
STEP_CLASSES = {
    "clamp_click": "tracebot:CloseClamp",
    "needle_insertion": "tracebot:InsertNeedleIntoBottle",
}
TACTILE_VERIFICATION = "tracebot:TactileVerification"
# The world-state kind of each detector's verdict (tracing.VERDICT_FLUENTS): the fluents it sets.
FLUENT_KINDS = {
    "grasp_presence": "grasp",
    "slip": "slip",
}


class Detector(Protocol):
    def detect(self, recording: Recording) -> Verdict: ...


def _evidence(verdict: Verdict, recording: Recording | None) -> list[Blob]:
    items = [Blob(json.dumps(verdict.evidence(), sort_keys=True, default=float).encode(), VERDICT_MEDIA_TYPE)]
    if recording is not None:
        items.append(Blob(recording.to_bytes(), RECORDING_MEDIA_TYPE))
    return items


def _parameters(verdict: Verdict) -> dict[str, Any]:
    parameters: dict[str, Any] = {"model": verdict.model, "model_version": verdict.model_version,
                                  "detector": verdict.detector, "label": verdict.label, "modality": "tactile"}
    if "sensor_id" in verdict.details:
        parameters["sensor_id"] = verdict.details["sensor_id"]
    return parameters


def _verification_class(verdict: Verdict, verification_class: str | None) -> str:
    return verification_class or VERIFICATION_CLASSES.get(verdict.detector, TACTILE_VERIFICATION)


def _classes(verdict: Verdict, verifies: Action | IRI | str | None, step_class: str | None,
             verification_class: str | None) -> list[str]:
    """The classes a verdict's tells name: the verification task, its class, the step's class."""
    step = "" if verifies is None else STEP_CLASSES.get(verdict.detector, "") if step_class is None else step_class
    return [VERIFICATION_TASK, _verification_class(verdict, verification_class), *([step] if step else [])]


def _step(verdict: Verdict, verifies: Action | IRI | str | None, step_class: str | None) -> str | None:
    """The tell typing the verified action with its process step, if there is one to type."""
    if verifies is None:
        return None
    step = STEP_CLASSES.get(verdict.detector, "") if step_class is None else step_class
    if not step:
        return None
    target = resource(getattr(verifies, "iri", verifies))
    return f"kb_project([has_type({target}, {resource(step)})])"


def _kind(verdict: Verdict, kind: str | None) -> str | None:
    """The verdict's world-state kind: the detector's unless given (`""`: none)."""
    return FLUENT_KINDS.get(verdict.detector) if kind is None else (kind or None)


def _decoration(verdict: Verdict, action: IRI, verifies: Action | IRI | str | None) -> str | None:
    """The tell after the verification: the model's provenance and the link to the verified action."""
    facts = neem.provenance_facts(action, dict(verdict.provenance))
    if verifies is not None:
        facts += neem.verification_link(getattr(verifies, "iri", verifies), action)
    return neem.project(facts) if facts else None


def tell_verdict(episode: Episode, verdict: Verdict, *, recording: Recording | None = None,
                 verifies: Action | IRI | str | None = None, step_class: str | None = None,
                 verification_class: str | None = None, participants: Sequence[str] = (),
                 name: str | None = None, begin: float | None = None, end: float | None = None,
                 kind: str | None = None) -> IRI:
    """Record `verdict` as a verification action of `episode` (see the module docstring); returns its IRI.

    `verifies` is the verified action (the `Action` of `ep.traceable`, or its IRI);
    `step_class` types it with its process step (default: the detector's, e.g.
    `tracebot:CloseClamp`, when `verifies` is given; pass `""` for none). `verification_class`
    defaults to the detector's class in the process ontology, else `tracebot:TactileVerification`.
    `kind` is what the verdict says about the run's world state (`tracing.VERDICT_FLUENTS`):
    by default the detector's (`"grasp"` for the grasp check, `"slip"` for the slip model, none
    for the others; pass `""` for none), setting fluents about each of `participants`.
    Every tell goes through the client's durable outbox, like every traced tell.
    """
    if inspect.iscoroutinefunction(episode.verify):
        raise TypeError("tell_verdict needs a KBClient episode; with an AsyncKBClient use atell_verdict")
    episode.check_classes(*_classes(verdict, verifies, step_class, verification_class))  # before any tell
    step = _step(verdict, verifies, step_class)
    if step is not None:
        episode.client.record(step)
    action = episode.verify(name or verdict.detector, verdict.result, verdict.score, _evidence(verdict, recording),
                            participants=participants, parameters=_parameters(verdict), begin=begin, end=end,
                            types=[_verification_class(verdict, verification_class)],
                            kind=_kind(verdict, kind))
    decoration = _decoration(verdict, action, verifies)
    if decoration is not None:
        episode.client.record(decoration)
    return action


async def atell_verdict(episode: AsyncEpisode, verdict: Verdict, *, recording: Recording | None = None,
                        verifies: Action | IRI | str | None = None, step_class: str | None = None,
                        verification_class: str | None = None, participants: Sequence[str] = (),
                        name: str | None = None, begin: float | None = None, end: float | None = None,
                        kind: str | None = None) -> IRI:
    """`tell_verdict` for an `AsyncKBClient` episode."""
    await episode.check_classes(*_classes(verdict, verifies, step_class, verification_class))
    step = _step(verdict, verifies, step_class)
    if step is not None:
        await episode.client.record(step)
    action = await episode.verify(name or verdict.detector, verdict.result, verdict.score,
                                  _evidence(verdict, recording), participants=participants,
                                  parameters=_parameters(verdict), begin=begin, end=end,
                                  types=[_verification_class(verdict, verification_class)],
                                  kind=_kind(verdict, kind))
    decoration = _decoration(verdict, action, verifies)
    if decoration is not None:
        await episode.client.record(decoration)
    return action


@dataclass
class Check:
    """What `TactileVerifier.watch` yields: after the block, the recording, verdict and action IRI."""

    recording: Recording | None = None
    verdict: Verdict | None = None
    action: IRI | None = None


class TactileVerifier:
    """A segment recorder, a detector and an episode: record a task, detect, tell the KB."""

    def __init__(self, episode: Episode, detector: Detector, recorder: SegmentRecorder, *,
                 step_class: str | None = None, verification_class: str | None = None,
                 keep_recording: bool = True) -> None:
        self.episode = episode
        self.detector = detector
        self.recorder = recorder
        self.step_class = step_class
        self.verification_class = verification_class
        self.keep_recording = keep_recording

    def verify(self, recording: Recording, verifies: Action | IRI | str | None = None,
               participants: Sequence[str] = ()) -> Check:
        """Detect on a finished recording and tell the verdict (`detect`'s refusals, e.g. of a
        session of several trials or of another sample rate, propagate: nothing is told)."""
        verdict = self.detector.detect(recording)
        begin = recording.start_time or None
        end = None if begin is None else begin + recording.duration
        action = tell_verdict(self.episode, verdict, recording=recording if self.keep_recording else None,
                              verifies=verifies, step_class=self.step_class,
                              verification_class=self.verification_class, participants=participants,
                              begin=begin, end=end)
        return Check(recording, verdict, action)

    @contextmanager
    def watch(self, verifies: Action | IRI | str | None = None, participants: Sequence[str] = ()) -> Iterator[Check]:
        """Activate the recorder for the block; on leaving it, detect and tell.

        When the block raised, whatever was recorded is still verified and told, and the
        block's exception propagates (a detection error is added to it as a note). When it did
        not, a segment the detector cannot judge (e.g. nothing was recorded) raises
        `RecordingError`: the verification the program asked for did not happen.
        """
        check = Check()
        self.recorder.start()
        try:
            yield check
        except BaseException as exc:
            recording = self.recorder.stop()
            if recording.piezo.shape[1] or recording.frames.shape[1]:
                try:
                    self._fill(check, recording, verifies, participants)
                except Exception as error:
                    exc.add_note(f"the tactile verification of the segment failed too: {error!r}")
            raise
        self._fill(check, self.recorder.stop(), verifies, participants)

    def _fill(self, check: Check, recording: Recording, verifies: Action | IRI | str | None,
              participants: Sequence[str]) -> None:
        done = self.verify(recording, verifies, participants)
        check.recording, check.verdict, check.action = done.recording, done.verdict, done.action
