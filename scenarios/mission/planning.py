"""A mission's planner model (:mod:`leafnbv.scenarios.model_sources.model`) wired to the simulated scene.

:func:`planner_cloud` says which full cloud the mission's geometry (model,
cylinder, budget, obstacle) is built from; :func:`start_planner` builds the
planner's belief with its visibility predictor, and :func:`truth_reference`
the F1 reference G, which is always the true plant's.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from leafnbv.planner.views import quarter_cylinder
from leafnbv.planner.visibility import Frustum, HPRVisibility, RenderedVisibility
from leafnbv.scenarios.config.mission import MissionScenario
from leafnbv.scenarios.model_sources.model import MatchSettings, PlannerBelief, load_prior, prior_source
from leafnbv.sim.plant.cloud import PlantCloud


def planner_cloud(s: MissionScenario, cloud: PlantCloud) -> tuple[PlantCloud, dict]:
    """The full labelled cloud the planner knows (``cloud`` itself with ``truth``, else the prior placed in its
    frame) and what the summary reports about it (``model``, ``prior``, ``prior_age``, ``registration``)."""
    src = prior_source(s.planner, dataclasses.asdict(s.plant))
    if src is None:
        return cloud, {"model": "truth"}
    prior, info = load_prior(src, cloud)
    return prior, {"model": s.planner.model, **info}


def _hpr(s: MissionScenario, intrinsics, cache: bool):
    frustum = Frustum(*intrinsics.fov_deg(), intrinsics.near, intrinsics.far) if s.visibility.frustum else None

    def predict(model: PlantCloud, views):
        vis = HPRVisibility(model.points, s.visibility.radius, frustum, plant_key=model.digest(),
                            cache_dir=None if cache else False)
        return [vis.visible(v) for v in views]

    return predict


def _rendered(renderer, tolerance: float, cache: bool):
    def predict(model: PlantCloud, views):
        vis = RenderedVisibility(model.points, renderer, tolerance, plant_key=model.digest(),
                                 cache_dir=None if cache else False)
        return [vis.visible(v) for v in views]

    return predict


def predictor(s: MissionScenario, renderer, intrinsics, cache: bool = True):
    """The scenario's visibility model as ``predict(model, views) -> [(K_v,) int64 indices into model]``: HPR
    (culled to ``intrinsics``' frustum if the scenario says so), or rendering through ``renderer``."""
    if s.visibility.model == "hpr":
        return _hpr(s, intrinsics, cache)
    return _rendered(renderer, s.visibility.tolerance, cache)


def start_planner(s: MissionScenario, model_cloud: PlantCloud, model: PlantCloud, views, renderer,
                  intrinsics) -> PlannerBelief:
    """The planner's belief at take-off: ``model`` (the planner's model of ``model_cloud``) predicted with HPR or
    by rendering (the true scene for ``truth``; the prior's own meshes in a world of its own for ``prior``),
    matched with the camera's tolerance; its camera sets come from ``renderer`` (the true scene)."""
    source = s.planner.model
    fixed = source != "observed"
    camera = _rendered(renderer, s.visibility.tolerance, fixed)
    if s.visibility.model == "hpr":
        predict = _hpr(s, intrinsics, fixed)
    elif source == "truth":
        predict = camera
    else:  # the prior's meshes in a world of their own: the planner never renders the true plant
        from leafnbv.sim.renderer import WorldRenderer
        from leafnbv.sim.world import SimWorld

        with SimWorld() as prior_world:
            prior_world.load_plant(model_cloud)
            own = _rendered(WorldRenderer(prior_world, intrinsics, f"prior {model.digest()}"), s.visibility.tolerance,
                            True)
            sets = own(model, views)
        predict = lambda m, vs: [sets[v.index] for v in vs]  # noqa: E731 - the prior's model never changes
    match = MatchSettings(s.camera.match_tolerance, s.planner.prior_match_radius, s.plant.voxel)
    return PlannerBelief(source, model, views, predict, match, camera=camera)


def truth_reference(s: MissionScenario, truth: PlantCloud, renderer, ground_z: float) -> np.ndarray:
    """G, (K, 3) metres world: the points of ``truth`` (the true plant's model cloud) on leaves that the
    noise-free camera sees from some candidate of the truth's own cylinder (rows kept above ``ground_z`` +
    the views' minimum altitude, as every cylinder), whatever the planner's model."""
    cands = quarter_cylinder(*truth.bounds(), s.views, ground_z=ground_z)
    vis = RenderedVisibility(truth.points, renderer, s.visibility.tolerance, plant_key=truth.digest())
    seen = np.zeros(len(truth), bool)
    for v in cands.views:
        seen[vis.visible(v)] = True
    return truth.points[seen & (truth.leaf_index >= 0)]


def observation_ids(cloud: PlantCloud, leaf: np.ndarray) -> np.ndarray:
    """(K,) int64 leaf instance ids of a frame's pixels from their dense leaf labels in the true ``cloud``
    (-1 stays -1: not a leaf)."""
    leaf = np.asarray(leaf, np.int64)
    ids = np.full(len(leaf), -1, np.int64)
    ok = leaf >= 0
    ids[ok] = cloud.leaf_keys[leaf[ok], 1]
    return ids
