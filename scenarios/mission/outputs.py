"""A mission's folder: summary.json, steps.csv, reconstruction.ply, meshes/, mission.png (from viz).

Every file is written atomically.  :func:`write_partial` runs after every
step, so a crash leaves a valid ``summary.json`` marked ``"partial": true``
and the reconstruction so far.
"""

from __future__ import annotations

from dataclasses import asdict, fields
from enum import Enum
from pathlib import Path

import numpy as np

from leafnbv.atomicio import write_csv_atomic, write_json_atomic
from leafnbv.scenarios.evaluation.metrics import f1_sensitivity
from leafnbv.scenarios.mission.record import Step
from leafnbv.sim.plant.cloud import LEAF, PlantCloud
from leafnbv.sim.plant.io import write_ply


def _plain(v):
    if isinstance(v, Enum):
        return v.value
    if isinstance(v, float) and not np.isfinite(v):
        return None
    if isinstance(v, (np.floating, np.integer)):
        return _plain(v.item())
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    return v


def reconstruction_cloud(rec) -> PlantCloud:
    """The observed points as a labelled cloud: class 1, instance = the leaf's dense index."""
    pts, leaf = rec.seen.reconstruction
    return PlantCloud(pts, np.tile([40, 170, 60], (len(pts), 1)), np.full(len(pts), LEAF), leaf,
                      name=f"{rec.setup.plant_name}_reconstruction", source="leafnbv closed-loop mission, 1 mm voxels")


NO_LEAF = "no view saw a leaf"
"""What the summary's ``detail`` says of a mission whose reconstruction holds no leaf point (F1 undefined)."""


def summary(rec, partial: bool) -> dict:
    s = rec.setup.scenario
    pts, _ = rec.seen.reconstruction
    saw = len(pts) > 0  # the reconstruction holds leaf pixels only
    f1 = {}
    if not saw:  # no F1: precision has nothing to count, and F1 = 0 would read as a score
        pass
    elif partial:  # after every step: the step's own F1, not the sensitivity sweep
        f1 = {f"{s.metrics.f1_tolerance * 1e3:g}mm": {"f1": rec.seen.steps[-1].f1 if rec.seen.steps else None}}
    elif rec.scene.reference_points is not None and len(rec.scene.reference_points):
        tols = sorted({0.001, 0.002, 0.005, s.metrics.f1_tolerance})
        f1 = {f"{t * 1e3:g}mm": asdict(r) for t, r in f1_sensitivity(pts, rec.scene.reference_points, tols).items()}
    main = f1.get(f"{s.metrics.f1_tolerance * 1e3:g}mm", {})
    fixed = None
    if saw and not partial and rec.scene.reference_points is not None and len(rec.scene.reference_points):
        from leafnbv.scenarios.evaluation.fixed_density import fixed_density_f1
        from leafnbv.scenarios.mission.planning import REFERENCE_VOXEL

        fixed = fixed_density_f1(pts, rec.scene.reference_points, REFERENCE_VOXEL)
    pipe = rec.seen.pipeline
    leaves = rec.scene.leaf_points if rec.scene.leaf_points is not None else np.zeros((0, 3))
    steps, transits = rec.seen.steps, (rec.flight.takeoff, rec.flight.landing)
    return _plain({
        "partial": partial, "status": rec.outcome.status,
        "detail": rec.outcome.detail if saw or partial else "; ".join(x for x in (rec.outcome.detail, NO_LEAF) if x),
        "saw_leaf": saw,
        "plant": rec.setup.plant_name, "seed": s.seed, "scenario": asdict(s),
        "views": [r.view for r in steps], "n_views": len(steps),
        "budget_m": rec.setup.budget if rec.setup.budget_unit == "m" else None,
        "budget_wh": rec.setup.budget if rec.setup.budget_unit == "Wh" else None, "budget_unit": rec.setup.budget_unit,
        "flown_total_m": rec.flight.flown_total,
        "flown_tour_m": rec.flight.flown_tour,
        "takeoff": asdict(rec.flight.takeoff) if rec.flight.takeoff else None,
        "landing": asdict(rec.flight.landing) if rec.flight.landing else None,
        "transits_charged": rec.setup.charge_transits,
        "planned_total_m": rec.flight.planned_total,
        "planned_tour_m": max(0.0, rec.flight.planned_total - sum(x.planned_m for x in transits if x)),
        "chord_total_m": chord_flown(rec),
        "chord_tour_m": _chord_tour(rec, [r.view for r in steps]),
        "unsafe_views": list(rec.setup.unsafe_views), "s1": int(rec.setup.cands.start), "s1_note": rec.setup.s1_note,
        "budget_used_pct": 100.0 * rec.charged / rec.setup.budget,
        "legs": [{"view": r.view, "chord_m": r.chord_m, "planned_m": r.planned_m, "flown_m": r.flown_m} for r in steps[1:]],
        "f1": main.get("f1"), "precision": main.get("precision"), "recall": main.get("recall"),
        "f1_sensitivity": f1, "reconstruction_points": int(len(pts)),
        "f1_headline": fixed["headline"] if fixed else None,
        "f1_headline_is": fixed["headline_is"] if fixed else None,
        "f1_fixed_density": fixed,
        "pipeline": None if pipe is None else {
            "state_estimate": s.state.estimate, "method": s.reconstruction.method, "labels": s.reconstruction.labels,
            "registration": bool(s.reconstruction.registration and s.state.estimate != "truth"),
            "seconds": dict(pipe.seconds), "frames": len(pipe.frames)},
        "pose_errors": [] if pipe is None else pipe.pose_errors(),
        "reference_points": int(len(rec.scene.reference_points)) if rec.scene.reference_points is not None else 0,
        "recall_all_leaves": None if partial else recall_of(pts, leaves, s.metrics.f1_tolerance),
        "leaf_points": int(len(leaves)),
        "surface": rec.outcome.surface.to_dict() if rec.outcome.surface is not None else None,
        "planner_model": rec.setup.provenance.as_dict(),
        "energy": rec.outcome.energy.summary() if rec.outcome.energy is not None else None,
        "timings_s": asdict(rec.outcome.timings),
    })


