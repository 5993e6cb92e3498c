"""HPR against rendering: does the paper's visibility model see what a depth camera sees?

For every candidate view of a plant, the leaf points HPR calls visible are
compared with those the rendered depth camera sees (the reference):
IoU, and HPR's precision and recall, overall and per leaf.  Also compared:
HPR with and without culling to the camera frustum, HPR over a sweep of
radii (which agrees best), and the planner's choices when it predicts with
rendered instead of HPR visibility.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from leafnbv.planner.gains import CentroidGain
from leafnbv.planner.policies import PlanningProblem, RecedingHorizon, plan
from leafnbv.planner.views import CylinderParams, budgets, quarter_cylinder
from leafnbv.planner.visibility import Frustum, HPRVisibility, RenderedVisibility
from leafnbv.scenarios.evaluation.metrics import f1_score
from leafnbv.sim.renderer import WorldRenderer
from leafnbv.atomicio import write_csv_atomic, write_json_atomic
from leafnbv.sim.camera import Intrinsics
from leafnbv.sim.plant.cloud import PlantCloud, planner_model_of
from leafnbv.sim.world import SimWorld

DEFAULT_RADII = (1.0, 5.0, 20.0, 50.0, 100.0, 300.0, 1000.0, 10000.0)


@dataclass(frozen=True)
class Agreement:
    """HPR's visible set against the rendered (reference) set."""

    iou: float
    precision: float
    """|HPR and rendered| / |HPR|: how much of what HPR calls visible the camera sees."""
    recall: float
    """|HPR and rendered| / |rendered|: how much of what the camera sees HPR finds."""
    n_hpr: int
    n_render: int
    n_both: int


def agreement(hpr: np.ndarray, rendered: np.ndarray, mask: np.ndarray) -> Agreement:
    """Compare two index sets restricted to ``mask`` ((N,) bool over the cloud). Empty sets give 1.0 (agree)."""
    a = np.zeros(len(mask), bool)
    b = np.zeros(len(mask), bool)
    a[hpr] = True
    b[rendered] = True
    a &= mask
    b &= mask
    both, na, nb = int(np.sum(a & b)), int(a.sum()), int(b.sum())
    union = na + nb - both
    return Agreement(both / union if union else 1.0, both / na if na else 1.0, both / nb if nb else 1.0, na, nb, both)


