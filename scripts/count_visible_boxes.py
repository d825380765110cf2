"""How many of the thesis room's boxes the camera sees: the raster pass's G-buffer points, each
assigned to the box whose bounding sphere holds it (the boxes' spheres are disjoint, each inside
its own grid cell, scene.py, so a point on a box lies in that box's sphere and no other), counted
per step. What an exact occlusion cull could leave out of the raster pass: the boxes no pixel shows.

    .venv/bin/python scripts/count_visible_boxes.py --steps 5,7,10 --out results/visible-boxes.csv
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import numpy.typing as npt

from hybrid_vk.cli import resolution
from hybrid_vk.frame import frame_config, upload
from hybrid_vk.native import Renderer
from hybrid_vk.provenance import source_commit, utc_now
from hybrid_vk.reports.tables import write_csv
from hybrid_vk.scene import thesis_scene

COLUMNS = ["device", "driver", "width", "height", "step", "boxes", "visible_boxes", "visible_share",
           "box_pixels", "surface_pixels", "commit", "date"]  # fmt: skip


def owning_sphere(points: npt.NDArray[np.float64], spheres: npt.NDArray[np.float64]) -> npt.NDArray[np.int64]:
    """Index of the sphere holding each point, or -1: the nearest centre, if within its radius."""
    centres, radii = spheres[:, :3], spheres[:, 3]
    owner = np.full(len(points), -1, dtype=np.int64)
    c2 = (centres * centres).sum(axis=1)
    for a in range(0, len(points), 2048):  # nearest centre by brute force, in chunks
        q = points[a : a + 2048]
        d2 = (q * q).sum(axis=1)[:, None] - 2.0 * q @ centres.T + c2[None, :]
        j = d2.argmin(axis=1)
        near = np.sqrt(np.maximum(d2[np.arange(len(q)), j], 0.0)) <= radii[j] * 1.01  # rounding of d2
        owner[a : a + 2048] = np.where(near, j, -1)
    return owner


def visible_boxes(r: Renderer, step: int, res: tuple[int, int]) -> dict[str, object]:
    """One frame of thesis step `step`: its boxes, those with a pixel, and the pixels they cover."""
    scene = thesis_scene(step)
    upload(r, scene)
    r.configure(frame_config(scene, *res, accel="bvh"))
    r.render(1)
    position, _ = r.read_gbuffer()
    points = position[..., :3][position[..., 3] != 0.0].reshape(-1, 3).astype(np.float64)
    boxes = scene.object_spheres()[1:].astype(np.float64)  # object 0 is the room
    owner = owning_sphere(points, boxes)
    visible = int(np.unique(owner[owner >= 0]).size)
    return {"step": step, "boxes": len(boxes), "visible_boxes": visible, "visible_share": visible / len(boxes),
            "box_pixels": int((owner >= 0).sum()), "surface_pixels": len(points)}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", default="5,7,10")
    ap.add_argument("--res", type=resolution, default=(640, 480))
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    provenance = {"width": args.res[0], "height": args.res[1], "commit": source_commit(), "date": utc_now()}
    with Renderer() as r:
        device = {"device": r.device.name, "driver": r.device.driver}
        rows = [{**device, **visible_boxes(r, int(s), args.res), **provenance} for s in args.steps.split(",")]
    for row in rows:
        print(f"step {row['step']:2}: {row['visible_boxes']} of {row['boxes']} boxes seen ({row['visible_share']:.1%})")
    print(f"wrote {write_csv(rows, args.out, COLUMNS)}")


if __name__ == "__main__":
    main()
