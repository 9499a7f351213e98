"""Grasp-presence verification from the piezoresistive patches and the finger kinematics (D4.2 4.3).

Counting activated sensels says that the phalanges touch *something*; it cannot tell an object
from the other finger. Placing every activated sensel in 3-D in the gripper frame, from the
joint positions, can: when the fingers press on each other, the sensel clouds of the two
fingers overlap; when they hold an object, the object's width keeps them apart.

The kinematics are those of `Gripper` (two fingers, two phalanges each, one 8x8 patch per
phalanx on its inner face); a lab with another hand writes its own `sensel_positions` with the
same contract: patch frames and joints in, (P, 8, 8, 3) millimetres in the gripper frame out.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass

import numpy as np

from .detector import Verdict
from .recording import Recording, RecordingError


@dataclass(frozen=True)
class Gripper:
    """A two-finger gripper, each finger with a proximal and a distal phalanx in the x-z plane.

    Finger bases at x = -base_mm (left, "l") and +base_mm (right, "r"); joint angles rotate a
    phalanx towards the centre; every phalanx carries one 8x8 patch on its inner face, rows
    along the phalanx, columns across it (y). Lengths in millimetres.
    """

    base_mm: float = 30.0
    proximal_mm: float = 45.0
    distal_mm: float = 30.0
    thickness_mm: float = 8.0
    pitch_mm: float = 2.5
    patches: tuple[str, ...] = ("l_proximal", "l_distal", "r_proximal", "r_distal")


GRASP_STATES = ("held", "fingers_touching", "no_contact")


@dataclass(frozen=True)
class PhalanxContact:
    """What one patch senses: how many sensels are activated and how hard."""

    patch: str
    active: int
    total: float
    peak: float


@dataclass(frozen=True)
class GraspVerdict:
    """`state` is `held`, `fingers_touching` or `no_contact`; `held` is the verified condition."""

    state: str
    score: float
    phalanges: tuple[PhalanxContact, ...]
    overlap: float          # share of the smaller finger cloud lying on the other finger's cloud
    gap_mm: float           # closest distance between the two fingers' activated sensels (inf if one is empty)

    @property
    def held(self) -> bool:
        return self.state == "held"

    def evidence(self) -> dict[str, object]:
        return {"state": self.state, "score": self.score, "overlap": self.overlap,
                "gap_mm": None if not np.isfinite(self.gap_mm) else self.gap_mm,
                "phalanges": [p.__dict__ for p in self.phalanges]}


def sensel_positions(joints: np.ndarray, gripper: Gripper = Gripper()) -> np.ndarray:
    """Sensel centres of the 4 patches, (4, 8, 8, 3) mm in the gripper frame.

    `joints` = (left proximal, left distal, right proximal, right distal) in radians, positive
    towards the centre. x points from the left finger to the right one, z along the fingers.
    """
    joints = np.asarray(joints, dtype=float).reshape(4)
    out = np.empty((4, 8, 8, 3))
    cols = (np.arange(8) - 3.5) * gripper.pitch_mm
    for finger, side in ((0, -1.0), (1, 1.0)):
        q1, q2 = joints[2 * finger], joints[2 * finger + 1]
        origin = np.array([side * gripper.base_mm, 0.0, 0.0])
        for link, (theta, length) in enumerate(((q1, gripper.proximal_mm), (q1 + q2, gripper.distal_mm))):
            direction = np.array([-side * np.sin(theta), 0.0, np.cos(theta)])
            normal = np.array([-side * np.cos(theta), 0.0, -np.sin(theta)])   # the inner face
            rows = (np.arange(8) + 0.5) / 8 * length
            face = origin + gripper.thickness_mm / 2 * normal
            out[2 * finger + link] = (face[None, None, :] + rows[:, None, None] * direction[None, None, :]
                                      + cols[None, :, None] * np.array([0.0, 1.0, 0.0])[None, None, :])
            origin = origin + length * direction
    return out


@dataclass(frozen=True)
class GraspChecker:
    """Decides the grasp state from one frame per patch and the joints.

    A sensel is activated when it reads more than `threshold` above the patch's `tare` (its
    no-contact frame, zero if none). Fewer than `min_active` activated sensels in all is no
    contact; otherwise the fingers touch each other when at least `min_overlap` of the smaller
    finger's activated sensels lie within `touch_mm` of the other finger's.
    """

    gripper: Gripper = Gripper()
    threshold: float = 25.0
    min_active: int = 3
    touch_mm: float = 3.0
    min_overlap: float = 0.5

    def check(self, frames: np.ndarray, joints: np.ndarray, tare: np.ndarray | None = None) -> GraspVerdict:
        frames = np.asarray(frames, dtype=float)
        if frames.shape != (len(self.gripper.patches), 8, 8):
            raise ValueError(f"frames must have shape ({len(self.gripper.patches)}, 8, 8), not {frames.shape}")
        pressure = frames - (0.0 if tare is None else np.asarray(tare, dtype=float))
        active = pressure > self.threshold
        phalanges = tuple(PhalanxContact(name, int(active[i].sum()), float(pressure[i][active[i]].sum()),
                                         float(pressure[i].max())) for i, name in enumerate(self.gripper.patches))
        count = int(active.sum())
        if count < self.min_active:
            return GraspVerdict("no_contact", 1.0 - count / self.min_active, phalanges, 0.0, float("inf"))
        points = sensel_positions(joints, self.gripper)
        left = points[:2][active[:2]]
        right = points[2:][active[2:]]
        if len(left) == 0 or len(right) == 0:
            # one finger presses something the other does not touch: not each other
            return GraspVerdict("held", 1.0, phalanges, 0.0, float("inf"))
        distances = np.linalg.norm(left[:, None, :] - right[None, :, :], axis=2)
        axis = 1 if len(left) <= len(right) else 0
        overlap = float((distances.min(axis=axis) <= self.touch_mm).mean())
        gap = float(distances.min())
        if overlap >= self.min_overlap:
            return GraspVerdict("fingers_touching", overlap, phalanges, overlap, gap)
        return GraspVerdict("held", 1.0 - overlap, phalanges, overlap, gap)

    @property
    def model_version(self) -> str:
        """`grasp-geometry@<digest of the gripper and thresholds>`: what a verdict records."""
        text = json.dumps(asdict(self), sort_keys=True)
        return f"grasp-geometry@{hashlib.sha256(text.encode()).hexdigest()[:12]}"

    def detect(self, recording: Recording) -> Verdict:
        """The verdict "the object is held" on a recording's last frame (one patch per phalanx, in
        `gripper.patches` order, with the joints); the first frame of the recording is the tare."""
        if len(recording.sensor_ids) != len(self.gripper.patches):
            raise RecordingError(f"grasp check needs {len(self.gripper.patches)} patches "
                                 f"({', '.join(self.gripper.patches)}), the recording has {len(recording.sensor_ids)}")
        if recording.frames.shape[1] < 2 or recording.joints.shape[1] != 4:
            raise RecordingError("grasp check needs at least two frames and 4 joint positions per frame")
        result = self.check(recording.frames[:, -1], recording.joints[-1], tare=recording.frames[:, 0])
        return Verdict("grasp_presence", result.held, result.score, result.state, "grasp-geometry",
                       self.model_version, {**result.evidence(), "sensor_ids": list(recording.sensor_ids)})


__all__ = ["GRASP_STATES", "GraspChecker", "Gripper", "GraspVerdict", "PhalanxContact", "sensel_positions"]
