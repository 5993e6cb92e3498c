"""Rerun logging helpers: one explicit RecordingStream, no global recording.

Entity layout shared by every recording the project writes:

* ``world/plant``: the plant cloud, ``class_ids`` = dense leaf index + 1
  (0 = not a leaf) with an AnnotationContext naming each leaf;
* ``world/candidates/view_KK``: Transform3D (camera to world) + Pinhole
  (RDF), and ``.../depth`` the depth image captured there;
* ``metrics/...``: Scalars over the ``step`` (and ``sim_time``) timelines.

Reading a recording back: :func:`entity_rows` (``rerun.chunk.RrdReader``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

LEAF_PALETTE = np.array([
    [31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189], [140, 86, 75],
    [227, 119, 194], [188, 189, 34], [23, 190, 207], [174, 199, 232], [255, 187, 120], [152, 223, 138],
], np.uint8)


def open_recording(app: str, path: Path | None = None, spawn: bool = False):
    """A RecordingStream saving to ``path`` (an .rrd file) or spawning the viewer."""
    import rerun as rr

    rec = rr.RecordingStream(app)
    if spawn:
        rec.spawn()
    elif path is not None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        rec.save(str(path))
    else:
        raise ValueError("give an .rrd path or spawn=True")
    return rec


def log_plant(rec, points: np.ndarray, leaf_index: np.ndarray, entity: str = "world/plant") -> None:
    """Static plant cloud coloured by leaf: (N, 3) metres world, (N,) dense leaf index (-1 not a leaf)."""
    import rerun as rr

    n_leaves = int(leaf_index.max()) + 1 if len(leaf_index) and leaf_index.max() >= 0 else 0
    infos = [rr.AnnotationInfo(id=0, label="not a leaf", color=[120, 110, 90])]
    infos += [rr.AnnotationInfo(id=k + 1, label=f"leaf {k}", color=LEAF_PALETTE[k % len(LEAF_PALETTE)].tolist())
              for k in range(n_leaves)]
    rec.log(entity, rr.AnnotationContext(infos), static=True)
    rec.log(entity, rr.Points3D(points, class_ids=(leaf_index + 1).astype(np.uint16), radii=0.0008), static=True)


def log_camera(rec, entity: str, cam_to_world: np.ndarray, fx: float, fy: float, width: int, height: int,
               static: bool = True) -> None:
    """A camera frustum: Transform3D (RDF camera to world) and Pinhole at ``entity``."""
    import rerun as rr

    rec.log(entity, rr.Transform3D(translation=cam_to_world[:3, 3], mat3x3=cam_to_world[:3, :3]), static=static)
    rec.log(entity, rr.Pinhole(focal_length=[float(fx), float(fy)], width=int(width), height=int(height),
                               camera_xyz=rr.ViewCoordinates.RDF, image_plane_distance=0.05), static=static)


def log_depth(rec, entity: str, depth: np.ndarray) -> None:
    """A (H, W) metre depth image (NaN = no return, logged as 0)."""
    import rerun as rr

    rec.log(entity, rr.DepthImage(np.nan_to_num(depth, nan=0.0).astype(np.float32), meter=1.0))


def log_scalar(rec, entity: str, value: float) -> None:
    import rerun as rr

    rec.log(entity, rr.Scalars([float(value)]))


def entity_rows(path) -> dict[str, int]:
    """Rows per entity path of an .rrd file (for tests and checks)."""
    from rerun.chunk import RrdReader

    rows: dict[str, int] = {}
    for chunk in RrdReader(str(path)).stream().to_chunks():
        rows[str(chunk.entity_path)] = rows.get(str(chunk.entity_path), 0) + int(chunk.num_rows)
    return rows
