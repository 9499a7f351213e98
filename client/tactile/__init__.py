"""Tactile verification clients (D4.2 section 4) for a Tactipatch-like hybrid sensor.

Modules, one job each:

- `recording`: the annotated on-disk format, its loader, the `SegmentRecorder`;
- `simulator`: the seeded physical signal simulator (tests and benchmarks; not real data);
- `baselines`: one-feature threshold baselines and Wilson intervals (what a detector must beat);
- `preprocessing`: the peak window / low-pass / decimation pipeline and the slip spectra;
- `model`: the versioned detector models with pure-NumPy inference;
- `train`: PyTorch training (imported only when training: `pip install 'tracekb[train]'`);
- `clamp`, `needle`, `grasp`, `slip`: the four verifications;
- `verify`: telling a verdict to TraceKB as a traceable verification action, with its model's provenance;
- `validation`: the validation report of a model on a lab's recordings;
- `cli`: `tracekb tactile inspect|detect|simulate|train|validate`.
"""

from .clamp import ClampDetector
from .detector import Verdict
from .grasp import GraspChecker
from .model import EventModel, SimulatedModelWarning, SlipModel, load_default
from .needle import NeedleDetector
from .recording import Recording, RecordingError, Segment, SegmentRecorder, load
from .slip import SlipMonitor
from .verify import TactileVerifier, atell_verdict, tell_verdict

__all__ = ["ClampDetector", "EventModel", "GraspChecker", "NeedleDetector", "Recording", "RecordingError",
           "Segment", "SegmentRecorder", "SimulatedModelWarning", "SlipModel", "SlipMonitor", "TactileVerifier",
           "Verdict", "atell_verdict", "load", "load_default", "tell_verdict"]
