"""The paper's offline experiments: plants x budgets x methods, HPR visibility, Euclidean tours.

Work is split per plant (visibility is computed once per plant and view and
shared by all its runs); plants are spread over processes.  Every run's
result is a JSON file written atomically as soon as it finishes, named by
(plant, budget, method); a sweep started again skips the runs already on
disk, so an interrupted sweep resumes without redoing or losing anything.
Same scenario, same numbers: nothing here draws random numbers except the
seeded generator.
"""

from __future__ import annotations

import json
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from leafnbv.planner.gains import CentroidGain, CountGain
from leafnbv.planner.oracle import solve_oracle
from leafnbv.planner.policies import Greedy, PlanningProblem, RecedingHorizon, plan
from leafnbv.planner.views import budgets, quarter_cylinder
from leafnbv.planner.visibility import Frustum, HPRVisibility
from leafnbv.scenarios.config.offline import BUDGET_NAMES, OfflineScenario
from leafnbv.scenarios.evaluation.metrics import f1_sensitivity
from leafnbv.atomicio import write_json_atomic
from leafnbv.sim.plant.cloud import PLANT_CLASSES, PlantCloud

F1_SENSITIVITY = (0.001, 0.002, 0.005)


def plant_specs(s: OfflineScenario) -> list[dict]:
    """The plants of a scenario as plain dicts (picklable work items)."""
    if s.plants.plants_dir:
        files = sorted(p for p in Path(s.plants.plants_dir).iterdir() if p.suffix.lower() in (".xyz", ".ply"))
        if not files:
            raise FileNotFoundError(f"{s.plants.plants_dir}: no .xyz or .ply plant files")
        return [{"file": str(f), "name": f.stem} for f in files]
    from leafnbv.sim.plant.stages import stage_name

    return [{"cultivar": c, "stage": k, "seed": s.plants.seed, "name": stage_name(c, k)}
            for c in s.plants.cultivars for k in s.plants.stages]


def load_cloud(spec: dict) -> PlantCloud:
    """The full labelled cloud of a plant spec (file or generator)."""
    if "file" in spec:
        from leafnbv.sim.plant.io import read_plant

        return read_plant(spec["file"])
    from leafnbv.sim.plant.generator import generate_plant

    return generate_plant(spec["cultivar"], spec["stage"], spec["seed"]).cloud


def model_of(cloud: PlantCloud, voxel: float) -> PlantCloud:
    """The plant model the planner sees: plant classes only, voxel-downsampled."""
    cloud = cloud.crop_classes(PLANT_CLASSES)
    return cloud.voxel_downsample(voxel) if voxel else cloud


def visible_sets(cloud: PlantCloud, model: PlantCloud, cands, s: OfflineScenario) -> tuple:
    """Per candidate view, the model points the scenario's visibility model sees."""
    if s.visibility.model == "hpr":
        vis = HPRVisibility(model.points, s.visibility.radius, Frustum() if s.visibility.frustum else None,
                            plant_key=model.digest())
        return tuple(vis.visible(v) for v in cands.views)
    from leafnbv.planner.visibility import RenderedVisibility
    from leafnbv.sim.renderer import WorldRenderer
    from leafnbv.sim.camera import Intrinsics
    from leafnbv.sim.plant.cloud import TABLE
    from leafnbv.sim.world import SimWorld

    with SimWorld() as world:
        world.load_plant(cloud.crop_classes(PLANT_CLASSES + (TABLE,)))
        vis = RenderedVisibility(model.points, WorldRenderer(world, Intrinsics.d405(), model.digest()),
                                 s.visibility.tolerance, plant_key=model.digest())
        return tuple(vis.visible(v) for v in cands.views)


def run_path(out_dir: Path, plant: str, budget: str, method: str) -> Path:
    return Path(out_dir) / "runs" / f"{plant}__{budget}__{method}.json"


def _policy(method: str, s: OfflineScenario):
    if method == "attention":
        return Greedy(CountGain(), name="attention")
    if method == "cig":
        return Greedy(CentroidGain(), name="cig")
    if method == "rh-cig":
        return RecedingHorizon(CentroidGain(), window=s.planner.window, scoring=s.planner.scoring, name="rh-cig")
    raise ValueError(method)


@dataclass(frozen=True)
class PreparedPlant:
    """What every run of one plant shares: the model, the candidates, per-view visibility and the reference."""
    model: PlantCloud
    cands: object
    """:class:`planner.views.CandidateSet` of the model."""
    visible: tuple
    """Per candidate view, (K,) int indices into ``model`` it sees."""
    reference: np.ndarray
    """(G, 3) float64, metres, world: leaf points visible from some candidate (the F1 reference)."""
    seconds_visibility: float


