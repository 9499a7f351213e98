"""The vision checks (client/vision/): geometry, rendering, plausibility, silhouette,
refinement and relative pose, on exact cases and on seeded synthetic scenes.

Seeds 0-99 belong to the tests; the bench (bench/vision.py) uses seeds from 10,000 on.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from tracekb.client.vision import (
    Camera,
    Observation,
    Placed,
    Plane,
    Scene,
    check_placement,
    check_plausibility,
    check_relative_pose,
    check_silhouette,
    combine,
    contour,
    depth_edges,
    image_edges,
    iou,
    make_pose,
    models,
    perturb,
    pose_error,
    refine_pose,
    render,
    render_visible,
    synthetic,
)
from tracekb.client.vision.verdict import Verdict, read_masks, tolerance_score

CAN = synthetic.canister()
TABLE = Plane.horizontal(0.0)
ON_TABLE = make_pose((0.0, 0.0, synthetic.CANISTER_HEIGHT / 2))


def front_camera(distance: float = 0.5) -> Camera:
    """Looking along -y at the origin from `distance`, 640×480, fx = fy = 600."""
    return Camera.look_at((0.0, distance, 0.0), (0.0, 0.0, 0.0), fx=600)


# --- poses, models, camera ------------------------------------------------------------------

def test_pose_error_ignores_spin_about_a_symmetry_axis() -> None:
    a = make_pose((0.1, 0.0, 0.0))
    spun = perturb(a, rotvec=(0.0, 0.0, 1.0))
    assert pose_error(a, spun)[1] == pytest.approx(np.degrees(1.0))
    assert pose_error(a, spun, symmetry_axis=(0, 0, 1)) == pytest.approx((0.0, 0.0), abs=1e-6)
    tilted = perturb(a, (0.0, 0.0, 0.002), rotvec=(np.radians(4), 0.0, 0.0))
    assert pose_error(a, tilted, symmetry_axis=(0, 0, 1)) == pytest.approx((0.002, 4.0))


@pytest.mark.parametrize("bad", [np.eye(3), np.full((4, 4), np.nan), np.diag([2.0, 1, 1, 1]),
                                 np.diag([-1.0, 1, 1, 1])])
def test_a_pose_that_is_not_rigid_is_refused(bad) -> None:
    with pytest.raises(ValueError, match="pose"):
        Placed(CAN, bad)


def test_primitive_fields_are_exact() -> None:
    b = models.box("b", (0.2, 0.1, 0.04))
    pts = np.array([[0, 0, 0], [0.15, 0, 0], [0.1, 0.05, 0.02], [0.13, 0.09, 0.0], [0.09, 0, 0]])
    assert b.sdf(pts) == pytest.approx([-0.02, 0.05, 0.0, np.hypot(0.03, 0.04), -0.01])
    c = models.cylinder("c", 0.025, 0.08)
    assert c.sdf(np.array([[0, 0, 0], [0.035, 0, 0], [0, 0, 0.05], [0.03, 0, 0.04]])) == pytest.approx(
        [-0.025, 0.01, 0.01, 0.005])
    assert c.symmetry_axis == (0.0, 0.0, 1.0)


def test_a_mesh_field_matches_the_exact_one_and_a_leaky_mesh_is_refused(tmp_path) -> None:
    mesh = trimesh.creation.box(extents=(0.1, 0.06, 0.04))
    path = tmp_path / "part.stl"
    mesh.export(path)
    sampled = models.load("part", path, sdf_resolution=40)
    exact = models.box("part", (0.1, 0.06, 0.04))
    pad = 0.01  # the grid covers the bounds plus 10 % of the longest side
    pts = np.random.default_rng(0).uniform(-1, 1, (500, 3)) * (0.05 + pad, 0.03 + pad, 0.02 + pad)
    step = 0.12 / 39
    assert np.abs(sampled.sdf(pts) - exact.sdf(pts)).max() < step
    assert np.abs(sampled.sdf(pts) - exact.sdf(pts)).mean() < step / 10
    far = np.array([[0.2, 0.0, 0.0], [0.0, -0.3, 0.1]])
    assert np.all(sampled.sdf(far) >= exact.sdf(far) - 1e-6)  # beyond the grid: an upper bound
    assert models.load("part", path).digest == sampled.digest != exact.digest  # STL is float32
    leaky = mesh.copy()
    leaky.update_faces(np.arange(len(leaky.faces)) > 0)
    with pytest.raises(ValueError, match="watertight"):
        models.from_mesh("leaky", leaky)
    with pytest.raises(ValueError, match="cannot read"):
        models.load("missing", tmp_path / "missing.stl")


def test_a_compound_field_is_the_union() -> None:
    tray = synthetic.drain_tray()
    seat = tray.frame("seat_1")
    inside_plate = np.array([[0.0, 0.0, 0.0]])
    assert tray.sdf(inside_plate)[0] == pytest.approx(-synthetic.PLATE[2] / 2)
    in_the_seat = seat[:3, 3] + (0, 0, -synthetic.CANISTER_HEIGHT / 2 + 0.005)  # 5 mm above the plate
    assert tray.sdf(in_the_seat[None])[0] == pytest.approx(synthetic.COLLAR_INNER, abs=0.001) or \
        tray.sdf(in_the_seat[None])[0] == pytest.approx(0.005)


def test_projection_crop_and_scale_agree() -> None:
    cam = Camera.from_matrix([[600, 0, 320], [0, 610, 240], [0, 0, 1]], 640, 480)
    points = np.array([[0.0, 0.0, 1.0], [0.1, -0.05, 0.5]])
    uv, z = cam.project(points)
    assert uv[0] == pytest.approx((320, 240)) and z == pytest.approx((1.0, 0.5))
    assert uv[1] == pytest.approx((320 + 120, 240 - 61))
    assert cam.crop(100, 50, 200, 200).project(points)[0] == pytest.approx(uv - (100, 50))
    assert cam.scaled(0.5).project(points)[0] == pytest.approx((uv + 0.5) * 0.5 - 0.5)
    with pytest.raises(ValueError):
        Camera(0, 600, 320, 240, 640, 480)


# --- rendering and edges --------------------------------------------------------------------

def test_a_box_renders_with_its_projected_size_and_depth() -> None:
    cam = front_camera(0.5)
    b = models.box("b", (0.1, 0.02, 0.05))  # its front face (y = +0.01) is 0.49 m away
    r = render(b, np.eye(4), cam)
    expected = (0.1 * 600 / 0.49) * (0.05 * 600 / 0.49)
    assert np.count_nonzero(r.mask) == pytest.approx(expected, rel=0.03)
    assert r.depth[240, 320] == pytest.approx(0.49, abs=1e-6)
    assert np.isinf(r.depth[0, 0])
    x0, y0, x1, y1 = r.box
    assert (x1 - x0) == pytest.approx(0.1 * 600 / 0.49, abs=2) and (y1 - y0) == pytest.approx(0.05 * 600 / 0.49, abs=2)
    assert render(b, make_pose((0, 1.0, 0)), cam).box is None  # behind the camera


def test_an_occluder_in_front_hides_the_target() -> None:
    cam = front_camera(0.5)
    target = Placed(models.box("t", (0.1, 0.02, 0.1)), np.eye(4))
    screen = Placed(models.box("s", (0.05, 0.01, 0.2)), make_pose((0.025, 0.1, 0.0)))  # covers the right half
    full = render_visible(target, cam)
    half = render_visible(target, cam, [screen])
    assert np.count_nonzero(half.mask) == pytest.approx(np.count_nonzero(full.mask) / 2, rel=0.1)
    assert not half.mask[240, 300] and half.mask[240, 340]  # the image's right is the world's -x
    behind = Placed(models.box("s", (0.05, 0.01, 0.2)), make_pose((0.025, -0.1, 0.0)))
    assert np.array_equal(render_visible(target, cam, [behind]).mask, full.mask)


def test_edges_of_masks_depth_and_images() -> None:
    mask = np.zeros((60, 80), dtype=bool)
    mask[10:30, 20:50] = True
    edge = contour(mask)
    assert np.count_nonzero(edge) == 2 * (20 + 30) - 4 and not edge[20, 35]
    depth = np.where(mask, 0.5, 0.8)
    jumps = depth_edges(depth, jump=0.01)
    assert jumps[10, 35] and jumps[9, 35] and not jumps[20, 35] and not jumps[45, 70]
    image = mask * 200.0 + np.random.default_rng(1).normal(0, 3, mask.shape)
    found = np.argwhere(image_edges(image, threshold=0.3))
    assert len(found) > 60
    # every detected edge pixel is within 1.5 px of the true boundary
    assert np.all(np.min(np.abs(found[:, None, :] - np.argwhere(edge)[None]).sum(axis=2), axis=1) <= 2)


# --- plausibility ---------------------------------------------------------------------------

def plausibility(pose, neighbours=(), supports=(TABLE,)):
    return check_plausibility(Scene(Placed(CAN, pose), tuple(supports), tuple(neighbours)))


def test_a_canister_standing_on_the_table_is_plausible() -> None:
    v = plausibility(perturb(ON_TABLE, (0, 0, 0.001)))
    assert v.result and v.score > 0.85
    assert v.metrics["support_gap_m"] == pytest.approx(0.001, abs=2e-4)
    assert v.metrics["stability_margin_m"] == pytest.approx(synthetic.CANISTER_RADIUS, abs=0.002)


def test_floating_and_sinking_are_measured() -> None:
    floating = plausibility(perturb(ON_TABLE, (0, 0, 0.010)))
    assert not floating.result and floating.metrics["support_gap_m"] == pytest.approx(0.010, abs=3e-4)
    sunk = plausibility(perturb(ON_TABLE, (0, 0, -0.005)))
    assert not sunk.result and sunk.metrics["support_penetration_m"] == pytest.approx(0.005, abs=3e-4)
    at_tolerance = plausibility(perturb(ON_TABLE, (0, 0, 0.003)))
    assert at_tolerance.metrics["resting_score"] == pytest.approx(0.5, abs=0.05)


def test_a_canister_balanced_on_its_rim_is_not_stable() -> None:
    tilt = Rotation.from_rotvec([np.radians(45), 0, 0])  # past its tipping angle, atan(r / (h/2)) = 32°
    pose = make_pose((0, 0, 0), tilt)
    lowest = (CAN.surface @ tilt.as_matrix().T)[:, 2].min()
    v = plausibility(perturb(pose, (0, 0, -lowest)))
    assert v.metrics["support_gap_m"] < 1e-3 and v.metrics["support_penetration_m"] < 1e-3
    assert v.metrics["stability_margin_m"] < 0 and not v.result


def test_interpenetrating_canisters_are_refused_both_ways() -> None:
    other = Placed(CAN, perturb(ON_TABLE, (0.045, 0, 0)))  # 5 mm overlap
    v = plausibility(ON_TABLE, [other])
    assert not v.result and v.metrics["penetration_m"] == pytest.approx(0.005, abs=5e-4)
    thin = Placed(models.box("sheet", (0.001, 0.2, 0.2)), make_pose((0.0, 0.0, 0.05)))  # a sheet through it
    assert plausibility(ON_TABLE, [thin]).metrics["penetration_m"] > 0.02
    apart = Placed(CAN, perturb(ON_TABLE, (0.06, 0, 0)))
    assert plausibility(ON_TABLE, [apart]).result


def test_the_seated_canister_rests_on_the_tray_and_a_shift_hits_the_collar() -> None:
    s = synthetic.make_scene(3, "correct")
    assert check_plausibility(s.truth).result
    shifted = check_plausibility(s.scene(perturb(s.truth.target.pose, (0.008, 0, 0))))
    assert not shifted.result and shifted.metrics["support_penetration_m"] > 0.005


# --- silhouette -----------------------------------------------------------------------------

@pytest.mark.parametrize("seed", [0, 1, 2])
def test_silhouette_accepts_the_true_pose_and_refuses_a_shifted_one(seed) -> None:
    s = synthetic.make_scene(seed, "correct")
    good = check_silhouette(s.scene().target, s.observation, occluders=s.occluders)
    assert good.result and good.metrics["iou"] > 0.9 and good.metrics["chamfer_px"] < 1.5
    bad = check_silhouette(s.scene(perturb(s.truth.target.pose, (0.01, 0.0, 0.0))).target, s.observation,
                           occluders=s.occluders)
    assert not bad.result and bad.metrics["chamfer_px"] > 3


def test_silhouette_on_image_edges_and_depth() -> None:
    s = synthetic.make_scene(5, "correct", with_depth=True)
    cam, target = s.observation.camera, s.truth.target
    visible = render_visible(target, cam, s.occluders).mask
    image = np.where(visible, 180.0, 40.0) + np.random.default_rng(5).normal(0, 4, visible.shape)
    from_image = Observation.from_image(cam, image, threshold=0.3)
    assert check_silhouette(target, from_image, occluders=s.occluders).result
    moved = target.moved(perturb(target.pose, (0.0, 0.0, 0.012)))
    assert not check_silhouette(moved, from_image, occluders=s.occluders).result
    good = check_silhouette(target, s.observation, occluders=s.occluders)
    assert good.metrics["depth_inlier_fraction"] > 0.95
    along = target.moved(perturb(target.pose, (cam.pose[:3, 2] * 0.02)))  # 20 mm along the optical axis
    assert check_silhouette(along, s.observation, occluders=s.occluders).metrics["depth_inlier_fraction"] < 0.3


def test_nothing_in_view_scores_zero_and_bad_observations_are_refused() -> None:
    s = synthetic.make_scene(6, "correct")
    gone = s.truth.target.moved(make_pose((5.0, 5.0, 5.0)))
    v = check_silhouette(gone, s.observation)
    assert not v.result and v.score == 0.0
    with pytest.raises(ValueError, match="shape"):
        Observation.from_mask(s.observation.camera, np.zeros((10, 10), dtype=bool))
    with pytest.raises(ValueError, match="no edge"):
        Observation.from_mask(s.observation.camera, np.zeros(s.observation.camera.shape, dtype=bool))
    assert iou(np.zeros((2, 2), bool), np.zeros((2, 2), bool)) == 0.0
    with pytest.raises(ValueError, match="gravity"):
        Scene(s.truth.target, (TABLE,), gravity=(0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="normal"):
        Plane((0, 0, 0), (0, 0, 0))
    with pytest.raises(ValueError, match="support"):
        check_plausibility(Scene(s.truth.target, ()))


# --- refinement -----------------------------------------------------------------------------

def test_refinement_confirms_a_good_estimate() -> None:
    s = synthetic.make_scene(10, "correct")
    r = refine_pose(s.scene().target, s.observation, s.truth, occluders=s.occluders)
    assert r.converged and r.verdict.result and r.verdict.score > 0.5
    assert r.verdict.metrics["correction_m"] < 0.003


def test_refinement_refutes_a_shifted_estimate_and_recovers_the_pose() -> None:
    s = synthetic.make_scene(11, "translation")
    r = refine_pose(s.scene().target, s.observation, s.truth, occluders=s.occluders)
    assert r.converged and not r.verdict.result
    assert r.verdict.metrics["correction_m"] > 0.006
    assert pose_error(r.pose, s.truth.target.pose, CAN.symmetry_axis)[0] < 0.004


def test_refinement_does_not_converge_on_the_wrong_object() -> None:
    s = synthetic.make_scene(12, "correct")
    cam = s.observation.camera
    bottle = Placed(models.box("bottle", (0.03, 0.03, 0.12)), perturb(s.truth.target.pose, (0, 0, 0.02)))
    observation = Observation.from_mask(cam, render_visible(bottle, cam).mask)  # the detector saw a box
    r = refine_pose(s.scene().target, observation, s.truth, occluders=s.occluders)
    assert not r.converged and not r.verdict.result


def test_refinement_on_image_edges_alone_recovers_the_pose() -> None:
    s = synthetic.make_scene(15, "translation")  # 15 mm off; the bench gives the rate over many scenes
    cam = s.observation.camera
    visible = render_visible(s.truth.target, cam, s.occluders).mask
    image = np.where(visible, 170.0, 60.0) + np.random.default_rng(15).normal(0, 4, visible.shape)
    r = refine_pose(s.scene().target, Observation.from_image(cam, image, threshold=0.3), s.truth, occluders=s.occluders)
    assert r.converged and not r.verdict.result and r.verdict.metrics["correction_m"] > 0.006
    assert pose_error(r.pose, s.truth.target.pose, CAN.symmetry_axis)[0] < 0.004
    assert "optimum.silhouette.iou" not in r.verdict.metrics  # no mask, no IoU


def test_refinement_needs_the_target_in_view() -> None:
    s = synthetic.make_scene(14, "correct")
    edges_only = Observation(s.observation.camera, s.observation.edges, True)
    with pytest.raises(ValueError, match="in view"):
        refine_pose(s.truth.target.moved(make_pose((5.0, 5.0, 5.0))), edges_only)


# --- relative pose --------------------------------------------------------------------------

def test_seated_canister_passes_and_one_beside_the_tray_fails() -> None:
    seated = synthetic.make_scene(20, "correct")
    v = check_relative_pose(seated.truth.target, seated.tray, "seat_1")
    assert v.result and v.metrics["translation_error_m"] < 1e-9  # spin about the axis ignored
    assert not check_relative_pose(seated.truth.target, seated.tray, "seat_2").result
    beside = synthetic.make_scene(21, "correct", seated=False)
    v = check_relative_pose(beside.truth.target, beside.tray, "seat_1")
    assert not v.result and v.metrics["translation_error_m"] > 0.05
    tilted = seated.truth.target.moved(perturb(seated.truth.target.pose, rotvec=(np.radians(5), 0, 0)))
    v = check_relative_pose(tilted, seated.tray, "seat_1")
    assert not v.result and v.metrics["rotation_error_deg"] == pytest.approx(5.0, abs=0.01)
    with pytest.raises(KeyError, match="seat_9"):
        check_relative_pose(tilted, seated.tray, "seat_9")


# --- verdicts and discrimination on synthetic scenes ---------------------------------------

def test_scores_are_one_half_at_the_tolerance_and_combine_takes_the_weakest() -> None:
    assert tolerance_score(0.0, 1.0) == 1.0 and tolerance_score(2.0, 2.0) == 0.5
    a = Verdict("vision.a", "1", True, 0.9, {"x_m": 1.0})
    b = Verdict("vision.b", "2", False, 0.2, {"y_px": 3.0})
    c = combine("vision.both", "1", [a, b])
    assert not c.result and c.score == 0.2
    assert c.metrics["a.x_m"] == 1.0 and c.metrics["b.version"] == "2" and c.metrics["b.result"] is False
    assert c.parameters()["check"] == "vision.both"


def test_evidence_reads_back() -> None:
    s = synthetic.make_scene(30, "correct")
    v = check_silhouette(s.truth.target, s.observation, occluders=s.occluders)
    masks = read_masks(next(e for e in v.evidence if e.media_type == "application/x-npz").data)
    assert np.array_equal(masks["observed_mask"], s.observation.mask)
    assert np.array_equal(masks["rendered_mask"], render_visible(s.truth.target, s.observation.camera, s.occluders).mask)
    pose = json.loads(next(e for e in v.evidence if e.media_type == "application/json").data)
    assert np.allclose(pose["pose"], s.truth.target.pose) and pose["model"] == CAN.version


@pytest.mark.parametrize("kind", synthetic.KINDS)
def test_placement_verdicts_discriminate_estimate_errors(kind) -> None:
    for seed in range(40, 43):
        s = synthetic.make_scene(seed, kind)
        v = check_placement(s.scene(), s.tray, "seat_1", s.observation, occluders=s.occluders)
        assert v.result == (kind == "correct"), (seed, v.metrics)
        assert (v.score >= 0.5) == v.result


def test_a_support_plane_fitted_to_depth_points() -> None:
    rng = np.random.default_rng(60)
    normal = np.array([0.05, -0.02, 1.0]) / np.linalg.norm([0.05, -0.02, 1.0])
    xy = rng.uniform(-0.2, 0.2, (400, 2))
    z = 0.01 - (normal[0] * xy[:, 0] + normal[1] * xy[:, 1]) / normal[2] + rng.normal(0, 0.0005, 400)
    plane = Plane.fit(np.column_stack([xy, z]))
    assert plane.normal @ normal > 0.9999 and plane.sdf(np.array([[0.0, 0.0, 0.01]]))[0] == pytest.approx(0, abs=1e-3)
    with pytest.raises(ValueError, match="3 points"):
        Plane.fit(np.zeros((2, 3)))
