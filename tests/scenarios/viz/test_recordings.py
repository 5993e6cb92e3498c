"""The mission's recording and figure, read back: blueprint, entities, timelines, curves, the flown path.

The reduced demo mission (3 rows of views, a small camera, budget B1) shared by the tests that read its
outputs (``reduced_demo_run`` in tests/scenarios/conftest.py: ``leafnbv run``'s path, whose recording is written
by ``log_mission``) is read back with the SDK (``rerun.chunk.RrdReader``).
"""

import json

import numpy as np
import pytest

from leafnbv.scenarios.viz.mission_png import build
from leafnbv.scenarios.viz.mission_rrd import PIECE_S, flight_steps
from leafnbv.scenarios.viz.readback import read_recording

ACCUMULATE = [{"timeline": t, "range": {"start": None, "end": 0}} for t in ("step", "sim_time")]


@pytest.fixture(scope="module")
def mission(reduced_demo_run):
    """``(record, summary.json, recording)`` of the shared reduced demo."""
    summary = json.loads((reduced_demo_run.out / "summary.json").read_text())
    return reduced_demo_run.record, summary, read_recording(reduced_demo_run.out / "mission.rrd")


@pytest.mark.slow
def test_the_blueprint_opens_on_scene_camera_images_and_one_plot(mission):
    _, _, c = mission
    (scene,) = c.views_of("3D")
    assert scene.origin == "/world" and "EyeControls3D" in scene.properties
    assert sorted(v.contents[0] for v in c.views_of("2D") if v.origin == "/world/camera") == \
        ["$origin/depth", "$origin/leaves"]
    curves = [v for v in c.views_of("TimeSeries") if "$origin/coverage" in v.contents]
    assert len(curves) == 1 and set(curves[0].contents) == {"$origin/coverage", "$origin/f1", "$origin/budget_used",
                                                            "$origin/hpr_render_iou"}
    # depth and leaf images stay in 2D: hidden in the 3D view, so the depth is not back-projected there
    for e in ("/world/camera/depth", "/world/camera/leaves", "/world/leaf_meshes"):
        assert scene.overrides[e]["EntityBehavior:visible"] is False
    # what is logged once per capture or segment is shown accumulated up to the cursor, on both timelines
    for e in ("/world/observed", "/world/flown_path", "/world/visited"):
        assert scene.overrides[e]["VisibleTimeRanges:ranges"] == ACCUMULATE
    assert "EntityBehavior:visible" not in scene.overrides["/world/observed"]
    assert c.panels["time_panel"]["TimePanelBlueprint:timeline"] == "step"


def test_every_entity_is_on_both_timelines_and_the_scene_is_drawn(mission):
    rec, _, c = mission
    n = len(rec.seen.steps)
    for e in ("/world/plant", "/world/scene/ground", "/world/scene/table", "/world/scene/pot", "/world/candidates",
              "/world/leaf_meshes", "/world/vehicle/body", "/legend"):
        assert c.entities[e].static, e
    temporal = {e for e, i in c.entities.items() if i.timelines}
    assert {"/world/vehicle", "/world/camera", "/world/camera/depth", "/world/camera/leaves", "/world/observed",
            "/world/flown_path", "/world/reference_path", "/metrics/coverage", "/metrics/f1", "/metrics/budget_used",
            "/metrics/hpr_render_iou", "/metrics/tracking_error_m"} <= temporal
    for e in temporal:
        assert {"step", "sim_time"} <= c.entities[e].timelines, e
    # the vehicle has poses on the step timeline at every step, the return and landing (step n) included
    assert set(c.times("/world/vehicle", "step")) == set(range(n + 1))
    for e in ("/world/camera/depth", "/world/camera/leaves", "/world/observed"):
        assert c.entities[e].rows == n, e
    (depth,) = c.column("/world/camera/depth", "DepthImage:format")[0]
    assert depth["width"] == 160 and depth["height"] == 90


def test_the_curves_end_where_summary_json_does(mission):
    rec, summary, c = mission
    budget = [v[0] for v in c.column("/metrics/budget_used", "Scalars:scalars")]
    assert budget[:-1] == pytest.approx([s.budget_used for s in rec.seen.steps])
    assert budget[-1] == pytest.approx(summary["budget_used_pct"] / 100.0, abs=1e-12)
    assert budget[-1] > budget[-2]  # the return is charged
    f1 = [v[0] for v in c.column("/metrics/f1", "Scalars:scalars")]
    assert f1[-1] == pytest.approx(summary["f1"], abs=1e-12)
    assert c.times("/metrics/budget_used", "step") == list(range(len(rec.seen.steps) + 1))


