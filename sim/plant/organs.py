"""Surface geometry of plant organs, as small triangle meshes, and sampling on them.

Every builder returns ``(vertices, triangles)``: vertices (V, 3) float64
metres in the organ's own frame or the world frame (as documented), triangles
(T, 3) int64 indices.  :func:`sample_surface` turns a mesh into points spread
uniformly by area, which is how the generator reaches LAST-Straw-like density.
"""

from __future__ import annotations

import numpy as np

Mesh = tuple[np.ndarray, np.ndarray]


def grid_triangles(nu: int, nv: int) -> np.ndarray:
    """(2 (nu-1)(nv-1), 3) int64 triangles of an nu x nv vertex grid stored row-major (u slow)."""
    i, j = np.meshgrid(np.arange(nu - 1), np.arange(nv - 1), indexing="ij")
    a = (i * nv + j).ravel()
    b, c, d = a + 1, a + nv, a + nv + 1
    return np.concatenate([np.stack([a, c, b], 1), np.stack([b, c, d], 1)]).astype(np.int64)


def triangle_areas(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(T,) float64 m^2 area of each triangle."""
    v, f = np.asarray(vertices, np.float64), np.asarray(triangles, np.int64)
    p0, p1, p2 = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    (ax, ay, az), (bx, by, bz) = (p1 - p0).T, (p2 - p0).T
    # the cross product and its norm written out: np.cross's and np.linalg.norm's own operations, in their
    # order (the same bits), without their copies (a generated plant samples ~10^5 triangles a stage)
    cx, cy, cz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    return 0.5 * np.sqrt(cx * cx + cy * cy + cz * cz)


def mesh_area(mesh: Mesh) -> float:
    """Total area, m^2."""
    return float(triangle_areas(*mesh).sum())


def rotation_zyx(yaw: float, pitch: float, roll: float = 0.0) -> np.ndarray:
    """(3, 3) rotation R = Rz(yaw) Ry(pitch) Rx(roll); angles in radians."""
    cy, sy, cp, sp, cr, sr = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


def leaflet(length: float, width: float, fold_deg: float, cup: float, bend: float,
            n_teeth: int, tooth_depth: float, nu: int = 44, nv: int = 23) -> Mesh:
    """A serrated, cupped, midrib-folded strawberry leaflet in its own frame.

    Frame: x along the midrib from the base (x = 0) to the tip (x = length),
    y across the blade, z up out of the blade.  The outline is obovate (widest
    at ~60 % of the length); teeth cut ``tooth_depth`` (fraction of the local
    half-width) into the outer 80 % of the margin.  ``fold_deg`` raises each
    half about the midrib (a V), ``cup`` (fraction of width) lifts the margins
    further, ``bend`` (fraction of length) droops (negative) or lifts the tip.
    ``nv`` must be odd so that a vertex row runs along the midrib crease.
    """
    s = np.linspace(0.0, 1.0, nu)
    t = np.linspace(-1.0, 1.0, nv)
    prof = np.sin(np.pi * np.clip(s, 0, 1) ** 0.8) ** 0.85
    prof = np.maximum(prof, 0.0)
    tooth = np.where(s > 0.2, 1.0 - tooth_depth * ((s * n_teeth) % 1.0), 1.0)
    half = 0.5 * width * prof * tooth  # (nu,)
    S, T = np.meshgrid(s, t, indexing="ij")
    x = S * length
    y = T * half[:, None]
    z = (np.tan(np.radians(fold_deg)) * np.abs(y)
         + cup * width * T**2 * prof[:, None]
         + bend * length * S**2)
    return np.stack([x.ravel(), y.ravel(), z.ravel()], 1), grid_triangles(nu, nv)


def tube(path: np.ndarray, radius: float, n_around: int = 10) -> Mesh:
    """A tube of ``radius`` metres around a polyline ``path`` (K, 3), world frame."""
    path = np.asarray(path, dtype=np.float64)
    tang = np.gradient(path, axis=0)
    tang /= np.linalg.norm(tang, axis=1, keepdims=True) + 1e-12
    ref = np.where(np.abs(tang[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    n1 = np.cross(tang, ref)
    n1 /= np.linalg.norm(n1, axis=1, keepdims=True)
    n2 = np.cross(tang, n1)
    ang = np.linspace(0, 2 * np.pi, n_around + 1)
    ring = np.cos(ang)[None, :, None] * n1[:, None, :] + np.sin(ang)[None, :, None] * n2[:, None, :]
    verts = path[:, None, :] + radius * ring
    return verts.reshape(-1, 3), grid_triangles(len(path), n_around + 1)


def ellipsoid(radii: tuple[float, float, float], nu: int = 16, nv: int = 24) -> Mesh:
    """An ellipsoid centred at the origin with semi-axes ``radii`` (x, y, z) metres."""
    th = np.linspace(0, np.pi, nu)
    ph = np.linspace(0, 2 * np.pi, nv)
    TH, PH = np.meshgrid(th, ph, indexing="ij")
    v = np.stack([radii[0] * np.sin(TH) * np.cos(PH), radii[1] * np.sin(TH) * np.sin(PH), radii[2] * np.cos(TH)], -1)
    return v.reshape(-1, 3), grid_triangles(nu, nv)


def berry(length: float, radius: float, nu: int = 16, nv: int = 20) -> Mesh:
    """A conical-ovoid berry hanging tip down, its calyx at the origin, z up."""
    s = np.linspace(0, 1, nu)
    ph = np.linspace(0, 2 * np.pi, nv)
    S, PH = np.meshgrid(s, ph, indexing="ij")
    r = radius * np.sin(np.pi * np.clip(S, 0, 1) ** 0.7)
    v = np.stack([r * np.cos(PH), r * np.sin(PH), -length * S], -1)
    return v.reshape(-1, 3), grid_triangles(nu, nv)


def flower(radius: float, n_petals: int = 5, nu: int = 10, nv: int = 60) -> Mesh:
    """A flat five-petalled flower disc in the z = 0 plane, centred at the origin."""
    r = np.linspace(0, 1, nu)
    ph = np.linspace(0, 2 * np.pi, nv)
    R, PH = np.meshgrid(r, ph, indexing="ij")
    outline = radius * (0.7 + 0.3 * np.abs(np.cos(0.5 * n_petals * PH)))
    v = np.stack([R * outline * np.cos(PH), R * outline * np.sin(PH), 0.1 * radius * R**2], -1)
    return v.reshape(-1, 3), grid_triangles(nu, nv)


def disc(radius: float, nu: int = 8, nv: int = 48) -> Mesh:
    """A flat disc of ``radius`` metres in z = 0, centred at the origin."""
    r = np.linspace(0, radius, nu)
    ph = np.linspace(0, 2 * np.pi, nv)
    R, PH = np.meshgrid(r, ph, indexing="ij")
    v = np.stack([R * np.cos(PH), R * np.sin(PH), np.zeros_like(R)], -1)
    return v.reshape(-1, 3), grid_triangles(nu, nv)


def transform(mesh: Mesh, rot: np.ndarray, offset) -> Mesh:
    """Rotate by (3, 3) ``rot`` then translate by (3,) ``offset`` metres."""
    v, f = mesh
    return v @ np.asarray(rot).T + np.asarray(offset, dtype=np.float64), f


def scale(mesh: Mesh, k: float) -> Mesh:
    """Scale uniformly about the origin."""
    return mesh[0] * k, mesh[1]


def sample_triangles(vertices: np.ndarray, triangles: np.ndarray, n: int,
                     rng: np.random.Generator, areas: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points spread uniformly by area, and the triangle each lies on.

    Returns (n, 3) float64 points in the mesh's frame and (n,) int64 triangle
    indices.  ``areas``: the (T,) :func:`triangle_areas`, if the caller has them.  Raises ValueError if the
    mesh has no area.
    """
    v, f = np.asarray(vertices, np.float64), np.asarray(triangles, np.int64)
    areas = triangle_areas(v, f) if areas is None else areas
    total = areas.sum()
    if not total > 0:
        raise ValueError("mesh has no area to sample")
    faces = rng.choice(len(f), size=n, p=areas / total).astype(np.int64)
    r1 = np.sqrt(rng.random(n))
    r2 = rng.random(n)
    corners = f[faces]
    p0, p1, p2 = v[corners[:, 0]], v[corners[:, 1]], v[corners[:, 2]]  # contiguous, not strided views
    pts = (1 - r1)[:, None] * p0 + (r1 * (1 - r2))[:, None] * p1 + (r1 * r2)[:, None] * p2
    return pts, faces


def sample_surface(mesh: Mesh, spacing: float, rng: np.random.Generator, noise: float = 0.0) -> np.ndarray:
    """(M, 3) float64 points spread uniformly by area, about one per ``spacing``^2.

    ``noise`` (metres, standard deviation) displaces each point along its
    triangle's normal, as a scanner's range noise would.
    """
    v, f = mesh
    areas = triangle_areas(v, f)
    total = areas.sum()
    n = int(rng.poisson(total / spacing**2)) if total > 0 else 0
    if n == 0:
        return np.zeros((0, 3))
    pts, tri = sample_triangles(v, f, n, rng, areas)
    if noise > 0:
        p = v[f[tri]]
        nrm = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True) + 1e-15
        pts += nrm * rng.normal(0.0, noise, size=(n, 1))
    return pts
