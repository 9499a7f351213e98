"""Vision verification benchmark on seeded synthetic scenes (client/vision/synthetic.py).

`python -m bench.vision [--scenes N] [--refine N] [--json]` prints, in one run:

- time of one plausibility + silhouette check of a 640×480 mask (the target: ≤ 50 ms),
  p50/p99 over the scenes, with its two parts;
- alternatives side by side, as ratios: the chamfer distance by KD-trees over edge pixels
  (used) vs. by a distance transform of the whole image (scipy), and the tray's signed
  distance by analytic primitives (used) vs. by trimesh's mesh query;
- the accuracy of the verdicts per kind of estimate error (correct, translation, rotation,
  floating, sunk, neighbour, along_ray), for a canister really beside the tray, and for an
  estimate that claims the seat while the canister is beside the tray: for each
  check, the fraction of scenes it judged as it should (true for a correct estimate of a
  seated canister, false otherwise), and for pose refinement (from the mask, and from image
  edges alone) how often it converged and the pose error it ends with.

Seeds start at 10,000; the tests use seeds below 100. Synthetic scenes, not camera images:
the figures show that the checks discriminate, not how a perception module fares on real data.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from typing import Any

import numpy as np
import trimesh
from scipy import ndimage

from tracekb.client.vision import (
    Observation,
    check_placement,
    check_plausibility,
    check_relative_pose,
    check_silhouette,
    refine_pose,
    synthetic,
)
from tracekb.client.vision.edges import contour
from tracekb.client.vision.poses import pose_error
from tracekb.client.vision.render import render_visible

SEED = 10_000


def _ms(times: list[float]) -> dict[str, float]:
    times = sorted(times)
    return {"p50_ms": round(statistics.median(times) * 1e3, 2),
            "p99_ms": round(times[min(len(times) - 1, int(len(times) * 0.99))] * 1e3, 2)}


def timing(n: int) -> dict[str, Any]:
    total, plaus, sil, kd, dt, analytic, mesh = [], [], [], [], [], [], []
    for i in range(n):
        s = synthetic.make_scene(SEED + i, synthetic.KINDS[i % len(synthetic.KINDS)])
        scene = s.scene()
        t0 = time.perf_counter()
        check_plausibility(scene)
        t1 = time.perf_counter()
        check_silhouette(scene.target, s.observation, occluders=s.occluders)
        t2 = time.perf_counter()
        total.append(t2 - t0)
        plaus.append(t1 - t0)
        sil.append(t2 - t1)
        # chamfer: KD-trees over the edge pixels vs a distance transform of the whole image
        rendered = contour(render_visible(scene.target, s.observation.camera, s.occluders).mask)
        points = np.argwhere(rendered)[:, ::-1].astype(float)
        t0 = time.perf_counter()
        a = s.observation.edge_tree.query(points)[0].mean()
        t1 = time.perf_counter()
        field = ndimage.distance_transform_edt(~s.observation.edges)
        b = field[rendered].mean()
        t2 = time.perf_counter()
        assert abs(a - b) < 1e-9, (a, b)
        kd.append(t1 - t0)
        dt.append(t2 - t1)
        # the tray's signed distance at the canister's samples: analytic vs trimesh's mesh query
        if i < 10:
            pts = scene.target.surface()
            t0 = time.perf_counter()
            s.tray.sdf(pts)
            t1 = time.perf_counter()
            tray_mesh = s.tray.model.mesh.copy().apply_transform(s.tray.pose)
            trimesh.proximity.signed_distance(tray_mesh, pts)
            t2 = time.perf_counter()
            analytic.append(t1 - t0)
            mesh.append(t2 - t1)
    return {"check": _ms(total), "plausibility": _ms(plaus), "silhouette": _ms(sil),
            "chamfer_kdtree": _ms(kd), "chamfer_distance_transform": _ms(dt),
            "sdf_analytic": _ms(analytic), "sdf_trimesh_mesh": _ms(mesh)}


def accuracy(n: int, n_refine: int) -> dict[str, Any]:
    # (row, kind of estimate error, canister seated?, estimate replaced by the seat's pose?)
    cases = [(kind, kind, True, False) for kind in synthetic.KINDS]
    cases += [("beside_tray", "correct", False, False), ("seat_claimed", "correct", False, True)]
    out: dict[str, Any] = {}
    for k, (name, kind, seated, claimed) in enumerate(cases):
        should = kind == "correct" and seated
        right = {"plausibility": 0, "silhouette": 0, "relative_pose": 0, "placement": 0}
        refined_right, refined_errors, converged = 0, [], 0
        for i in range(n):
            seed = SEED + 1000 * (k + 1) + i
            s = synthetic.make_scene(seed, kind, seated=seated)
            if claimed:  # a perception module that returns the expected pose, not the real one
                scene = s.scene(s.tray.pose @ s.tray.model.frame("seat_1"))
            else:
                scene = s.scene()
            physical_truth = kind == "correct" and not claimed  # the estimate is right
            right["plausibility"] += check_plausibility(scene).result == physical_truth
            right["silhouette"] += check_silhouette(scene.target, s.observation, occluders=s.occluders).result == physical_truth
            right["relative_pose"] += check_relative_pose(scene.target, s.tray, "seat_1").result == should
            right["placement"] += check_placement(scene, s.tray, "seat_1", s.observation,
                                                  occluders=s.occluders).result == should
            if i < n_refine and seated:
                r = refine_pose(scene.target, s.observation, s.truth, occluders=s.occluders)
                refined_right += r.verdict.result == physical_truth
                converged += r.converged
                if r.converged:
                    refined_errors.append(pose_error(r.pose, s.truth.target.pose, s.truth.target.model.symmetry_axis))
        row: dict[str, Any] = {c: round(v / n, 3) for c, v in right.items()}
        if n_refine and seated:
            m = min(n, n_refine)
            row["refinement"] = round(refined_right / m, 3)
            row["refinement_converged"] = round(converged / m, 3)
            if refined_errors:
                row["refined_error_mm_median"] = round(1e3 * statistics.median(e[0] for e in refined_errors), 2)
                row["refined_error_deg_median"] = round(statistics.median(e[1] for e in refined_errors), 2)
        out[name] = row
    return out


def edge_refinement(n: int) -> dict[str, Any]:
    """Refinement from image edges alone (no mask): a grey image of the visible canister."""
    out: dict[str, Any] = {}
    for k, kind in enumerate(("correct", "translation", "rotation", "floating", "sunk")):
        right, converged, errors = 0, 0, []
        for i in range(n):
            s = synthetic.make_scene(SEED + 20_000 + 100 * k + i, kind)
            cam = s.observation.camera
            visible = render_visible(s.truth.target, cam, s.occluders).mask
            image = np.where(visible, 170.0, 60.0) + np.random.default_rng(SEED + i).normal(0, 4, visible.shape)
            r = refine_pose(s.scene().target, Observation.from_image(cam, image, threshold=0.3), s.truth,
                            occluders=s.occluders)
            right += r.verdict.result == (kind == "correct")
            converged += r.converged
            if r.converged:
                errors.append(pose_error(r.pose, s.truth.target.pose, s.truth.target.model.symmetry_axis))
        row: dict[str, Any] = {"refinement": round(right / n, 3), "refinement_converged": round(converged / n, 3)}
        if errors:
            row["refined_error_mm_median"] = round(1e3 * statistics.median(e[0] for e in errors), 2)
            row["refined_error_deg_median"] = round(statistics.median(e[1] for e in errors), 2)
        out[kind] = row
    return out


def run(scenes: int, refine: int) -> dict[str, Any]:
    return {"scenes_per_kind": scenes, "refinements_per_kind": refine,
            "timing": timing(max(scenes, 20)), "accuracy": accuracy(scenes, refine),
            "edge_refinement": edge_refinement(refine) if refine else {}}


def report(r: dict[str, Any]) -> str:
    t = r["timing"]
    ratio = lambda a, b: t[b]["p50_ms"] / max(t[a]["p50_ms"], 1e-9)  # noqa: E731
    lines = [
        "TraceKB vision verification benchmark: synthetic canister-in-tray scenes, 640x480 masks (seeds >= 10,000)",
        f"plausibility + silhouette  p50 {t['check']['p50_ms']:7.2f} ms  p99 {t['check']['p99_ms']:7.2f} ms"
        "   target <= 50 ms",
        f"  plausibility (SDF)       p50 {t['plausibility']['p50_ms']:7.2f} ms  p99 {t['plausibility']['p99_ms']:7.2f} ms",
        f"  silhouette (render, IoU, chamfer) p50 {t['silhouette']['p50_ms']:7.2f} ms  p99 {t['silhouette']['p99_ms']:7.2f} ms",
        f"chamfer: KD-tree {t['chamfer_kdtree']['p50_ms']:.3f} ms  vs  image distance transform "
        f"{t['chamfer_distance_transform']['p50_ms']:.3f} ms   ({ratio('chamfer_kdtree', 'chamfer_distance_transform'):.1f}x)",
        f"tray SDF at 1,548 points: analytic {t['sdf_analytic']['p50_ms']:.3f} ms  vs  trimesh mesh query "
        f"{t['sdf_trimesh_mesh']['p50_ms']:.3f} ms   ({ratio('sdf_analytic', 'sdf_trimesh_mesh'):.1f}x)",
        "",
        f"accuracy of the verdicts ({r['scenes_per_kind']} scenes per kind; refinement on "
        f"{r['refinements_per_kind']}): fraction judged right",
        f"{'estimate':<13}{'plausib.':>9}{'silhou.':>9}{'relative':>9}{'placement':>10}{'refine':>8}{'converged':>10}"
        f"{'refined err':>16}",
    ]
    for name, row in r["accuracy"].items():
        err = (f"{row['refined_error_mm_median']:.1f} mm/{row['refined_error_deg_median']:.1f}°"
               if "refined_error_mm_median" in row else "")
        lines.append(f"{name:<13}{row['plausibility']:>9.3f}{row['silhouette']:>9.3f}{row['relative_pose']:>9.3f}"
                     f"{row['placement']:>10.3f}{row.get('refinement', float('nan')):>8.3f}"
                     f"{row.get('refinement_converged', float('nan')):>10.3f}{err:>16}")
    if r["edge_refinement"]:
        lines += ["", f"refinement from image edges alone (no mask), {r['refinements_per_kind']} scenes per kind",
                  f"{'estimate':<13}{'refine':>8}{'converged':>10}{'refined err':>16}"]
        for name, row in r["edge_refinement"].items():
            err = (f"{row['refined_error_mm_median']:.1f} mm/{row['refined_error_deg_median']:.1f}°"
                   if "refined_error_mm_median" in row else "")
            lines.append(f"{name:<13}{row['refinement']:>8.3f}{row['refinement_converged']:>10.3f}{err:>16}")
    lines += ["", "right = true for a correct estimate, false for an erroneous one; relative pose and placement",
              "must also say false for a correct estimate of a canister beside the tray (not seated).",
              "seat_claimed: the canister is beside the tray, the estimate claims the seat. That pose is",
              "physically valid and seated, so plausibility and relative pose cannot refute it (0.000 is",
              "expected); only the image does, and with it the placement verdict."]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m bench.vision", description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=30, help="scenes per kind of estimate error")
    parser.add_argument("--refine", type=int, default=5, help="of which also refined (slow: ~1-2 s each)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    result = run(args.scenes, args.refine)
    print(json.dumps(result) if args.json else report(result))


if __name__ == "__main__":
    main()
