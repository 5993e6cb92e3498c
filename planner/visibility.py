"""Visibility models: which points of the plant model a view sees.

:class:`HPRVisibility` is the paper's model (Open3D's hidden point removal,
radius 50 m); optional culling to a camera frustum and range is off by
default, as in the paper.  Results are cached in memory and on disk (``.npy``
of int64 indices) keyed by the plant's hash, the view pose and the parameters.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from leafnbv.atomicio import atomic_path
from leafnbv.cachefile import read_entry
from leafnbv.planner.hpr import PAPER_RADIUS, VisibilityError, hpr_visible
from leafnbv.planner.views import View
from leafnbv.processors import available_cpus


class VisibilityModel(Protocol):
    """``visible(view)`` -> (K,) int64 sorted indices into the plant model cloud."""

    def visible(self, view: View) -> np.ndarray: ...


@dataclass(frozen=True)
class Frustum:
    """A camera's field of view and range, for culling (defaults: RealSense D405-like)."""

    hfov_deg: float = 87.0
    vfov_deg: float = 58.0
    near: float = 0.07
    """Metres."""
    far: float = 0.50
    """Metres."""

    def contains(self, points_world: np.ndarray, view: View) -> np.ndarray:
        """(N,) bool: which (N, 3) world points lie inside this frustum at ``view``."""
        cam = (np.asarray(points_world) - view.position) @ view.rotation  # world -> camera (RDF)
        z = cam[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            ok = (z >= self.near) & (z <= self.far)
            ok &= np.abs(cam[:, 0] / z) <= np.tan(np.radians(self.hfov_deg / 2))
            ok &= np.abs(cam[:, 1] / z) <= np.tan(np.radians(self.vfov_deg / 2))
        return ok


def points_digest(points: np.ndarray) -> str:
    """Hex SHA-1 of an (N, 3) float64 array."""
    return hashlib.sha1(np.ascontiguousarray(points, dtype=np.float64).tobytes()).hexdigest()


def _default_cache() -> Path | None:
    env = os.environ.get("LEAFNBV_CACHE")
    return Path(env) / "visibility" if env else Path.home() / ".cache" / "leafnbv" / "visibility"


class CachedVisibility:
    """Memoises ``compute(view)`` in memory and, if ``cache_dir`` is set, on disk.

    Subclasses define ``compute(view)`` and ``params_key()``.  A damaged
    cache file is recomputed and rewritten.
    """

    def __init__(self, plant_key: str, cache_dir: Path | None | bool = None):
        self.plant_key = plant_key
        self.cache_dir = _default_cache() if cache_dir is None else (Path(cache_dir) if cache_dir else None)
        self._memo: dict[str, np.ndarray] = {}

    def params_key(self) -> str:  # pragma: no cover - overridden
        raise TypeError("subclasses give their parameters")

    def compute(self, view: View) -> np.ndarray:  # pragma: no cover - overridden
        raise TypeError("subclasses compute visibility")

    def _key(self, view: View) -> str:
        h = hashlib.sha1(self.plant_key.encode())
        h.update(np.round(view.position, 9).tobytes())
        h.update(np.round(view.quat_xyzw, 9).tobytes())
        h.update(self.params_key().encode())
        return h.hexdigest()

    def visible(self, view: View) -> np.ndarray:
        key = self._key(view)
        hit = self._memo.get(key)
        if hit is not None:
            return hit
        path = self.cache_dir / f"{key}.npy" if self.cache_dir else None
        if path is not None:
            hit = read_entry(path, lambda p: np.load(p, allow_pickle=False).astype(np.int64))
        if hit is None:
            hit = np.asarray(self.compute(view), np.int64)
            if path is not None:
                with atomic_path(path) as tmp, open(tmp, "wb") as fh:
                    np.save(fh, hit, allow_pickle=False)
        hit.setflags(write=False)
        self._memo[key] = hit
        return hit

    thread_safe = False
    """True where ``compute`` may run on several threads at once (it releases the GIL, shares no state)."""

    def visible_all(self, views, workers: int | None = None) -> list[np.ndarray]:
        """``[visible(v) for v in views]``; where :attr:`thread_safe`, on ``workers`` threads (default: the
        machine's cores).  Each view is computed alone, so the result is the same either way."""
        views = list(views)
        n = min(len(views), workers or available_cpus())
        if not self.thread_safe or n < 2:
            return [self.visible(v) for v in views]
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(n) as pool:
            return list(pool.map(self.visible, views))


class HPRVisibility(CachedVisibility):
    """The paper's visibility model: HPR on the model cloud from the camera centre.

    Args:
        points: (N, 3) float64 metres, world: the cloud whose points can occlude
            each other (the plant, without table or background).
        radius: HPR radius, metres (paper: 50).
        frustum: cull to this frustum before HPR (None: the paper's setting, no culling).
        cache_dir: on-disk cache folder; None = ``$LEAFNBV_CACHE/visibility``, False = memory only.
    """

    def __init__(self, points: np.ndarray, radius: float = PAPER_RADIUS, frustum: Frustum | None = None,
                 cache_dir: Path | None | bool = None, plant_key: str | None = None):
        self.points = np.asarray(points, np.float64)
        self.radius = float(radius)
        self.frustum = frustum
        super().__init__(plant_key or points_digest(self.points), cache_dir)

    thread_safe = True  # Open3D's hidden_point_removal releases the GIL: two views run on two cores

    def params_key(self) -> str:
        return f"hpr-v1 r={self.radius!r} frustum={self.frustum!r}"

    def compute(self, view: View) -> np.ndarray:
        idx = np.arange(len(self.points))
        if self.frustum is not None:
            idx = idx[self.frustum.contains(self.points, view)]
        if len(idx) == 0:
            return idx
        try:
            vis = hpr_visible(self.points[idx], view.position, self.radius)
        except VisibilityError as exc:
            if len(idx) < 64:  # a sliver of a plant in the frustum: treat as nothing usable seen
                return np.zeros(0, np.int64)
            raise VisibilityError(f"view {view.index}: {exc}") from exc
        return idx[vis]


class DepthImage(Protocol):
    """What :class:`RenderedVisibility` reads of a rendered frame (``sim.camera.DepthFrame`` is one).

    ``depth`` (H, W) float64 metres along the optical axis, NaN where nothing
    valid was seen; ``cam_to_world`` (4, 4) RDF camera to world; pinhole
    ``fx, fy, cx, cy`` in pixels, pixel (i, j) centred at (j + 0.5, i + 0.5).
    """

    depth: np.ndarray
    cam_to_world: np.ndarray
    fx: float
    fy: float
    cx: float
    cy: float


class Renderer(Protocol):
    """Renders a depth image at a candidate view; ``key`` identifies the scene and camera for caching."""

    key: str

    def render_view(self, view: View) -> DepthImage: ...


def project_visible(points: np.ndarray, frame: DepthImage, tolerance: float) -> np.ndarray:
    """Indices of (N, 3) world ``points`` that a rendered depth image sees.

    A point is visible when it projects inside the image onto a valid pixel
    and its depth along the optical axis is within ``tolerance`` metres of
    the rendered depth there (points on a leaf lie up to a few mm off the
    mesh that was rendered).
    """
    t = np.asarray(frame.cam_to_world)
    cam = (np.asarray(points) - t[:3, 3]) @ t[:3, :3]  # world -> camera (RDF)
    h, w = frame.depth.shape
    # one pass per step over the points in front of the camera only, no full-length scratch arrays: the
    # per-point arithmetic is that of the straightforward version, so the same points are found
    idx = np.flatnonzero(cam[:, 2] > 1e-6)
    front = cam[idx]
    z = front[:, 2]
    j = np.floor(frame.fx * front[:, 0] / z + frame.cx).astype(np.int64)
    i = np.floor(frame.fy * front[:, 1] / z + frame.cy).astype(np.int64)
    inside = np.flatnonzero((i >= 0) & (i < h) & (j >= 0) & (j < w))
    idx, z = idx[inside], z[inside]
    d = frame.depth[i[inside], j[inside]]
    hit = np.isfinite(d) & (np.abs(z - d) <= tolerance)
    return idx[hit]


class RenderedVisibility(CachedVisibility):
    """Visibility by rendering: a point is visible if the rendered depth at its pixel agrees with it.

    Args:
        points: (N, 3) float64 metres, world: the ground-truth cloud.
        renderer: produces a depth image per view (injected; ``planner`` does not import ``sim``).
        tolerance: metres of depth disagreement still called visible.
        cache_dir: as :class:`HPRVisibility`.
    """

    def __init__(self, points: np.ndarray, renderer: Renderer, tolerance: float = 0.004,
                 cache_dir: Path | None | bool = None, plant_key: str | None = None):
        self.points = np.asarray(points, np.float64)
        self.renderer = renderer
        self.tolerance = float(tolerance)
        if self.tolerance <= 0:
            raise VisibilityError(f"tolerance must be > 0, got {tolerance}")
        super().__init__(plant_key or points_digest(self.points), cache_dir)

    def params_key(self) -> str:
        return f"render-v1 tol={self.tolerance!r} renderer={self.renderer.key}"

    def compute(self, view: View) -> np.ndarray:
        return project_visible(self.points, self.renderer.render_view(view), self.tolerance)
