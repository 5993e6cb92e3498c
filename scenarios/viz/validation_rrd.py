"""The recording of ``leafnbv validate-visibility``: per view the plant coloured by HPR / rendering agreement.

Timeline ``view`` (the candidate index, 0..M-1).  ``world/agreement`` holds the
model points once (static) and, per view, only their class (both, HPR only,
rendered only, neither); ``world/camera`` is the view's camera (magenta
frustum, depth and leaf images), ``world/candidates`` every candidate's
frustum in grey.  The blueprint opens on the agreement colouring with the
leaf-coloured plant hidden.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from leafnbv.scenarios.viz import rerun as rl
from leafnbv.scenarios.viz.blueprints import eye_for, validation_blueprint

TIMELINE = "view"
BOTH, HPR_ONLY, RENDER_ONLY, NEITHER = 0, 1, 2, 3
AGREEMENT_CLASSES = {BOTH: ("both", (60, 200, 75)), HPR_ONLY: ("HPR only", (240, 60, 60)),
                     RENDER_ONLY: ("rendered only", (40, 150, 255)), NEITHER: ("neither", (85, 85, 85))}
SERIES = {
    "metrics/iou": ("IoU, HPR vs rendered", (240, 240, 240)),
    "metrics/iou_frustum": ("IoU, HPR culled to the frustum", (255, 150, 40)),
    "metrics/hpr_precision": ("HPR precision", (240, 60, 60)),
    "metrics/hpr_recall": ("HPR recall", (40, 150, 255)),
}


def agreement_classes(n: int, hpr: np.ndarray, rendered: np.ndarray) -> np.ndarray:
    """(n,) uint16 class per model point: BOTH, HPR_ONLY, RENDER_ONLY or NEITHER (index sets ``hpr``, ``rendered``)."""
    h = np.zeros(n, bool)
    r = np.zeros(n, bool)
    h[hpr], r[rendered] = True, True
    cls = np.full(n, NEITHER, np.uint16)
    cls[h & r], cls[h & ~r], cls[~h & r] = BOTH, HPR_ONLY, RENDER_ONLY
    return cls


def frustum_strips(cam_to_world: np.ndarray, intrinsics, depth: float = 0.03) -> list[np.ndarray]:
    """Five line strips ((2, 3) or (5, 3) metres world) outlining a camera's pyramid to ``depth`` metres."""
    k = intrinsics
    x, y = 0.5 * k.width / k.fx * depth, 0.5 * k.height / k.fy * depth
    corners_cam = np.array([[-x, -y, depth], [x, -y, depth], [x, y, depth], [-x, y, depth]])  # RDF
    c = corners_cam @ cam_to_world[:3, :3].T + cam_to_world[:3, 3]
    apex = cam_to_world[:3, 3]
    return [np.array([apex, p]) for p in c] + [np.vstack([c, c[:1]])]


class ValidationRecording:
    """The validation's .rrd: static scene, plant, candidates and legend; :meth:`log_view` per view."""

    def __init__(self, path: Path, cloud, model, cands, intrinsics, ground_z: float):
        import rerun as rr

        from leafnbv.sim.plant.cloud import OTHER, TABLE

        self.model, self.intrinsics = model, intrinsics
        eye, target = eye_for(cands.centre, cands.positions, cands.radius)
        self.rec = r = rl.open_recording("leafnbv-validate-visibility", path, blueprint=validation_blueprint(eye, target))
        rl.log_leaf_classes(r, model.n_leaves)
        rl.log_scene(r, cloud.crop_classes((OTHER, TABLE)), ground_z, cands.centre, half_extent=1.3 * cands.radius)
        rl.log_plant(r, model.points, model.leaf_index)
        r.log("world/agreement", rr.AnnotationContext([rr.AnnotationInfo(id=i, label=name, color=list(col))
                                                       for i, (name, col) in AGREEMENT_CLASSES.items()]), static=True)
        r.log("world/agreement", rr.Points3D.from_fields(positions=model.points, radii=0.0009), static=True)
        strips = [s for v in cands.views for s in frustum_strips(v.cam_to_world(), intrinsics)]
        r.log("world/candidates/frustums", rr.LineStrips3D(strips, colors=[rl.CANDIDATE_FRUSTUM], radii=0.0004),
              static=True)
        r.log("world/candidates", rr.Points3D(cands.positions, colors=[rl.CANDIDATE], radii=0.002,
                                              labels=[f"view {v.index}" for v in cands.views], show_labels=False),
              static=True)
        rl.log_series_style(r, SERIES)

    def log_view(self, renderer, v, hpr, rendered, a, ac) -> None:
        """View ``v``: its agreement classes, camera, depth and leaf images, and scalars (``a``, ``ac``: Agreement
        without and with frustum culling)."""
        import rerun as rr

        r = self.rec
        r.set_time(TIMELINE, sequence=v.index)
        r.log("world/agreement", rr.Points3D.from_fields(class_ids=agreement_classes(len(self.model), hpr, rendered)))
        rl.log_camera(r, "world/camera", v.cam_to_world(), renderer.intrinsics)
        rl.log_frame_images(r, "world/camera", renderer.render_view(v))
        for name, value in (("iou", a.iou), ("iou_frustum", ac.iou), ("hpr_precision", a.precision),
                            ("hpr_recall", a.recall)):
            rl.log_scalar(r, f"metrics/{name}", value)

    def close(self, summary: dict) -> None:
        """The legend (with the run's means) and flush the file."""
        import rerun as rr

        text = (f"## {summary['plant']}: HPR against the rendered depth camera\n\n"
                f"{summary['views']} views; mean IoU {summary['mean_iou']:.3f} "
                f"({summary['mean_iou_frustum']:.3f} with HPR culled to the frustum), precision "
                f"{summary['mean_precision']:.3f}, recall {summary['mean_recall']:.3f}; HPR radius "
                f"{summary['hpr_radius']:g}.\n\n"
                "Model points at the current view (the `view` timeline; drag it to see all of them):\n\n"
                "* green: visible to both; red: HPR only; blue: rendered only; grey: neither\n"
                "* magenta frustum: the current view's camera; grey frustums: every candidate\n\n"
                "The leaf-coloured plant (`world/plant`) and the depth image's 3D points are hidden: "
                "switch them on in the blueprint panel.")
        self.rec.log("legend", rr.TextDocument(text, media_type="text/markdown"), static=True)
        self.rec.disconnect()