def chord_flown(rec) -> float:
    """Metres: the straight lines of the tour legs flown, to each captured view and, once it was flown, back
    to s1 (the landing comes after it): the chord counterpart of ``flown_tour_m``, equal to ``chord_tour_m``
    once the mission came back.  Take-off and landing, from and to the pad (no view), have no chord here.

    It was the legs to the views alone, without the return, so a finished mission's "total" (2.30 m) came
    out shorter than its tour (2.46 m)."""
    views = [r.view for r in rec.seen.steps]
    legs = float(sum(r.chord_m for r in rec.seen.steps))
    if rec.flight.landing is None or len(views) < 2:
        return legs
    return legs + float(np.linalg.norm(rec.setup.cands.positions[views[-1]] - rec.setup.cands.positions[views[0]]))


def recall_of(points: np.ndarray, leaves: np.ndarray, tolerance: float) -> float | None:
    """Fraction of ``leaves`` (L, 3) metres, every true leaf point, that some of ``points`` (R, 3) lies closer to
    than ``tolerance``: recall against all leaf points, seen from the candidates or not (None without leaves)."""
    if not len(leaves):
        return None
    from leafnbv.scenarios.evaluation.metrics import f1_score

    return f1_score(points, leaves, tolerance).recall


def _chord_tour(rec, views) -> float:
    """The paper's cost of the views flown: the closed Euclidean tour between camera positions, metres."""
    from leafnbv.planner.views import distance_matrix, tour_cost

    return tour_cost(distance_matrix(rec.setup.cands.positions), views) if len(views) > 1 else 0.0


STEP_COLUMNS = ["phase", *(f.name for f in fields(Step))]
OUTPUT_FILES = ("summary.json", "steps.csv", "reconstruction.ply", "mission.png", "mission.rrd")
"""What a mission writes into its folder (and ``meshes/leaf_*.obj``)."""


def written_outputs(out: Path) -> list[str]:
    """The outputs ``out`` holds, in :data:`OUTPUT_FILES` order (``meshes/`` after the reconstruction, when it
    holds a leaf mesh): what a run may say it wrote."""
    names = [n for n in OUTPUT_FILES if (out / n).is_file()]
    if any((out / "meshes").glob("leaf_*.obj")):
        names.insert(names.index("reconstruction.ply") + 1 if "reconstruction.ply" in names else len(names), "meshes/")
    return names


