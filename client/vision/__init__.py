"""Vision verification (D4.2 §5): is an estimated object pose physically plausible, does it
agree with what the camera sees, and is the object where the process step needs it?

Inputs: a pose estimate from any perception module (`poses`), the object's model from
primitives or a triangle mesh (`models`), camera intrinsics (`Camera`), and an `Observation`
(a detection mask, and/or edges of an RGB or depth image, and/or depth).

Checks, each returning a `Verdict` (result, score in [0, 1] with 0.5 at the tolerance,
metrics, evidence): `check_plausibility` (signed distance fields: resting on the support,
no interpenetration, stable), `check_silhouette` (IoU, chamfer distance on edges, depth
agreement), `refine_pose` (optimise from the estimate; no converged optimum near it is
evidence against it), `check_relative_pose` (Table 3.1, e.g. the canister seated in the
drain tray) and `check_placement` (all but refinement, combined). `tell_verdict` records a
verdict in TraceKB as a verification action (`client.vision.verify`).
Synthetic scenes for tests and benchmarks: `synthetic`.
"""

from . import models, poses, synthetic
from .camera import Camera
from .edges import contour, depth_edges, image_edges
from .observation import Observation
from .placement import check_placement
from .plausibility import check_plausibility
from .poses import make_pose, perturb, pose_error
from .refine import Refinement, refine_pose
from .relative import check_relative_pose
from .render import Rendering, render, render_visible
from .scene import Placed, Plane, Scene
from .silhouette import check_silhouette, iou
from .verdict import Evidence, Verdict, combine
from .verify import atell_verdict, tell_verdict

__all__ = [
    "Camera", "Evidence", "Observation", "Placed", "Plane", "Refinement", "Rendering", "Scene", "Verdict",
    "atell_verdict", "check_placement", "check_plausibility", "check_relative_pose", "check_silhouette",
    "combine", "contour", "depth_edges", "image_edges", "iou", "make_pose", "models", "perturb", "pose_error",
    "poses", "refine_pose", "render", "render_visible", "synthetic", "tell_verdict",
]
