"""A simulated depth camera: metric depth and per-pixel leaf labels from pybullet.

Poses are ``cam_to_world`` (4, 4) in the optical frame used across the
project (RDF: x right, y down, z forward).  pybullet's renderer works in the
OpenGL frame (x right, y up, looking down -z) with column-major matrices;
that conversion lives here and nowhere else.  Depth is metric distance along
the optical axis, recovered from the z-buffer as
``z = far * near / (far - (far - near) * d)`` (FACTS.md).  Pixel (row i,
column j) covers image coordinates [j, j+1) x [i, i+1); its ray passes
through the pixel centre (j + 0.5, i + 0.5).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

_RDF_TO_GL = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels plus the usable depth range (metres)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    near: float = 0.07
    far: float = 0.50

    def __post_init__(self):
        if self.width < 1 or self.height < 1 or self.fx <= 0 or self.fy <= 0:
            raise ValueError(f"bad intrinsics {self}")
        if not 0 < self.near < self.far:
            raise ValueError(f"need 0 < near < far, got near={self.near}, far={self.far}")

    @staticmethod
    def from_fov(width: int, height: int, hfov_deg: float, vfov_deg: float, near: float = 0.07, far: float = 0.50) -> "Intrinsics":
        """Centred pinhole with the given horizontal and vertical fields of view."""
        fx = 0.5 * width / np.tan(np.radians(hfov_deg) / 2)
        fy = 0.5 * height / np.tan(np.radians(vfov_deg) / 2)
        return Intrinsics(width, height, float(fx), float(fy), width / 2.0, height / 2.0, near, far)

    @staticmethod
    def d405(width: int = 424, height: int = 240) -> "Intrinsics":
        """RealSense D405-like: ~87 x 58 degrees, 7-50 cm usable range (FACTS.md)."""
        return Intrinsics.from_fov(width, height, 87.0, 58.0, 0.07, 0.50)

    def fov_deg(self) -> tuple[float, float]:
        """(horizontal, vertical) field of view, degrees."""
        return (float(2 * np.degrees(np.arctan(self.width / 2 / self.fx))),
                float(2 * np.degrees(np.arctan(self.height / 2 / self.fy))))

    def scaled(self, factor: float) -> "Intrinsics":
        """The same field of view at ``factor`` x the resolution."""
        return Intrinsics(max(1, round(self.width * factor)), max(1, round(self.height * factor)), self.fx * factor,
                          self.fy * factor, self.cx * factor, self.cy * factor, self.near, self.far)

    def gl_projection(self, near: float, far: float) -> np.ndarray:
        """(4, 4) OpenGL projection matrix reproducing these intrinsics."""
        w, h = self.width, self.height
        return np.array([
            [2 * self.fx / w, 0, 1 - 2 * self.cx / w, 0],
            [0, 2 * self.fy / h, 2 * self.cy / h - 1, 0],
            [0, 0, -(far + near) / (far - near), -2 * far * near / (far - near)],
            [0, 0, -1, 0],
        ])


@dataclass(frozen=True)
class NoiseModel:
    """Depth sensor noise: axial error growing with z^2, dropout at grazing angles and at random."""

    sigma_per_m2: float = 0.004
    """Axial standard deviation = this x z^2 (metres; 1 mm at 0.5 m)."""
    grazing_deg: float = 78.0
    """Pixels whose surface is seen more obliquely than this (from the depth gradient) drop out."""
    dropout: float = 0.01
    """Fraction of remaining valid pixels dropped at random."""


@dataclass(frozen=True, eq=False)
class DepthFrame:
    """One rendered frame.

    Attributes:
        depth: (H, W) float64 metres along the optical axis; NaN where not valid.
        leaf: (H, W) int32 dense leaf index of the surface hit; -1 other organ,
            ground or background.
        body: (H, W) int32 pybullet body uid hit, -1 for background.
        valid: (H, W) bool, a depth within [near, far] on some body (after noise dropout).
        intrinsics: the camera's intrinsics.
        cam_to_world: (4, 4) float64, RDF camera to world.
        timestamp: seconds (simulation time if the caller gives it, else wall time).
    """

    depth: np.ndarray
    leaf: np.ndarray
    body: np.ndarray
    valid: np.ndarray
    intrinsics: Intrinsics
    cam_to_world: np.ndarray
    timestamp: float

    # the attributes planner.visibility's DepthImage protocol reads
    @property
    def fx(self) -> float:
        return self.intrinsics.fx

    @property
    def fy(self) -> float:
        return self.intrinsics.fy

    @property
    def cx(self) -> float:
        return self.intrinsics.cx

    @property
    def cy(self) -> float:
        return self.intrinsics.cy

    def points_camera(self) -> tuple[np.ndarray, np.ndarray]:
        """Valid pixels back-projected: (K, 3) float64 metres in the camera (RDF) frame, and (K, 2) (row, col)."""
        i, j = np.nonzero(self.valid)
        z = self.depth[i, j]
        k = self.intrinsics
        x = (j + 0.5 - k.cx) * z / k.fx
        y = (i + 0.5 - k.cy) * z / k.fy
        return np.stack([x, y, z], 1), np.stack([i, j], 1)

    def points_world(self) -> tuple[np.ndarray, np.ndarray]:
        """(K, 3) float64 metres, world, of the valid pixels, and their (K,) int32 leaf labels."""
        pc, ij = self.points_camera()
        r, t = self.cam_to_world[:3, :3], self.cam_to_world[:3, 3]
        return pc @ r.T + t, self.leaf[ij[:, 0], ij[:, 1]]


def view_matrix_gl(cam_to_world: np.ndarray) -> np.ndarray:
    """(4, 4) OpenGL world-to-camera matrix of an RDF ``cam_to_world``."""
    r = np.asarray(cam_to_world)[:3, :3] @ _RDF_TO_GL
    t = np.asarray(cam_to_world)[:3, 3]
    m = np.eye(4)
    m[:3, :3] = r.T
    m[:3, 3] = -r.T @ t
    return m


def render(world, cam_to_world: np.ndarray, intrinsics: Intrinsics = Intrinsics.d405(),
           noise: NoiseModel | None = None, rng: np.random.Generator | None = None,
           timestamp: float | None = None) -> DepthFrame:
    """Render depth and segmentation of ``world`` (a :class:`~sim.world.SimWorld`) from ``cam_to_world``.

    The z-buffer is rendered with clip planes slightly wider than the usable
    range, so that surfaces just outside it are reported invalid rather than clipped
    into something else.  ``noise`` needs ``rng``.
    """
    pb, c = world.pb, world.client
    k = intrinsics
    near, far = 0.5 * k.near, 2.0 * k.far
    view = view_matrix_gl(cam_to_world)
    # TinyRenderer samples pixel (i, j) at image point (j, i + 1) of the projection it is given
    # (measured: back-projected planes are exact to 1e-7 m); shift the principal point by half a
    # pixel each way so that the sample is the pixel centre (j + 0.5, i + 0.5) of ``intrinsics``.
    proj = replace(k, cx=k.cx - 0.5, cy=k.cy + 0.5).gl_projection(near, far)
    _, _, _, zbuf, seg = pb.getCameraImage(
        k.width, k.height, viewMatrix=view.T.ravel().tolist(), projectionMatrix=proj.T.ravel().tolist(),
        renderer=pb.ER_TINY_RENDERER, flags=pb.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX, physicsClientId=c,
    )
    d = np.asarray(zbuf, np.float64).reshape(k.height, k.width)
    seg = np.asarray(seg, np.int64).reshape(k.height, k.width)
    body = np.where(seg < 0, -1, seg & 0xFFFFFF).astype(np.int32)
    z = far * near / (far - (far - near) * d)
    valid = (body >= 0) & (z >= k.near) & (z <= k.far)
    if noise is not None:
        if rng is None:
            raise ValueError("a noise model needs a seeded np.random.Generator")
        z, valid = _apply_noise(z, valid, k, noise, rng)
    leaf_of = getattr(getattr(world, "plant", None), "body_leaf", {}) or {}
    lut_keys = np.array(sorted(leaf_of), np.int64)
    leaf = np.full(body.shape, -1, np.int32)
    if len(lut_keys):
        lut = np.full(int(lut_keys.max()) + 2, -1, np.int32)
        lut[lut_keys] = [leaf_of[u] for u in lut_keys]
        inside = (body >= 0) & (body <= lut_keys.max())
        leaf[inside] = lut[body[inside]]
    depth = np.where(valid, z, np.nan)
    return DepthFrame(depth, leaf, body, valid, k, np.array(cam_to_world, np.float64),
                      time.time() if timestamp is None else float(timestamp))


def _apply_noise(z: np.ndarray, valid: np.ndarray, k: Intrinsics, noise: NoiseModel, rng: np.random.Generator):
    """Axial z^2 noise, grazing-angle and random dropout; returns (z, valid)."""
    zz = np.where(valid, z, np.nan)
    # surface slope from the depth gradient: tan(angle) = |dz/dx| in metric units
    gy, gx = np.gradient(zz)
    with np.errstate(invalid="ignore", divide="ignore"):
        dzdx = gx * k.fx / zz
        dzdy = gy * k.fy / zz
        cos = 1.0 / np.sqrt(1.0 + dzdx**2 + dzdy**2)
    grazing = ~(cos >= np.cos(np.radians(noise.grazing_deg)))  # NaN gradients (edges) count as grazing
    keep = valid & ~grazing & (rng.random(z.shape) >= noise.dropout)
    noisy = z + rng.normal(0.0, 1.0, z.shape) * noise.sigma_per_m2 * z**2
    return noisy, keep