def clear_outputs(out: Path) -> None:
    """Remove a previous mission's outputs and any temporary file a killed writer left, so the folder never
    mixes two runs; other files are left alone."""
    from leafnbv.atomicio import remove_stray_parts

    for name in OUTPUT_FILES:
        (out / name).unlink(missing_ok=True)
    meshes = out / "meshes"
    if meshes.is_dir():
        for f in meshes.glob("leaf_*.obj"):
            f.unlink()
        remove_stray_parts(meshes)
    remove_stray_parts(out)


def failure_summary(s, status: str, detail: str) -> dict:
    """The summary of a mission that ended before it had a record (failed while setting up)."""
    return _plain({"partial": False, "status": status, "detail": detail, "plant": None, "seed": s.seed,
                   "scenario": asdict(s), "views": [], "n_views": 0})


def step_rows(rec) -> list[dict]:
    """``steps.csv``'s rows in flight order: the take-off, one row per view captured, the landing."""
    def transit(t):
        return {"phase": t.phase, "planned_m": t.planned_m, "flown_m": t.flown_m, "sim_time_s": t.sim_time_s,
                "max_tracking_error_m": t.max_tracking_error_m}

    rows = [transit(rec.flight.takeoff)] if rec.flight.takeoff else []
    rows += [{"phase": "view", **_plain(asdict(r))} for r in rec.seen.steps]
    return rows + ([transit(rec.flight.landing)] if rec.flight.landing else [])


def write_steps(rec, out: Path) -> None:
    write_csv_atomic(out / "steps.csv", step_rows(rec), STEP_COLUMNS)


def write_summary(rec, out: Path, partial: bool = False) -> dict:
    """``summary.json`` (and returns it)."""
    result = summary(rec, partial=partial)
    write_json_atomic(out / "summary.json", result)
    return result


def write_timings(rec, out: Path, result: dict) -> dict:
    """``result``, the summary already written for ``rec``, with its timings brought up to date and written
    again: after the final outputs only the recording's time moves, and recomputing the metrics for it
    (the fixed-density F1's alignment above all) cost the demo about 2.5 s."""
    result = {**result, "timings_s": _plain(asdict(rec.outcome.timings))}
    write_json_atomic(out / "summary.json", result)
    return result


def write_partial(rec, out: Path) -> None:
    """The summary (marked partial) and steps so far."""
    write_steps(rec, out)
    write_summary(rec, out, partial=True)


def write_final(rec, out: Path) -> dict:
    """Everything; returns the summary."""
    out.mkdir(parents=True, exist_ok=True)
    with rec.outcome.timings.part("metrics"):
        _write_products(rec, out)
    write_steps(rec, out)
    return write_summary(rec, out)


def _write_products(rec, out: Path) -> None:
    cloud = reconstruction_cloud(rec)
    if len(cloud):
        write_ply(cloud, out / "reconstruction.ply")
    s = rec.setup.scenario
    if s.metrics.surface and len(cloud):
        from leafnbv.scenarios.evaluation.metrics import plant_surface_metrics

        # reconstruction leaves vs ground-truth leaves of the model: observed model points per leaf
        truth = rec.scene.truth_cloud if rec.scene.truth_cloud is not None else rec.seen.planner_cloud
        observed = np.zeros(len(truth), bool)
        if truth is rec.seen.planner_cloud:
            observed[rec.seen.planner_idx] = True
        else:  # the planner's model is not the truth: the true points the reconstruction lies on
            from scipy.spatial import cKDTree

            d, _ = cKDTree(cloud.points).query(truth.points, k=1, distance_upper_bound=s.camera.match_tolerance)
            observed = np.isfinite(d)
        rec.outcome.surface = plant_surface_metrics(truth.points, truth.leaf_index, observed)
    if s.output.meshes and len(cloud):
        from leafnbv.sim.plant.meshing import sheet_mesh
        from leafnbv.sim.plant.obj import write_obj

        # meshes for looking at (surface metrics use the paper's setting): the noisy reconstruction thinned to
        # 2 mm, about the sensor's error at the views' range, as a Delaunay sheet with no edge over 8 mm
        # (Poisson took ~0.3 s a leaf, most of a cold demo's output time)
        for k in np.unique(cloud.instance_ids):
            v, f = sheet_mesh(cloud.points[cloud.instance_ids == k], voxel=0.002)
            if len(f):
                write_obj(out / "meshes" / f"leaf_{int(k):03d}.obj", v, f)
    if s.output.figure:
        from leafnbv.scenarios.viz.mission_png import figure

        figure(rec, out / "mission.png")
