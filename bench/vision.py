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

With `--near N` (issue 19) also: accuracy against error size, estimates off by 0.25-3 times
the 3 mm / 3° tolerance (a table, and with `--plot PREFIX` the curves as SVG files); the
verdicts when the observed part differs from the model (model mismatch); refinement from the
edges of a synthetic transparent canister (refracted textured background, weak rim, no mask).

Seeds start at 10,000; the tests use seeds below 100. Synthetic scenes, not camera images:
the figures show that the checks discriminate, not how a perception module fares on real data.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path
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


RATIOS = (0.25, 0.5, 0.75, 0.9, 1.1, 1.25, 1.5, 2.0, 3.0)
TOLERANCES = {"translation": 0.003, "rotation": 3.0}  # m and degrees: the checks' defaults


def near_tolerance(n: int, n_refine: int) -> dict[str, Any]:
    """Accuracy against error size: estimates of a seated canister off by exactly `ratio` times
    the tolerance (sideways, or tilted), judged right when accepted at ratio < 1 and refused
    above. Relative pose and refinement measure the error in the tolerance's units; plausibility
    and silhouette have their own (contact, IoU, pixels), so their column is how often they
    agree with the metric truth."""
    out: dict[str, Any] = {}
    for a, (axis, tol) in enumerate(TOLERANCES.items()):
        rows = []
        for k, ratio in enumerate(RATIOS):
            should = ratio < 1
            right = {"plausibility": 0, "silhouette": 0, "relative_pose": 0, "placement": 0, "refinement": 0}
            for i in range(n):
                s = synthetic.make_scene(SEED + 40_000 + 1000 * a + 100 * k + i, axis, magnitude=ratio * tol)
                scene = s.scene()
                right["plausibility"] += check_plausibility(scene).result == should
                right["silhouette"] += check_silhouette(scene.target, s.observation,
                                                        occluders=s.occluders).result == should
                right["relative_pose"] += check_relative_pose(scene.target, s.tray, "seat_1").result == should
                right["placement"] += check_placement(scene, s.tray, "seat_1", s.observation,
                                                      occluders=s.occluders).result == should
                if i < n_refine:
                    r = refine_pose(scene.target, s.observation, s.truth, occluders=s.occluders)
                    right["refinement"] += r.verdict.result == should
            row = {"ratio": ratio, "error": round(ratio * tol, 5),
                   **{c: round(v / (n_refine if c == "refinement" else n), 3) for c, v in right.items()
                      if c != "refinement" or n_refine}}
            rows.append(row)
        out[axis] = rows
    return out


MISMATCHES = {"none": None, "radius +2 %": synthetic.Mismatch(radius=1.02),
              "radius +5 %, height -3 %": synthetic.Mismatch(radius=1.05, height=0.97),
              "top tapered 8 %": synthetic.Mismatch(taper=0.08),
              "bottom fillet 4 mm": synthetic.Mismatch(fillet=0.004),
              "radius +10 %, height +5 %": synthetic.Mismatch(radius=1.10, height=1.05)}


def model_mismatch(n: int) -> dict[str, Any]:
    """The silhouette and placement verdicts when the observed part differs from the model."""
    out: dict[str, Any] = {}
    for m, (name, mismatch) in enumerate(MISMATCHES.items()):
        row: dict[str, Any] = {}
        ious = []
        for kind in ("correct", "translation"):
            sil = placement = 0
            for i in range(n):
                s = synthetic.make_scene(SEED + 50_000 + 100 * m + i, kind, mismatch=mismatch)
                scene = s.scene()
                v = check_silhouette(scene.target, s.observation, occluders=s.occluders)
                should = kind == "correct"
                sil += v.result == should
                placement += check_placement(scene, s.tray, "seat_1", s.observation,
                                             occluders=s.occluders).result == should
                if should:
                    ious.append(v.metrics["iou"])
            row[f"{kind}_silhouette"] = round(sil / n, 3)
            row[f"{kind}_placement"] = round(placement / n, 3)
        row["iou_median_correct"] = round(statistics.median(ious), 3)
        out[name] = row
    return out


TRANSPARENT = {"clear, texture 0.5, rim 0.15": {}, "weak rim 0.05": {"rim": 0.05},
               "strong texture 0.9, rim 0.1": {"texture": 0.9, "rim": 0.1}, "plain background": {"texture": 0.0}}


def transparent(n: int) -> dict[str, Any]:
    """Refinement from the edges of a synthetic transparent canister (no mask; fig. 5.3)."""
    out: dict[str, Any] = {}
    for t, (name, params) in enumerate(TRANSPARENT.items()):
        row: dict[str, Any] = {}
        for kind in ("correct", "translation"):
            right = converged = confirmed = 0
            for i in range(n):
                s = synthetic.make_scene(SEED + 60_000 + 100 * t + i, kind)
                image = synthetic.transparent_image(s, SEED + i, **params)
                r = refine_pose(s.scene().target, Observation.from_image(s.observation.camera, image, threshold=0.3),
                                s.truth, occluders=s.occluders)
                right += r.verdict.result == (kind == "correct")
                converged += r.converged
                confirmed += r.verdict.result
            row[f"{kind}_right"] = round(right / n, 3)
            row[f"{kind}_converged"] = round(converged / n, 3)
            row[f"{kind}_confirmed"] = round(confirmed / n, 3)
        out[name] = row
    return out


