"""Plant-layer timings: loading a 1.2 M-row LAST-Straw file, generation per stage, meshing per plant.

Run: ``.venv/bin/python benchmarks/bench_plant.py`` (or ``make bench``).  Prints
figures; asserts nothing.  The load time is printed beside plain
``np.loadtxt`` on the same file (the dataset's official loader), measured in
the same run, so the ratio says what validation costs.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from leafnbv.sim.plant.mesh_cache import mesh_plant
from leafnbv.sim.plant.meshing import MeshParams
from leafnbv.sim.plant.generator import GenParams, generate_plant
from leafnbv.sim.plant.io import read_xyz, write_xyz


def bench_load(tmp: Path) -> None:
    # half-millimetre sampling of a late plant gives about 1.2 M rows, like a real scan
    cloud = generate_plant("A", 13, 0, GenParams(leaf_spacing=0.00045, other_spacing=0.0009)).cloud
    path = write_xyz(cloud, tmp / "big.xyz")
    t = time.perf_counter()
    ref = np.loadtxt(path, comments="//")
    t_ref = time.perf_counter() - t
    t = time.perf_counter()
    c = read_xyz(path)
    t_ours = time.perf_counter() - t
    assert len(c) == len(ref)
    size = path.stat().st_size / 1e6
    print(f"load  {len(c):,} rows ({size:.0f} MB): read_xyz {t_ours:.2f} s, np.loadtxt {t_ref:.2f} s, ratio {t_ours / t_ref:.2f}")


def bench_generate() -> None:
    print("generate  cultivar stage   points  leaves  seconds")
    for cultivar in "AB":
        for stage in range(1, 15):
            t = time.perf_counter()
            p = generate_plant(cultivar, stage, 0)
            dt = time.perf_counter() - t
            print(f"          {cultivar}        {stage:2d}  {len(p.cloud):8,}  {p.cloud.n_leaves:6d}  {dt:7.2f}")


def bench_mesh(tmp: Path) -> None:
    print("mesh  plant            voxel  leaves  triangles  s2p-p95(mm, median)  seconds")
    for cultivar, stage, voxel in (("A", 7, None), ("A", 7, 0.002), ("B", 13, None)):
        cloud = generate_plant(cultivar, stage, 0).cloud
        if voxel:
            cloud = cloud.voxel_downsample(voxel)
        t = time.perf_counter()
        meshes = mesh_plant(cloud, MeshParams(), cache_dir=tmp / f"cache{cultivar}{stage}{voxel}")
        dt = time.perf_counter() - t
        fit = np.median([m.surface_to_points_p95 for m in meshes if m.method != "none"]) * 1e3
        tris = sum(m.n_triangles for m in meshes)
        print(f"      {cloud.name}  {voxel or 0:5.3f}  {len(meshes):6d}  {tris:9,}  {fit:19.2f}  {dt:7.1f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--skip-mesh", action="store_true")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        bench_load(tmp)
        bench_generate()
        if not a.skip_mesh:
            bench_mesh(tmp)


if __name__ == "__main__":
    main()
