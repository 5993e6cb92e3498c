"""F1 of a flown reconstruction the way a real pipeline can be scored: at a fixed density, in the world frame and
after a rigid alignment to the reference.

* Fixed density.  F1 against a point reference rises with the number of points the reconstruction holds:
  duplicate noisy points near one spot each count for precision and raise recall (FACTS.md: thinning the
  demo's reconstruction to G's point count dropped recall from 0.63 to 0.43).  So the reconstruction is
  thinned to the reference's own spacing first: one point per ``spacing`` cell, the one nearest the cell's
  mean (a point that was observed, not an average the metric made up).  Every point duplicated scores the same.
* Aligned.  An onboard pipeline cannot see a global offset of its whole map against the world (a drift
  common to every frame); G's world frame penalises it.  The aligned score first moves the thinned
  reconstruction rigidly onto G with Open3D's point-to-point ICP (coarse to fine), and reports the transform.
* Headline: the aligned fixed-density F1 at 5 mm.  At the D405's noise (sigma ~1-5 mm over 10-20 cm at
  848 x 480) a 2 mm tolerance measures the sensor, not where the views looked; 5 mm measures coverage.

The paper's own metric (:func:`~leafnbv.scenarios.evaluation.metrics.f1_sensitivity` of every point, world
frame) is unchanged and still reported beside it.
"""

from __future__ import annotations

import numpy as np

from leafnbv.cells import point_cell_codes
from leafnbv.scenarios.evaluation.metrics import check_points, f1_sensitivity

HEADLINE_TOLERANCE = 0.005
"""Metres: the tolerance of the headline F1 (see the module)."""
TOLERANCES = (0.002, 0.005)
ALIGN_STAGES = (0.02, 0.008, 0.003)
"""Metres: ICP correspondence distances, coarse to fine (the VIO drift of a demo mission is ~2 cm)."""
ALIGN_DECIMALS = 9
"""Each stage's transform is rounded to this many decimals (nanometres, nanoradians).  Open3D sums ICP on TBB
threads, split differently per call, so the last bits of a fit differ between runs; rounding makes a run's
alignment repeat (unless a value lies within its jitter, ~1e-13, of a rounding boundary).  One thread
(:func:`leafnbv.open3d_threads.one_thread`, which the flown pipeline's registration uses) repeats the bits
exactly, but it took this alignment 2.13-2.19 s on the demo against 1.15-1.20 s on two threads."""
HEADLINE = ("aligned fixed-density F1 at 5 mm: the reconstruction thinned to G's 1.5 mm spacing (duplicates do "
            "not count) and rigidly aligned to G (a global offset no onboard pipeline can see is not penalised); "
            "at the D405's depth noise a 2 mm tolerance measures the sensor, 5 mm the coverage")


def thin_to_spacing(points: np.ndarray, spacing: float) -> np.ndarray:
    """(K,) int64 indices of ``points`` (N, 3 metres) keeping one per ``spacing`` cell, the point nearest its
    cell's mean, in the cells' lexicographic order (so the same set of points, in any order and with any
    duplicates, thins to the same points in the same order).  Vectorised; ties go to the lexicographically
    smaller point."""
    p = check_points(points, "points")
    if len(p) == 0:
        return np.zeros(0, np.int64)
    _, inv = np.unique(point_cell_codes(p, spacing), return_inverse=True)
    inv = inv.ravel()
    n = int(inv.max()) + 1
    count = np.bincount(inv, minlength=n)
    mean = np.stack([np.bincount(inv, p[:, i], n) for i in range(3)], 1) / count[:, None]
    d = np.round(np.linalg.norm(p - mean[inv], axis=1), 9)  # nanometres: rounding must not break a tie
    order = np.lexsort((p[:, 2], p[:, 1], p[:, 0], d, inv))  # by cell, distance, then the coordinates
    first = np.r_[True, inv[order][1:] != inv[order][:-1]]
    return order[first]


def align_to(source: np.ndarray, target: np.ndarray, stages=ALIGN_STAGES) -> np.ndarray:
    """(4, 4) rigid transform taking ``source`` (N, 3 metres) onto ``target`` (M, 3) by point-to-point ICP at
    each correspondence distance of ``stages`` in turn, from the identity."""
    import open3d as o3d

    reg = o3d.pipelines.registration
    src, dst = o3d.geometry.PointCloud(), o3d.geometry.PointCloud()
    src.points = o3d.utility.Vector3dVector(np.asarray(source, np.float64))
    dst.points = o3d.utility.Vector3dVector(np.asarray(target, np.float64))
    t = np.eye(4)
    for d in stages:
        res = reg.registration_icp(src, dst, d, t, reg.TransformationEstimationPointToPoint(),
                                   reg.ICPConvergenceCriteria(max_iteration=30))
        if len(res.correspondence_set) >= 3:
            t = np.round(np.asarray(res.transformation), ALIGN_DECIMALS)  # the bottom row stays (0, 0, 0, 1)
    return t


def _scores(points, reference, tolerances) -> dict:
    out = {}
    for t, r in f1_sensitivity(points, reference, tolerances).items():
        out[f"{t * 1e3:g}mm"] = {"f1": r.f1, "precision": r.precision, "recall": r.recall}
    return out


def fixed_density_f1(reconstruction: np.ndarray, reference: np.ndarray, spacing: float,
                     tolerances=TOLERANCES) -> dict:
    """F1 of ``reconstruction`` (R, 3 metres world) against ``reference`` (G, 3; not empty) thinned to
    ``spacing`` metres: ``{"world": {"2mm": {f1, precision, recall}, ...}, "aligned": {...}, "alignment":
    {"translation_m", "rotation_deg"}, "points": thinned count, "headline": aligned F1 at 5 mm}``."""
    r = check_points(reconstruction, "reconstruction")
    g = check_points(reference, "reference")
    thin = r[thin_to_spacing(r, spacing)]
    world = _scores(thin, g, tolerances)
    if len(thin) >= 3:
        t = align_to(thin, g)
        moved = thin @ t[:3, :3].T + t[:3, 3]
    else:
        t, moved = np.eye(4), thin
    aligned = _scores(moved, g, tolerances)
    angle = float(np.degrees(np.arccos(np.clip((np.trace(t[:3, :3]) - 1) / 2, -1, 1))))
    key = f"{HEADLINE_TOLERANCE * 1e3:g}mm"
    return {"world": world, "aligned": aligned, "points": int(len(thin)), "spacing_m": float(spacing),
            "alignment": {"translation_m": float(np.linalg.norm(t[:3, 3])), "rotation_deg": angle},
            "headline": aligned[key]["f1"] if key in aligned else None, "headline_is": HEADLINE}
