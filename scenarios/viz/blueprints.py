"""The layouts sent with each recording (``rerun.blueprint``): what a viewer opens on.

Every layout: a large 3D view of ``world`` beside the current camera's depth
and leaf images (2D; in the 3D view they are hidden, so the depth image is
not back-projected unless its visibility is switched on), and the curves in
one plot panel.  Entities logged once per capture or flight segment
(``world/observed``, ``world/flown_path``, ...) are shown accumulated: every
row up to the time cursor, on the ``step`` and the ``sim_time`` timelines.
The time panel opens on ``step``, following to the latest data.
"""

from __future__ import annotations

import numpy as np

TIMELINES = ("step", "sim_time")


def accumulated():
    """A visible time range from the start of each timeline to the cursor (a path drawn so far)."""
    import rerun.blueprint as rrb

    return rrb.VisibleTimeRanges([rrb.VisibleTimeRange(t, start=rrb.TimeRangeBoundary.infinite(),
                                                       end=rrb.TimeRangeBoundary.cursor_relative())
                                  for t in TIMELINES])


def hidden():
    import rerun.blueprint as rrb

    return rrb.EntityBehavior(visible=False)


def eye_for(centre: np.ndarray, cams: np.ndarray, radius: float) -> tuple[list, list]:
    """(eye position, look target), metres world: outside the candidates, above them, facing the plant.

    ``centre`` (3,) the plant's box centre; ``cams`` (M, 3) candidate camera positions; ``radius`` of
    their cylinder.
    """
    centre = np.asarray(centre, float)
    d = np.mean(cams[:, :2], axis=0) - centre[:2]
    d = d / np.linalg.norm(d) if np.linalg.norm(d) > 1e-9 else np.array([1.0, 0.0])
    # a little to the side of the candidates' mean direction, so their columns do not line up
    side = np.array([-d[1], d[0]])
    eye_xy = centre[:2] + radius * (1.7 * d + 0.4 * side)
    eye = [float(eye_xy[0]), float(eye_xy[1]), float(centre[2] + 1.1 * radius)]
    target = [float(centre[0]), float(centre[1]), float(centre[2] - 0.25 * radius)]
    return eye, target


def _camera_images(origin: str = "/world/camera"):
    import rerun.blueprint as rrb

    return rrb.Vertical(rrb.Spatial2DView(name="depth (camera)", origin=origin, contents=["$origin/depth"]),
                        rrb.Spatial2DView(name="leaves seen (camera)", origin=origin, contents=["$origin/leaves"]))


def _panels(timeline: str = "step"):
    import rerun.blueprint as rrb

    import inspect

    time = {"state": "collapsed", "timeline": timeline}
    # rerun-sdk 0.46 dropped TimePanel's play_state (0.41-0.45 take it: follow the newest step as it is logged)
    if "play_state" in inspect.signature(rrb.TimePanel.__init__).parameters:
        time["play_state"] = "following"
    return [rrb.BlueprintPanel(state="expanded"), rrb.SelectionPanel(state="collapsed"), rrb.TimePanel(**time)]


def _scene_view(name: str, eye, target, overrides: dict):
    import rerun.blueprint as rrb

    return rrb.Spatial3DView(name=name, origin="/world", contents=["$origin/**"], overrides=overrides,
                             eye_controls=rrb.EyeControls3D(kind="Orbital", position=eye, look_target=target,
                                                            eye_up=[0.0, 0.0, 1.0]),
                             line_grid=rrb.LineGrid3D(visible=False))


def mission_blueprint(eye, target):
    """The mission: scene + flight on the left, camera images right, curves below (coverage, F1, budget, IoU)."""
    import rerun.blueprint as rrb

    scene = _scene_view("mission", eye, target, {
        "/world/observed": accumulated(), "/world/flown_path": accumulated(), "/world/visited": accumulated(),
        "/world/camera/depth": hidden(), "/world/camera/leaves": hidden(), "/world/leaf_meshes": hidden(),
        # the reference lies within millimetres of the flown path: drawn together they z-fight
        "/world/reference_path": [accumulated(), hidden()]})
    curves = rrb.TimeSeriesView(name="coverage, F1, budget used, HPR/render IoU", origin="/metrics",
                                contents=["$origin/coverage", "$origin/f1", "$origin/budget_used",
                                          "$origin/hpr_render_iou"],
                                axis_y=rrb.ScalarAxis(range=(0.0, 1.05)), plot_legend=rrb.PlotLegend("RightBottom"))
    tracking = rrb.TimeSeriesView(name="tracking error (m)", origin="/metrics", contents=["$origin/tracking_error_m"],
                                  plot_legend=rrb.PlotLegend(visible=False))
    legend = rrb.TextDocumentView(name="legend", origin="/legend")
    layout = rrb.Vertical(rrb.Horizontal(scene, _camera_images(), column_shares=[2.3, 1.0]),
                          rrb.Horizontal(curves, rrb.Tabs(legend, tracking), column_shares=[2.3, 1.0]),
                          row_shares=[2.2, 1.2])
    return rrb.Blueprint(layout, *_panels())


def validation_blueprint(eye, target):
    """The HPR-vs-rendering validation: the plant coloured by agreement at the current view, its camera highlighted."""
    import rerun.blueprint as rrb

    scene = _scene_view("HPR vs rendered visibility at the current view", eye, target, {
        "/world/plant": hidden(), "/world/camera/depth": hidden(), "/world/camera/leaves": hidden()})
    curves = rrb.TimeSeriesView(name="HPR vs rendered, per view", origin="/metrics",
                                axis_y=rrb.ScalarAxis(range=(0.0, 1.05)), plot_legend=rrb.PlotLegend("RightBottom"))
    legend = rrb.TextDocumentView(name="legend", origin="/legend")
    layout = rrb.Vertical(rrb.Horizontal(scene, _camera_images(), column_shares=[2.3, 1.0]),
                          rrb.Horizontal(curves, legend, column_shares=[2.3, 1.0]), row_shares=[2.2, 1.2])
    return rrb.Blueprint(layout, *_panels("view"))


def flight_blueprint(eye, target):
    """``fly-route``: the scene with reference and flown paths; the tracking error below."""
    import rerun.blueprint as rrb

    scene = _scene_view("flight", eye, target, {})
    tracking = rrb.TimeSeriesView(name="tracking error (m)", origin="/metrics", plot_legend=rrb.PlotLegend(visible=False))
    return rrb.Blueprint(rrb.Vertical(scene, tracking, row_shares=[3.0, 1.0]), *_panels("sim_time"))