def prepare_plant(spec: dict, s: OfflineScenario) -> PreparedPlant:
    t0 = time.perf_counter()
    cloud = load_cloud(spec)
    model = model_of(cloud, s.plants.voxel)
    cands = quarter_cylinder(*model.bounds(), s.views)
    visible = visible_sets(cloud, model, cands, s)
    seen_any = np.zeros(len(model), bool)
    for v in visible:
        seen_any[v] = True
    reference = model.points[seen_any & (model.leaf_index >= 0)]
    return PreparedPlant(model, cands, visible, reference, time.perf_counter() - t0)


def run_method(spec: dict, s: OfflineScenario, pp: PreparedPlant, bname: str, method: str) -> dict:
    """One (plant, budget, method) run on a prepared plant: the result row (plain values)."""
    model, leaf = pp.model, pp.model.leaf_index >= 0
    bval = budgets(pp.cands.radius)[bname]
    problem = PlanningProblem(model.points, model.leaf_index, pp.cands, pp.visible, bval)
    t1 = time.perf_counter()
    oracle = None
    if method == "oracle":
        # the heuristics' tours guard against a time limit that ends on a poor incumbent
        heur = tuple(plan(problem, _policy(m, s)).sequence for m in ("attention", "cig", "rh-cig"))
        result, info = solve_oracle(problem, time_limit=s.planner.oracle_time_limit, incumbents=heur)
        oracle = asdict(info)
    else:
        result = plan(problem, _policy(method, s))
    t_plan = time.perf_counter() - t1
    observed = result.state.observed & leaf
    recon = model.points[observed]
    tol = s.metrics.f1_tolerance
    scores = f1_sensitivity(recon, pp.reference, sorted(set(F1_SENSITIVITY) | {tol}))
    f1 = {f"{d * 1e3:g}mm": asdict(scores[d]) for d in F1_SENSITIVITY}
    main = scores[tol]
    row = {
        "plant": spec["name"], "cultivar": spec.get("cultivar"), "stage": spec.get("stage"),
        "budget": bname, "budget_m": bval, "method": method,
        "sequence": list(result.sequence), "views": len(result.sequence),
        "tour_length_m": result.tour_length, "budget_used": result.budget_used,
        "covered_leaf_points": int(observed.sum()), "reference_points": int(len(pp.reference)),
        "model_points": int(len(model)), "f1": main.f1, "precision": main.precision, "recall": main.recall,
        "f1_tolerance_m": s.metrics.f1_tolerance, "f1_sensitivity": f1, "oracle": oracle,
        "seconds_plan": t_plan, "seconds_visibility_plant": pp.seconds_visibility,
    }
    if s.metrics.surface:
        from leafnbv.scenarios.evaluation.metrics import plant_surface_metrics

        row["surface"] = plant_surface_metrics(model.points, model.leaf_index, result.state.observed).to_dict()
    return row


def run_plant(spec: dict, s: OfflineScenario, out_dir: str) -> list[dict]:
    """All pending (budget, method) runs of one plant; each result written as it finishes."""
    out = Path(out_dir)
    pending = [(b, m) for b in BUDGET_NAMES if b in s.planner.budgets for m in s.planner.methods
               if not run_path(out, spec["name"], b, m).exists()]
    if not pending:
        return []
    pp = prepare_plant(spec, s)
    results = []
    for bname, method in pending:
        row = run_method(spec, s, pp, bname, method)
        write_json_atomic(run_path(out, spec["name"], bname, method), row)
        results.append(row)
    return results


def run_offline(s: OfflineScenario, out_dir, progress: bool = True) -> list[dict]:
    """Run (or resume) a whole sweep; returns every run's row, read back from disk."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    specs = plant_specs(s)
    total = len(specs) * len(s.planner.budgets) * len(s.planner.methods)
    done = sum(run_path(out, p["name"], b, m).exists() for p in specs for b in s.planner.budgets for m in s.planner.methods)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total, initial=done, desc="offline runs", unit="run")
    if s.run.workers > 1 and len(specs) > 1:
        with ProcessPoolExecutor(max_workers=s.run.workers) as pool:
            futures = [pool.submit(run_plant, p, s, str(out)) for p in specs]
            for fut in as_completed(futures):
                rows = fut.result()
                if bar:
                    bar.update(len(rows))
    else:
        for p in specs:
            rows = run_plant(p, s, str(out))
            if bar:
                bar.update(len(rows))
    if bar:
        bar.close()
    return collect(out)


def collect(out_dir) -> list[dict]:
    """Every run result in ``out_dir/runs``, sorted by (plant, budget, method)."""
    rows = [json.loads(p.read_text()) for p in sorted((Path(out_dir) / "runs").glob("*.json"))]
    return sorted(rows, key=lambda r: (r["plant"], r["budget"], r["method"]))
