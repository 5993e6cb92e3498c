"""Leaf meshes cached on disk (one ``.npz`` each, keyed by a hash of the points and parameters), built in parallel.

A cold start meshes every leaf of a plant: :func:`mesh_leaves` spreads the
leaves not yet in the cache over the machine's cores (each Poisson runs on
one thread, FACTS.md), then reads every mesh from the cache.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from dataclasses import asdict
from pathlib import Path

import numpy as np

from leafnbv.atomicio import atomic_path
from leafnbv.cachefile import read_entry
from leafnbv.processors import available_cpus
from leafnbv.sim.plant.meshing import LeafMesh, MeshParams, mesh_leaf


def default_cache_dir() -> Path:
    """``$LEAFNBV_CACHE`` or ``~/.cache/leafnbv``."""
    return Path(os.environ.get("LEAFNBV_CACHE", Path.home() / ".cache" / "leafnbv"))


def _key(points: np.ndarray, params: MeshParams) -> str:
    h = hashlib.sha1(np.ascontiguousarray(points, dtype=np.float64).tobytes())
    h.update(repr(sorted(asdict(params).items())).encode())
    h.update(b"meshing-v4")  # v4: the render mesh is chart sheets; v3: degenerate leaves unmeshable
    return h.hexdigest()


def _read_cached(path: Path) -> LeafMesh | None:
    """The cached mesh, or None (missing, or damaged: then removed with a warning, and rebuilt)."""
    def read(p: Path) -> LeafMesh:
        with np.load(p, allow_pickle=False) as z:
            info = json.loads(str(z["meta"]))
            return LeafMesh(z["vertices"].astype(np.float64), z["triangles"].astype(np.int64), info["method"],
                            info["n_points"], info["s2p"], info["p2s"], info.get("note", ""))

    return read_entry(path, read)


def mesh_leaf_cached(points: np.ndarray, params: MeshParams = MeshParams(), cache_dir: Path | None = None) -> LeafMesh:
    """:func:`mesh_leaf` with an on-disk cache (``cache_dir`` None = the default), one ``.npz`` per mesh."""
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    path = _path(points, params, cache)
    hit = _read_cached(path)
    return hit if hit is not None else _build_at(points, params, path)


def _build_at(points: np.ndarray, params: MeshParams, path: Path) -> LeafMesh:
    """:func:`mesh_leaf`, written to the cache entry ``path``."""
    mesh = mesh_leaf(points, params)
    meta = json.dumps({"method": mesh.method, "n_points": mesh.n_points, "s2p": mesh.surface_to_points_p95,
                       "p2s": mesh.points_to_surface_p95, "note": mesh.note})
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, vertices=mesh.vertices, triangles=mesh.triangles, meta=np.array(meta))
    return mesh


def _path(points: np.ndarray, params: MeshParams, cache: Path) -> Path:
    return cache / "meshes" / f"{_key(points, params)}.npz"


def _mesh_into_cache(args) -> LeafMesh:
    return _build_at(*args)


@contextlib.contextmanager
def _workers_skip_main():
    """While worker processes start, hide where ``__main__`` came from, so they do not import it again.

    Spawned and forkserver workers re-run the parent's main script (as ``__mp_main__``) before their task;
    a user's script without an ``if __name__ == "__main__"`` guard would then mesh its plant again in every
    worker (and fail: workers may not start workers), and a script read from stdin cannot be re-run at all.
    The meshing workers need nothing from it: their task lives in this module.
    """
    import sys

    main = sys.modules.get("__main__")
    saved = {k: getattr(main, k) for k in ("__file__", "__spec__") if main is not None and hasattr(main, k)}
    try:
        for k in saved:
            setattr(main, k, None) if k == "__spec__" else delattr(main, k)
        yield
    finally:
        for k, v in saved.items():
            setattr(main, k, v)


def mesh_leaves(leaves: list[np.ndarray], params: MeshParams = MeshParams(), cache_dir: Path | None = None,
                workers: int | None = None, progress: bool = False, label: str = "leaves") -> list[LeafMesh]:
    """:func:`mesh_leaf_cached` of each (N_k, 3) metre point set, the misses meshed on ``workers`` processes
    (default: the machine's processors, at most 4; one process when few leaves are missing)."""
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    paths = [_path(pts, params, cache) for pts in leaves]
    out = [_read_cached(path) for path in paths]  # each entry read once
    missing = [k for k, m in enumerate(out) if m is None]
    if workers is None:
        workers = min(4, available_cpus())
    bar = None
    if progress and missing:
        from tqdm import tqdm

        bar = tqdm(total=len(missing), desc=f"meshing {label}", unit="leaf")
    if params.method == "poisson" and workers > 1 and len(missing) >= 4:  # chart sheets: ms a leaf, less than a pool's start
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor
        from concurrent.futures.process import BrokenProcessPool

        # a server process to fork workers from, not this one: it may hold pybullet and Open3D's thread pools.
        # The server imports this module (numpy, scipy: their BLAS threads) and Open3D once, before it forks any
        # worker; each worker imported them itself (about 1.5 CPU-s a worker, 2 workers a pool).  Open3D only
        # once this process has imported it: an import that fails other than with ImportError (a missing
        # libusb) would end the server, not report.  The preload list is the process's, for every forkserver.
        import sys

        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload([__name__] + (["open3d"] if "open3d" in sys.modules else []))
        try:
            with _workers_skip_main(), ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
                for k, mesh in zip(missing, pool.map(_mesh_into_cache, [(leaves[k], params, paths[k])
                                                                       for k in missing])):
                    out[k] = mesh
                    if bar is not None:
                        bar.update(1)
        except BrokenProcessPool:  # no worker could start here; mesh in this process
            pass
    for k in missing:
        if out[k] is None:
            out[k] = _build_at(leaves[k], params, paths[k])
            if bar is not None:
                bar.update(1)
    if bar is not None:
        bar.close()
    return out


def mesh_plant(cloud, params: MeshParams = MeshParams(), cache_dir: Path | None = None, progress: bool = False,
               workers: int | None = None) -> list[LeafMesh]:
    """One :class:`LeafMesh` per leaf of a :class:`~leafnbv.sim.plant.cloud.PlantCloud`, in dense leaf order."""
    return mesh_leaves([cloud.points[idx] for idx in cloud.leaf_slices()], params, cache_dir, workers, progress,
                       cloud.name)
