"""Plants as real scans come: at ground level, on a bare table, in a pot; in files our writer did not make.

The files here are written the way other tools write LAST-Straw scans (CRLF
line ends, no header or another header, three decimals, rows in any order,
annotators' instance ids), not with ``write_xyz``.  Missions and fly-routes
complete without a collision; no view the vehicle flies to lies in the
ground, the table or the pot; the pot hides what is behind it.
"""

import json

import numpy as np
import pytest

from leafnbv import SCENARIOS_DIR
from leafnbv.scenarios.cli.main import main
from leafnbv.scenarios.config import load_scenario
from leafnbv.scenarios.mission.geometry import mission_geometry
from leafnbv.sim.plant.cloud import OTHER, PLANT_CLASSES, PlantCloud
from leafnbv.sim.plant.generator import GenParams, generate_plant
from leafnbv.sim.plant.io import read_plant
from leafnbv.sim.plant.scan import add_background, scramble_instances

DEMO = SCENARIOS_DIR / "demo.toml"
REDUCED = ["--set", "views.n_rows=4", "--set", "camera.width=212", "--set", "camera.height=120", "--set",
           'planner.budget="B1"', "--set", "output.meshes=false", "--set", "output.rrd=false", "--set",
           "output.figure=false"]


def foreign_xyz(cloud: PlantCloud, path, header: str | None, newline: str, rng) -> None:
    """Write ``cloud`` as another tool would: millimetres with 3 decimals, rows shuffled, its own header."""
    order = rng.permutation(len(cloud))
    mm = cloud.points[order] * 1000.0
    lines = [] if header is None else [header]
    for p, c, k, i in zip(mm, cloud.rgb[order], cloud.class_ids[order], cloud.instance_ids[order]):
        lines.append(f"{p[0]:.3f} {p[1]:.3f} {p[2]:.3f} {c[0]} {c[1]} {c[2]} {k} {i}")
    path.write_bytes((newline.join(lines) + newline).encode("ascii"))


@pytest.fixture(scope="module")
def scans(tmp_path_factory):
    """Three scans: a field plant on the soil, a plant whose stems start at a bare table, a potted plant whose
    pot was not labelled but left in as clutter (class 7) beside a background wall."""
    d = tmp_path_factory.mktemp("scans")
    rng = np.random.default_rng(11)
    field = scramble_instances(generate_plant("A", 8, 2, GenParams(setting="field")).cloud.voxel_downsample(0.003), rng)
    table = generate_plant("B", 9, 1, GenParams(setting="table")).cloud.voxel_downsample(0.003)
    pot = add_background(generate_plant("A", 6, 3).cloud.voxel_downsample(0.003), 3000, rng)
    out = {"field": d / "field_A2.xyz", "table": d / "table_B1.txt", "pot": d / "pot_A2.xyz"}
    foreign_xyz(field, out["field"], "//X Y Z R G B class instance", "\r\n", rng)
    foreign_xyz(table, out["table"], None, "\n", rng)
    foreign_xyz(pot, out["pot"], "// x y z r g b label id", "\r\n", rng)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("setting", ["field", "table", "pot"])
def test_a_mission_flies_every_setting_without_touching_ground_table_or_pot(scans, setting, tmp_path, capsys):
    f = scans[setting]
    cloud = read_plant(f)
    if setting == "field":
        assert not np.array_equal(np.sort(np.unique(cloud.leaf_keys[:, 1])), np.arange(cloud.n_leaves))
    out = tmp_path / "m"
    assert main(["--json", "run", str(DEMO), "--out", str(out), "--set", f"plant.file={json.dumps(str(f))}",
                 *REDUCED]) == 0, capsys.readouterr().err
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "COMPLETED", s["detail"]
    assert s["takeoff"]["status"] == s["landing"]["status"] == "OK" and s["n_views"] >= 2
    _, scenario = load_scenario(DEMO, [f"plant.file={json.dumps(str(f))}", "views.n_rows=4"])
    geo = mission_geometry(scenario, cloud)
    ground = cloud.ground_z()
    for v in s["views"]:  # every view flown to keeps the body off the ground and the scene
        assert v not in geo.unsafe
        assert geo.cands.views[v].position[2] >= ground + scenario.views.min_altitude - 1e-9
    plant_lo = cloud.bounds(PLANT_CLASSES)[0][2]
    if setting != "pot":  # a plant at ground level: rows were lifted off the ground, not left at the crown
        assert plant_lo < ground + 0.01
        assert min(v.position[2] for v in geo.cands.views) >= ground + scenario.views.min_altitude - 1e-9


