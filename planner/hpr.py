"""Hidden point removal (Katz, Tal and Basri 2007) through Open3D, guarded.

Open3D's operator flips every point about a sphere of radius ``radius``
centred on the camera and keeps the points whose flipped image lies on the
convex hull.  The radius is an absolute length in the cloud's units (metres
here); the paper uses 50.  Qhull fails on tiny or flat inputs: those return
every point of a set too small to hull, or raise :class:`VisibilityError`.
"""

from __future__ import annotations

import numpy as np

from leafnbv.errors import LeafnbvError

#: The paper's HPR radius, metres (Sec. VI).
PAPER_RADIUS = 50.0


class VisibilityError(LeafnbvError, RuntimeError):
    """Visibility could not be computed for a view; says which and why."""


def hpr_visible(points: np.ndarray, camera: np.ndarray, radius: float = PAPER_RADIUS) -> np.ndarray:
    """Indices of the points visible from ``camera``.

    Args:
        points: (N, 3) float64 metres, world frame.
        camera: (3,) float64 metres, world frame; must not coincide with a point.
        radius: HPR sphere radius, metres.

    Returns:
        (K,) int64 sorted unique indices into ``points``.
    """
    import open3d as o3d

    points = np.asarray(points, dtype=np.float64)
    camera = np.asarray(camera, dtype=np.float64).reshape(3)
    if radius <= 0:
        raise VisibilityError(f"HPR radius must be > 0, got {radius}")
    n = len(points)
    if n == 0:
        return np.zeros(0, np.int64)
    if n < 4:
        return np.arange(n, dtype=np.int64)  # too few to hull: all are on it
    rel = points - camera
    if np.linalg.matrix_rank(rel - rel.mean(0), tol=1e-12) < 3 and np.linalg.matrix_rank(rel, tol=1e-12) < 3:
        # coplanar with the camera: the flipped set is flat and Qhull fails
        raise VisibilityError("HPR needs points that are not coplanar with the camera")
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.array(points)))  # Open3D needs a writable copy
    try:
        _, idx = pcd.hidden_point_removal(camera, radius)
    except RuntimeError as exc:
        raise VisibilityError(f"HPR (Qhull) failed on {n} points from camera {camera.round(4).tolist()}: {exc}") from exc
    return np.unique(np.asarray(idx, dtype=np.int64))
