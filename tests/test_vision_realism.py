"""The vision checks nearer real data (issue 19, item 3): estimate errors near the tolerance,
observations of a real part that differs from the model, and the edge path on synthetic
transparent objects. Synthetic scenes (client/vision/synthetic.py), seeds 30-99 of the tests'.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from bench import vision as bench
from tracekb.client.vision import (
    Observation,
    check_relative_pose,
    check_silhouette,
    pose_error,
    refine_pose,
    render_visible,
    synthetic,
)
from tracekb.client.vision.synthetic import Mismatch

CAN_AXIS = (0.0, 0.0, 1.0)


# --- near the tolerance --------------------------------------------------------------------

@pytest.mark.parametrize("kind, size, index", [("translation", 0.0023, 0), ("rotation", 4.5, 1),
                                               ("floating", 0.002, 0), ("sunk", 0.001, 0)])
def test_a_magnitude_sets_the_error_exactly(kind, size, index) -> None:
    s = synthetic.make_scene(40, kind, magnitude=size)
    assert pose_error(s.estimate, s.truth.target.pose, CAN_AXIS)[index] == pytest.approx(size, rel=1e-6)


def test_a_magnitude_is_refused_for_other_kinds_and_bad_sizes() -> None:
    for kind, size in (("neighbour", 0.001), ("correct", 0.001), ("translation", -1.0), ("rotation", float("nan"))):
        with pytest.raises(ValueError, match="magnitude"):
            synthetic.make_scene(41, kind, magnitude=size)


def test_relative_pose_draws_the_line_at_the_tolerance() -> None:
    """The metric check judges right on both sides of the tolerance, however near."""
    for seed in (42, 43, 44):
        for ratio in (0.5, 0.9, 1.1, 2.0):
            for kind, tol in (("translation", 0.003), ("rotation", 3.0)):
                s = synthetic.make_scene(seed, kind, magnitude=ratio * tol)
                verdict = check_relative_pose(s.scene().target, s.tray, "seat_1")
                assert verdict.result is (ratio < 1), (seed, kind, ratio)
                assert (verdict.score >= 0.5) is (ratio < 1)


def test_refinement_confirms_a_quarter_of_the_tolerance_and_refutes_three_times_it() -> None:
    small = synthetic.make_scene(45, "translation", magnitude=0.25 * 0.003)
    large = synthetic.make_scene(46, "translation", magnitude=3 * 0.003)
    for s, expected in ((small, True), (large, False)):
        r = refine_pose(s.scene().target, s.observation, s.truth, occluders=s.occluders)
        assert r.converged and r.verdict.result is expected
        assert pose_error(r.pose, s.truth.target.pose, CAN_AXIS)[0] < 0.003


def test_the_accuracy_curve_has_a_row_per_size_and_plots_each_check() -> None:
    curve = bench.near_tolerance(1, 0)
    for axis, rows in curve.items():
        assert [row["ratio"] for row in rows] == list(bench.RATIOS)
        assert all(row["relative_pose"] == 1.0 for row in rows)  # exact on both sides
        assert all(0.0 <= row[c] <= 1.0 for row in rows for c in ("plausibility", "silhouette", "placement"))
        svg = ET.fromstring(bench.curve_svg(rows, axis, "3 mm"))
        lines = svg.findall("{http://www.w3.org/2000/svg}polyline")
        assert len(lines) == 4  # plausibility, silhouette, relative pose, placement (no refinement asked)
        assert all(len(line.get("points").split()) == len(bench.RATIOS) for line in lines)


# --- model mismatch ------------------------------------------------------------------------

def test_the_real_part_has_the_mismatched_shape() -> None:
    part = synthetic.real_canister(Mismatch(radius=1.05, height=0.97, taper=0.1))
    lo, hi = part.mesh.bounds
    assert hi[0] == pytest.approx(synthetic.CANISTER_RADIUS * 1.05, rel=0.01)
    assert hi[2] - lo[2] == pytest.approx(synthetic.CANISTER_HEIGHT * 0.97)
    top = part.mesh.vertices[np.isclose(part.mesh.vertices[:, 2], hi[2])]
    assert np.hypot(top[:, 0], top[:, 1]).max() == pytest.approx(synthetic.CANISTER_RADIUS * 1.05 * 0.9, rel=0.01)
    assert part.mesh.is_watertight
    with pytest.raises(ValueError, match="possible"):
        synthetic.real_canister(Mismatch(taper=1.0))


def test_a_mismatched_part_changes_the_observation_not_the_truth() -> None:
    ious = []
    for m in (None, Mismatch(radius=1.02), Mismatch(radius=1.05, height=0.97), Mismatch(radius=1.10, height=1.05)):
        s = synthetic.make_scene(47, "correct", mismatch=m)
        assert s.truth.target.model.name == "canister"
        v = check_silhouette(s.scene().target, s.observation, occluders=s.occluders)
        ious.append(v.metrics["iou"])
        if m is None or m.radius <= 1.02:
            assert v.result  # a part within a few per cent of its model still passes
        if m is not None and m.radius >= 1.10:
            assert not v.result  # a part 10 % off is not what the model says
    assert ious == sorted(ious, reverse=True) and ious[0] - ious[-1] > 0.05


# --- transparent objects (D4.2 fig. 5.3) ---------------------------------------------------

def _transparent(seed: int, kind: str, **image: float):
    s = synthetic.make_scene(seed, kind)
    picture = synthetic.transparent_image(s, seed, **image)
    observation = Observation.from_image(s.observation.camera, picture, threshold=0.3)
    assert observation.mask is None  # no usable mask: the edges are all there is
    return s, refine_pose(s.scene().target, observation, s.truth, occluders=s.occluders), picture


def test_the_transparent_image_refracts_the_background_and_has_a_weak_rim() -> None:
    s = synthetic.make_scene(30, "correct")
    clear = synthetic.transparent_image(s, 30, noise=0.0)
    still = synthetic.transparent_image(s, 30, refraction=0.0, rim=0.0, noise=0.0)
    inside = render_visible(s.truth.target, s.observation.camera, s.occluders).mask
    assert np.array_equal(clear[~inside], still[~inside])      # the background is untouched outside
    assert not np.allclose(clear[inside], still[inside])       # and distorted through the object
    contrast = abs(float(clear[inside].mean() - clear[~inside].mean()))
    assert contrast < 0.1                                      # no region to segment: no mask


def test_edge_refinement_on_a_transparent_canister() -> None:
    s, r, _ = _transparent(30, "correct")
    assert r.converged and r.verdict.result
    assert "optimum.silhouette.iou" not in r.verdict.metrics
    s, r, _ = _transparent(32, "translation")
    assert r.converged and not r.verdict.result
    assert pose_error(r.pose, s.truth.target.pose, CAN_AXIS)[0] < 0.004


def test_weak_edges_never_confirm_a_wrong_estimate() -> None:
    """With a rim of 5 % contrast in a textured background the optimum may be lost: the check
    then says no, it never confirms a shifted estimate."""
    for seed in (32, 33):
        _, r, _ = _transparent(seed, "translation", rim=0.05)
        assert not r.verdict.result