@pytest.mark.parametrize("setting", ["field", "table"])
def test_fly_route_at_ground_level_completes(scans, setting, capsys):
    """Regression: row 0 sat at the plant's lowest point, on the ground, and the vehicle started there."""
    assert main(["--json", "fly-route", str(scans[setting]), "--views", "0,3,1", "--set", "views.n_rows=4"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["status"] == "OK", s["hit"]


@pytest.mark.slow
def test_the_pot_occludes_the_camera(tmp_path):
    """A camera looking at the pot sees the pot, not what stands behind it (the pot was not in the world)."""
    from leafnbv.planner.views import look_at_rotation
    from leafnbv.sim.camera import Intrinsics, render
    from leafnbv.sim.world import SimWorld

    cloud = generate_plant("A", 6, 3).cloud.voxel_downsample(0.003)
    eye, target = np.array([0.30, 0.0, 0.06]), np.array([0.0, 0.0, 0.06])
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = look_at_rotation(eye, target), eye
    k = Intrinsics.from_fov(160, 120, 40.0, 30.0, 0.05, 1.0)
    with SimWorld() as w:
        w.load_plant(cloud, cache_dir=tmp_path)
        pot = {u for u, (c, _) in w.plant.body_organ.items() if c == OTHER}
        frame = render(w, pose, k)
    centre = frame.body[50:70, 70:90]
    assert pot and np.isin(centre, list(pot)).all()  # the middle of the image is the pot
    z = frame.depth[50:70, 70:90]
    assert np.all(np.abs(z - (0.30 - 0.07)) < 0.01)  # at the near pot wall, 7 cm from its axis: no pinhole
    without = cloud.subset(cloud.class_ids != OTHER)
    with SimWorld() as w:
        w.load_plant(without, cache_dir=tmp_path)
        behind = render(w, pose, k)
        assert not any(c == OTHER for c, _ in w.plant.body_organ.values())
    seen = behind.depth[50:70, 70:90]
    assert np.isnan(seen).mean() > 0.5 or np.nanmin(seen) > 0.25  # the camera looks through where the pot stood


@pytest.mark.slow
@pytest.mark.parametrize("setting", ["field", "table", "pot"])
def test_a_mavlink_dry_run_flies_every_setting_from_the_pad_and_back(scans, setting, tmp_path, capsys):
    """On scans our writer did not make, the exported mission's home is the mission's pad on the ground, and
    the vehicle completes it: every capture made and the last item (the landing at the pad) reached."""
    f = scans[setting]
    out = tmp_path / "dry"
    assert main(["--json", "mavlink", "dry-run", str(DEMO), "--out", str(out), "--set",
                 f"plant.file={json.dumps(str(f))}", *REDUCED]) == 0, capsys.readouterr().err
    s = json.loads(capsys.readouterr().out)
    assert s["vehicle_status"] == "COMPLETED" and s["last_item_reached"], s
    assert s["captures_made"] == len(s["views"]) >= 2
    cloud = read_plant(f)
    _, scenario = load_scenario(DEMO, [f"plant.file={json.dumps(str(f))}", "views.n_rows=4"])
    geo = mission_geometry(scenario, cloud)
    home = np.array(s["home_enu_m"])
    np.testing.assert_allclose(home[:2], geo.pad.position[:2], atol=1e-3)  # the mission's pad
    assert abs(home[2] - cloud.ground_z()) < 1e-3