def test_the_flown_path_is_logged_once_with_the_return_and_landing(mission):
    rec, _, c = mission
    strips = [np.asarray(s[0], float) for s in c.column("/world/flown_path", "LineStrips3D:strips")]
    logged = np.vstack(strips)
    # every flight (settling, tour, return, landing) is in it, from its first body position to its last
    flown = np.vstack([log.position for log in rec.flight.flight_logs])
    assert np.allclose(strips[0][0], flown[0], atol=1e-6) and np.allclose(strips[-1][-1], flown[-1], atol=1e-6)
    assert flown[-1, 2] - rec.scene.ground_z < 0.06  # landed
    # each segment once: consecutive pieces share one joint point and nothing else is repeated
    samples = sum(len(range(0, len(log.t), 12)) + 1 for log in rec.flight.flight_logs)
    assert len(logged) <= samples + len(strips)
    assert len(np.unique(np.round(logged, 7), axis=0)) >= len(logged) - len(strips) - 1
    # pieces of about PIECE_S of flight each, so the rows grow with the flight, not the captures
    duration = sum(log.duration for log in rec.flight.flight_logs)
    assert len(strips) <= duration / PIECE_S + 2 * len(rec.flight.flight_logs)


def test_flights_belong_to_the_capture_they_lead_to(mission):
    rec, _, _ = mission
    by = flight_steps(rec)
    assert by == sorted(by) and by[0] == 0 and by[-1] == len(rec.seen.steps)
    for log, k in zip(rec.flight.flight_logs, by):
        if k < len(rec.seen.steps):
            assert log.t[-1] <= rec.seen.steps[k].sim_time_s + 1e-9


def test_the_figure_has_metric_axes_an_outside_legend_and_every_candidate(mission):
    rec, _, _ = mission
    fig = build(rec)
    axes = {a.get_label(): a for a in fig.axes}
    plan, elev, legend = axes["plan"], axes["elevation"], axes["legend"]
    assert plan.get_ylabel() == "y (m)" and elev.get_ylabel() == "z (m)" and elev.get_xlabel() == "x (m)"
    assert plan.get_aspect() == elev.get_aspect() == 1.0 and plan.get_xlim() == elev.get_xlim()
    fig.canvas.draw()
    box = legend.get_legend().get_window_extent()
    assert not any(box.overlaps(a.get_window_extent()) for a in (plan, elev))
    # the elevation shows every candidate at its own place; the plan labels each stack with its views
    pts = np.vstack([np.c_[ln.get_xdata(), ln.get_ydata()] for ln in elev.get_lines() if ln.get_marker() == "s"])
    cams = rec.setup.cands.positions[:, [0, 2]]
    assert all(np.min(np.linalg.norm(pts - p, axis=1)) < 1e-9 for p in cams)
    labels = " ".join(t.get_text() for t in plan.texts)
    assert all(f"{i}" in labels for i in (0, len(rec.setup.cands) - 1))
    # the reference and the flown path, the return and landing included
    lines = [ln for ln in elev.get_lines() if len(ln.get_xdata()) > 100]
    assert len(lines) == 2
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_the_recording_frames_the_body_path_and_pad_beyond_the_cylinder():
    """The body flies behind its camera and lands on a pad outside the cylinder: the 3D view must reach them."""
    from types import SimpleNamespace

    import numpy as np

    from leafnbv.scenarios.viz.mission_rrd import reach

    cands = SimpleNamespace(centre=np.array([0.1, 0.0, 0.2]), radius=0.3)
    pad_leg = SimpleNamespace(t=np.arange(2), position=np.array([[0.8, 0.0, 0.05], [0.5, 0.0, 0.1]]))
    empty = SimpleNamespace(t=np.zeros(0), position=np.zeros((0, 3)))
    def record(*logs):
        return SimpleNamespace(setup=SimpleNamespace(cands=cands), flight=SimpleNamespace(flight_logs=list(logs)))

    assert abs(reach(record(pad_leg, empty)) - 0.7) < 1e-12
    assert reach(record(empty)) == 0.3
