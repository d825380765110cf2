"""What bundle traversal does, per step, from the counting shadow pass (exact counts, not times):
walks of the tree, the share that overflowed the candidate capacity, the pixels whose rays fell
back to per-ray walks, candidate leaves per walk (and their histogram), and triangle and box tests
per ray next to the per-ray walk's, and both walks' SIMD use (slab tests over the lane-slots their
subgroups took: a vector steps until its slowest lane is done). Prints a table and writes a CSV.

    .venv/bin/python scripts/bundle_counts.py --steps 1,5,10 --out results/bundle-counts.csv
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from hybrid_vk.cli import resolution
from hybrid_vk.frame import frame_config, upload
from hybrid_vk.native import BUNDLE_HISTOGRAM_BINS, Renderer
from hybrid_vk.provenance import source_commit, utc_now
from hybrid_vk.reports.tables import write_csv
from hybrid_vk.scene import thesis_scene

BINS = ["0", *(f"{2 ** (k - 1)}-{2**k - 1}" for k in range(1, BUNDLE_HISTOGRAM_BINS))]  # leaves listed
COLUMNS = ["device", "driver", "width", "height", "step", "triangles", "spp", "bundle_rows", "bundle_capacity",
           "bundle_bound", "any_hit_walk", "rays_cast", "ray_tests_per_ray", "ray_box_tests_per_ray",
           "ray_walk_lane_use", "tests_per_ray", "walk_lane_use",
           "box_tests_per_ray", "walks", "overflowed_walks", "overflow_share", "fallback_pixels", "fallback_share",
           "candidates_per_walk", "shaft_box_tests_per_walk", *(f"walks_{b}" for b in BINS),
           "commit", "date"]  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", default="1,5,10")
    ap.add_argument("--res", type=resolution, default=(640, 480))
    ap.add_argument("--spp", type=int, default=3)
    ap.add_argument("--rows", type=int, default=0, help="bundle_rows (0: the native default)")
    ap.add_argument("--capacity", type=int, default=0, help="bundle_capacity (0: the native default)")
    ap.add_argument("--bound", default="frustum")
    ap.add_argument("--walk", default="threaded", help="any_hit_walk of both traversals")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    stamp = {"commit": source_commit(), "date": utc_now()}
    rows: list[dict[str, object]] = []
    with Renderer() as r:
        for step in (int(s) for s in args.steps.split(",")):
            scene = thesis_scene(step)
            upload(r, scene)
            cfg = dataclasses.replace(frame_config(scene, *args.res, accel="bvh", spp=args.spp, traversal="ray"),
                                      any_hit_walk=args.walk)  # fmt: skip
            r.configure(cfg)
            r.render(1)
            ray = r.count_shadow()
            r.configure(dataclasses.replace(cfg, traversal="bundle", bundle_rows=args.rows,
                                            bundle_capacity=args.capacity, bundle_bound=args.bound))  # fmt: skip
            r.render(1)
            c = r.count_shadow()
            assert c.truncated_pixels == ray.truncated_pixels == 0 and c.rays_cast == ray.rays_cast
            listed = c.walks - c.overflowed_walks
            row: dict[str, object] = {
                "device": r.device.name, "driver": r.device.driver, "width": args.res[0], "height": args.res[1],
                "step": step, "triangles": scene.triangle_count, "spp": args.spp, "bundle_rows": args.rows,
                "bundle_capacity": args.capacity, "bundle_bound": args.bound, "any_hit_walk": args.walk,
                "rays_cast": c.rays_cast, "ray_tests_per_ray": ray.tests_per_ray,
                "ray_box_tests_per_ray": ray.box_tests_per_ray, "ray_walk_lane_use": ray.walk_lane_use,
                "tests_per_ray": c.tests_per_ray, "walk_lane_use": c.walk_lane_use,
                "box_tests_per_ray": c.box_tests_per_ray, "walks": c.walks,
                "overflowed_walks": c.overflowed_walks, "overflow_share": c.overflowed_walks / max(c.walks, 1),
                "fallback_pixels": c.fallback_pixels, "fallback_share": c.fallback_share,
                "candidates_per_walk": c.candidates / listed if listed else 0.0,
                "shaft_box_tests_per_walk": c.shaft_box_tests / max(c.walks, 1),
                **{f"walks_{b}": n for b, n in zip(BINS, c.candidate_histogram, strict=True)}, **stamp,
            }  # fmt: skip
            rows.append(row)
            hist = ", ".join(f"{b}: {n}" for b, n in zip(BINS, c.candidate_histogram, strict=True) if n)
            print(f"step {step:2d} ({scene.triangle_count} triangles): {c.walks} walks, "
                  f"{row['overflow_share']:.1%} overflowed, {c.fallback_share:.1%} of pixels fell back; "
                  f"{row['candidates_per_walk']:.1f} candidates a listed walk, "
                  f"{row['shaft_box_tests_per_walk']:.1f} box-shaft tests a walk")  # fmt: skip
            print(
                f"         tests per ray {c.tests_per_ray:.2f} (per-ray walk {ray.tests_per_ray:.2f}), "
                f"box tests per ray {c.box_tests_per_ray:.2f} (per-ray walk {ray.box_tests_per_ray:.2f})"
            )
            print(f"         walks' SIMD use {ray.walk_lane_use:.3f} per ray, {c.walk_lane_use:.3f} overflowed")
            print(f"         candidates per walk: {hist}")
    write_csv(rows, args.out, COLUMNS)


if __name__ == "__main__":
    main()
