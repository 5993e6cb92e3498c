"""The recording of ``leafnbv validate-visibility``: per view the plant coloured by HPR / rendering agreement."""

from __future__ import annotations

import numpy as np

from leafnbv.scenarios.viz import rerun as rl


def log_view(rec, renderer, v, model, hpr, rendered, a, ac) -> None:
    """One view of the validation recording: agreement-coloured cloud, frustum, depth, scalars."""
    import rerun as rr

    rec.set_time("step", sequence=v.index)
    cls = np.full(len(model), 3, np.uint16)  # 3: neither
    h = np.zeros(len(model), bool)
    r = np.zeros(len(model), bool)
    h[hpr], r[rendered] = True, True
    cls[h & r], cls[h & ~r], cls[~h & r] = 0, 1, 2
    if v.index == 0:
        rec.log("world/agreement", rr.AnnotationContext([
            rr.AnnotationInfo(id=0, label="both", color=[60, 180, 75]),
            rr.AnnotationInfo(id=1, label="HPR only", color=[230, 25, 75]),
            rr.AnnotationInfo(id=2, label="rendered only", color=[0, 130, 200]),
            rr.AnnotationInfo(id=3, label="neither", color=[200, 200, 200])]), static=True)
    rec.log("world/agreement", rr.Points3D(model.points, class_ids=cls, radii=0.0008))
    k = renderer.intrinsics
    ent = f"world/candidates/view_{v.index:02d}"
    rl.log_camera(rec, ent, v.cam_to_world(), k.fx, k.fy, k.width, k.height)
    rl.log_depth(rec, ent + "/depth", renderer.render_view(v).depth)
    rl.log_scalar(rec, "metrics/iou", a.iou)
    rl.log_scalar(rec, "metrics/iou_frustum", ac.iou)
    rl.log_scalar(rec, "metrics/hpr_precision", a.precision)
    rl.log_scalar(rec, "metrics/hpr_recall", a.recall)