def validate_plant(cloud: PlantCloud, out_dir, intrinsics: Intrinsics = Intrinsics.d405(), hpr_radius: float = 50.0,
                   radii=DEFAULT_RADII, tolerance: float = 0.004, voxel: float = 0.0015, rrd: Path | None = None,
                   planner_effect: bool = True, progress: bool = True, views: CylinderParams = CylinderParams()) -> dict:
    """Run the whole validation on one plant; write CSVs and ``validation.json`` into ``out_dir``."""
    t0 = time.perf_counter()
    out = Path(out_dir)
    model = planner_model_of(cloud, voxel)
    leaf_mask = model.leaf_index >= 0
    cands = quarter_cylinder(*model.bounds(), views, ground_z=cloud.ground_z())
    frustum = Frustum(*intrinsics.fov_deg(), intrinsics.near, intrinsics.far)
    key = model.digest()
    rec = None
    with SimWorld() as world:
        world.load_plant(cloud, progress=progress)
        if rrd is not None:
            from leafnbv.scenarios.viz.validation_rrd import ValidationRecording

            rec = ValidationRecording(rrd, cloud, model, cands, intrinsics, world.plant.ground_z)
        renderer = WorldRenderer(world, intrinsics, key)
        # no cache for the two timed models: the ms per view reported are real computations
        rend_model = RenderedVisibility(model.points, renderer, tolerance, cache_dir=False, plant_key=key)
        hpr_model = HPRVisibility(model.points, hpr_radius, cache_dir=False, plant_key=key)
        hpr_cull = HPRVisibility(model.points, hpr_radius, frustum, plant_key=key)
        views = cands.views
        it = views
        if progress:
            from tqdm import tqdm

            it = tqdm(views, desc="views", unit="view")
        view_rows, leaf_rows, rendered, hpr_sets = [], [], [], []
        t_render = t_hpr = 0.0
        for v in it:
            t = time.perf_counter()
            r = rend_model.visible(v)
            t_render += time.perf_counter() - t
            t = time.perf_counter()
            h = hpr_model.visible(v)
            t_hpr += time.perf_counter() - t
            hc = hpr_cull.visible(v)
            rendered.append(r)
            hpr_sets.append(h)
            a, ac = agreement(h, r, leaf_mask), agreement(hc, r, leaf_mask)
            view_rows.append({"view": v.index, "column": v.column, "row": v.row, **asdict(a),
                              "iou_frustum": ac.iou, "precision_frustum": ac.precision, "recall_frustum": ac.recall})
            for k in range(model.n_leaves):
                m = model.leaf_index == k
                la = agreement(h, r, m)
                leaf_rows.append({"view": v.index, "leaf": k, **asdict(la)})
            if rec is not None:
                rec.log_view(renderer, v, h, r, a, ac)
        sweep = []
        for rad in radii:
            hm = HPRVisibility(model.points, rad, frustum, plant_key=key)
            ious = [agreement(hm.visible(v), rendered[i], leaf_mask).iou for i, v in enumerate(views)]
            sweep.append({"radius": rad, "mean_iou": float(np.mean(ious))})
    effect = _planner_effect(model, cands, hpr_sets, rendered) if planner_effect else []
    best = max(sweep, key=lambda s: s["mean_iou"]) if sweep else None
    summary = {
        "plant": cloud.name, "views": len(views), "model_points": len(model), "leaf_points": int(leaf_mask.sum()),
        "hpr_radius": hpr_radius, "tolerance_m": tolerance, "intrinsics": asdict(intrinsics),
        "mean_iou": float(np.mean([r["iou"] for r in view_rows])),
        "mean_precision": float(np.mean([r["precision"] for r in view_rows])),
        "mean_recall": float(np.mean([r["recall"] for r in view_rows])),
        "mean_iou_frustum": float(np.mean([r["iou_frustum"] for r in view_rows])),
        "best_radius": best["radius"] if best else None, "best_radius_iou": best["mean_iou"] if best else None,
        "radius_sweep": sweep, "planner_effect": effect,
        "ms_per_view_render": 1e3 * t_render / len(views), "ms_per_view_hpr": 1e3 * t_hpr / len(views),
        "seconds": time.perf_counter() - t0,
    }
    write_csv_atomic(out / "views.csv", view_rows)
    write_csv_atomic(out / "leaves.csv", leaf_rows)
    write_json_atomic(out / "validation.json", summary)
    if rec is not None:
        rec.close(summary)
    return summary


def _planner_effect(model, cands, hpr_sets, rendered) -> list[dict]:
    """RH-CIG planned with HPR vs rendered visibility, scored against what the camera sees."""
    leaf = model.leaf_index >= 0
    seen = np.zeros(len(model), bool)
    for r in rendered:
        seen[r] = True
    reference = model.points[seen & leaf]
    rows = []
    for bname, bval in budgets(cands.radius).items():
        res = {}
        for name, vis in (("hpr", tuple(hpr_sets)), ("render", tuple(rendered))):
            res[name] = plan(PlanningProblem(model.points, model.leaf_index, cands, vis, bval), RecedingHorizon(CentroidGain()))
        # what the camera would actually have seen along each planned tour
        f1 = {}
        for name, r in res.items():
            obs = np.zeros(len(model), bool)
            for v in r.sequence:
                obs[rendered[v]] = True
            f1[name] = f1_score(model.points[obs & leaf], reference).f1
        rows.append({"budget": bname, "same_sequence": res["hpr"].sequence == res["render"].sequence,
                     "sequence_hpr": list(res["hpr"].sequence), "sequence_render": list(res["render"].sequence),
                     "f1_hpr_planned": f1["hpr"], "f1_render_planned": f1["render"]})
    return rows