def curve_svg(rows: list[dict[str, Any]], axis: str, unit: str) -> str:
    """The accuracy-against-error-size curve of one axis as a small self-contained SVG."""
    checks = [c for c in ("relative_pose", "refinement", "placement", "silhouette", "plausibility") if c in rows[0]]
    colours = dict(zip(checks, ("#1565c0", "#2e7d32", "#6a1b9a", "#ef6c00", "#757575")))
    w, h, left, bottom, top, right = 560, 310, 50, 40, 32, 150
    x = lambda r: left + (w - left - right) * (r - 0.0) / 3.0  # noqa: E731
    y = lambda a: top + (h - top - bottom) * (1.0 - a)  # noqa: E731
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" '
             'font-size="11">',
             f'<text x="{left}" y="13">accuracy vs {axis} error (synthetic scenes; tolerance = 1)</text>',
             f'<line x1="{x(1)}" y1="{y(0)}" x2="{x(1)}" y2="{y(1)}" stroke="#c62828" stroke-dasharray="4 3"/>',
             f'<line x1="{left}" y1="{y(0)}" x2="{x(3)}" y2="{y(0)}" stroke="#000"/>',
             f'<line x1="{left}" y1="{y(0)}" x2="{left}" y2="{y(1)}" stroke="#000"/>']
    for a in (0.0, 0.5, 1.0):
        parts.append(f'<text x="{left - 28}" y="{y(a) + 4}">{a:.1f}</text>')
    for r in (0.25, 1.0, 2.0, 3.0):
        parts.append(f'<text x="{x(r) - 8}" y="{y(0) + 15}">{r:g}×</text>')
    parts.append(f'<text x="{left}" y="{h - 5}">error / tolerance ({unit})</text>')
    for k, c in enumerate(checks):
        points = " ".join(f"{x(row['ratio']):.1f},{y(row[c]):.1f}" for row in rows)
        parts.append(f'<polyline fill="none" stroke="{colours[c]}" stroke-width="2" points="{points}"/>')
        # rings of decreasing size, so that checks with the same accuracy stay visible together
        parts += [f'<circle cx="{x(row["ratio"]):.1f}" cy="{y(row[c]):.1f}" r="{6 - k}" fill="none" '
                  f'stroke="{colours[c]}"/>' for row in rows]
        parts.append(f'<text x="{w - right + 10}" y="{top + 15 * k + 10}" fill="{colours[c]}">{c}</text>')
    parts.append("</svg>")
    return "\n".join(parts) + "\n"


def run(scenes: int, refine: int, near: int = 0) -> dict[str, Any]:
    out = {"scenes_per_kind": scenes, "refinements_per_kind": refine,
           "timing": timing(max(scenes, 20)), "accuracy": accuracy(scenes, refine),
           "edge_refinement": edge_refinement(refine) if refine else {}}
    if near:
        out |= {"near_scenes": near, "near_tolerance": near_tolerance(near, min(near, refine)),
                "model_mismatch": model_mismatch(near), "transparent": transparent(min(near, refine) or 1)}
    return out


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
    if r.get("near_tolerance"):
        lines += ["", f"near the tolerance ({r['near_scenes']} scenes per size; refinement on "
                      f"{min(r['near_scenes'], r['refinements_per_kind'])}): fraction judged right, right = "
                      "accepted below the tolerance, refused above"]
        for axis, rows in r["near_tolerance"].items():
            unit = "mm" if axis == "translation" else "deg"
            lines.append(f"{axis + ' error':<18}{'plausib.':>9}{'silhou.':>9}{'relative':>9}{'placement':>10}"
                         f"{'refine':>8}")
            for row in rows:
                size = row["error"] * (1e3 if axis == "translation" else 1)
                lines.append(f"{row['ratio']:>5.2f}x = {size:4.2f} {unit:<3}  {row['plausibility']:>9.3f}"
                             f"{row['silhouette']:>9.3f}{row['relative_pose']:>9.3f}{row['placement']:>10.3f}"
                             f"{row.get('refinement', float('nan')):>8.3f}")
        lines += ["", f"model mismatch: the observed part differs from the model ({r['near_scenes']} scenes each)",
                  f"{'real part':<27}{'IoU':>6}{'correct: sil.':>15}{'placement':>10}{'shifted: sil.':>15}"
                  f"{'placement':>10}"]
        for name, row in r["model_mismatch"].items():
            lines.append(f"{name:<27}{row['iou_median_correct']:>6.3f}{row['correct_silhouette']:>15.3f}"
                         f"{row['correct_placement']:>10.3f}{row['translation_silhouette']:>15.3f}"
                         f"{row['translation_placement']:>10.3f}")
        lines += ["", "transparent canister, refinement from image edges (no mask): fraction right / converged / "
                      "confirmed", f"{'image':<30}{'correct':>22}{'shifted 8-20 mm':>24}"]
        for name, row in r["transparent"].items():
            lines.append(f"{name:<30}{row['correct_right']:>8.3f}{row['correct_converged']:>7.3f}"
                         f"{row['correct_confirmed']:>7.3f}{row['translation_right']:>10.3f}"
                         f"{row['translation_converged']:>7.3f}{row['translation_confirmed']:>7.3f}")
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
    parser.add_argument("--near", type=int, default=0,
                        help="scenes per error size near the tolerance, per model mismatch (0: skip)")
    parser.add_argument("--plot", help="with --near: write the accuracy curves to PLOT-translation.svg and "
                                       "PLOT-rotation.svg")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    result = run(args.scenes, args.refine, args.near)
    if args.plot and args.near:
        for axis, unit in (("translation", "3 mm"), ("rotation", "3°")):
            Path(f"{args.plot}-{axis}.svg").write_text(curve_svg(result["near_tolerance"][axis], axis, unit))
    print(json.dumps(result) if args.json else report(result))


if __name__ == "__main__":
    main()
