"""ms per view of HPR and of rendered visibility on the same plant at ~100 k and ~1 M points, and their ratio.

Run: ``.venv/bin/python benchmarks/bench_visibility.py``.  Prints figures, asserts nothing.
Target (issue 4): rendered visibility at least 5x faster than HPR per view at 1 M points.
The world (leaf meshes) is built once from the 100 k cloud; only the cloud that
visibility is computed for changes, as in the planner.
"""

from __future__ import annotations

import tempfile
import time

from leafnbv.planner.views import quarter_cylinder
from leafnbv.planner.visibility import HPRVisibility, RenderedVisibility
from leafnbv.sim.renderer import WorldRenderer
from leafnbv.sim.camera import Intrinsics
from leafnbv.sim.plant.cloud import PLANT_CLASSES
from leafnbv.sim.plant.generator import GenParams, generate_plant
from leafnbv.sim.world import SimWorld


def per_view_ms(model, cands, n: int) -> float:
    t = time.perf_counter()
    for v in cands.views[:n]:
        model.visible(v)
    return (time.perf_counter() - t) / n * 1e3


def main() -> None:
    small_full = generate_plant("B", 9, 0).cloud
    small = small_full.crop_classes(PLANT_CLASSES).voxel_downsample(0.0012)
    big = generate_plant("B", 9, 0, GenParams(leaf_spacing=0.00042)).cloud.crop_classes(PLANT_CLASSES)
    cands = quarter_cylinder(*small.bounds())
    with tempfile.TemporaryDirectory() as cache, SimWorld() as world:
        t = time.perf_counter()
        world.load_plant(small_full.voxel_downsample(0.0015), cache_dir=cache)
        print(f"world: {len(world.plant.body_leaf)} bodies built in {time.perf_counter() - t:.1f} s (cold mesh cache)")
        for name, cloud, n in (("~100 k", small, 6), ("~1 M", big, 3)):
            hpr = HPRVisibility(cloud.points, cache_dir=False)
            ren = RenderedVisibility(cloud.points, WorldRenderer(world, Intrinsics.d405(), name), cache_dir=False)
            th, tr = per_view_ms(hpr, cands, n), per_view_ms(ren, cands, n)
            print(f"{name:7s} {len(cloud):9,} points: HPR {th:7.1f} ms/view, rendered {tr:6.1f} ms/view, ratio {th / tr:5.1f}x")


if __name__ == "__main__":
    main()
