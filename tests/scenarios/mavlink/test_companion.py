"""``leafnbv mavlink companion`` against ``leafnbv mavlink serve`` in lockstep: the same mission as
``leafnbv run``, over MAVLink, and the faults that take the vehicle out of the companion's hands.

The scenario is the demo reduced (3 rows, B1, a 160 x 90 camera, no figures): seven views.  The served
vehicle runs in lockstep (no pacing: it waits for the companion's streamed setpoints), so the flights are
the same however loaded the machine is.
"""

import json
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from leafnbv.flight.mavlink import telemetry as tm
from leafnbv.flight.mavlink.modes import Behaviour
from leafnbv.scenarios.mavlink.dry_run import free_udp_port
from serving import computed_once, served_vehicle
from waiting import wait_until

pytestmark = [pytest.mark.interop, pytest.mark.slow]  # a served vehicle over sockets, whole missions

# exact pose estimates, as the equivalence asks: a VIO estimate drifts with the distance flown, which the
# companion measures from telemetry and `leafnbv run` from the physics (they differ by tenths of a millimetre)
REDUCED = ["views.n_rows=3", 'planner.budget="B1"', "camera.width=160", "camera.height=90", "output.rrd=false",
           "output.figure=false", "output.meshes=false", 'state.estimate="truth"']


def _run_reference(out: Path):
    import csv

    from leafnbv.scenarios.config.mission import load_scenario
    from leafnbv.scenarios.mission.run import run_one

    _, s = load_scenario("demo", REDUCED)
    summary = run_one(s, out, rrd=False, progress=False)
    return summary, list(csv.DictReader(open(out / "steps.csv")))


@pytest.fixture(scope="module")
def run_reference(tmp_path_factory):
    """``leafnbv run`` of the reduced demo: its summary and steps; run once for all the workers of a run (the
    same scenario and overrides give the same numbers, so a second worker's run would repeat the first's)."""
    return computed_once(tmp_path_factory, "companion-run-reference", _run_reference)


@contextmanager
def served(tmp_path: Path, flavour: str, on_ready=None, heartbeat_hz: float = 10.0):
    """The reduced demo served in lockstep on ``udpout``; yields ``(vehicle, port)``.  ``heartbeat_hz``: the
    companion reads the vehicle's mode and arming from its HEARTBEATs, so at the autopilots' 1 Hz each mode
    change and arming waits up to a second of wall time for the next one (about 16 s over this module); ten a
    second here, the autopilots' own rate where MAVProxy is the ground station, in the lost-link flight against
    PX4 (and in the MAVSDK and MAVProxy interop tests)."""
    with served_vehicle(tmp_path, flavour, speed=None, overrides=REDUCED + [f"mavlink.heartbeat_hz={heartbeat_hz}"],
                        on_ready=on_ready, duration=300) as (v, _, port):
        yield v, port


def fly_companion(tmp_path: Path, port: int, **kw) -> dict:
    from leafnbv.scenarios.mavlink.companion import companion

    return companion("demo", f"udpin:127.0.0.1:{port}", tmp_path / "companion", overrides=REDUCED, **kw)


def _steps(folder: Path):
    import csv

    return list(csv.DictReader(open(folder / "steps.csv")))


def _tour_flown(rows) -> float:
    return sum(float(r["flown_m"]) for r in rows if r["view"] != "")


def _capture_poses(cam) -> np.ndarray:
    """(N, 4, 4) the camera pose of every capture the vehicle's camera component wrote (its frame files)."""
    return np.array([np.load(c.path)["cam_to_world"] for _, c in sorted(cam.captures.items())])


def _fly_lossy(folder: Path, flavour: str, stall=None) -> dict:
    """The companion against a served ``flavour``: for PX4 the camera drops the third capture's
    CAMERA_IMAGE_CAPTURED, for ArduCopter the companion loses 10 % of what it sends.  ``stall`` (or None) is
    installed as ``CompanionMission.take_frame`` for the flight.  Returns the companion's summary, the
    camera pose of every capture, and what the vehicle and its camera component held once the flight was
    over (plain values, so that a flight can be shared between workers: :func:`serving.computed_once`)."""
    from leafnbv.flight.mavlink.faults import Faults
    from leafnbv.scenarios.mavlink.companion import CompanionMission

    def drop_third(v):
        if flavour == "px4":
            v.components[0].drop = {3}

    take_frame = CompanionMission.take_frame
    if stall is not None:
        CompanionMission.take_frame = stall(take_frame)
    try:
        with served(folder, flavour, drop_third) as (v, port):
            s = fly_companion(folder, port, faults=Faults(loss=0.1 if flavour == "ardupilot" else 0.0))
            cam = v.components[0]
            poses = _capture_poses(cam)
    finally:
        CompanionMission.take_frame = take_frame
    return {"summary": s, "poses": poses, "folder": folder, "landed": v.landed, "armed": v.armed,
            "crashed": v.crashed, "captured": set(cam.captures), "drop": set(cam.drop)}


@pytest.fixture(scope="module")
def lossy_ardupilot(tmp_path_factory):
    """One companion mission against ArduCopter over a link losing 10 %: the equivalence test's ArduCopter
    case and the stall regression's undisturbed run are the same flight, flown once (for all the workers of a
    run: the flight is the same however loaded the machine is, as the stall regression shows)."""
    return computed_once(tmp_path_factory, "companion-lossy-ardupilot", lambda folder: _fly_lossy(folder, "ardupilot"))


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_the_companion_flies_the_same_views_as_leafnbv_run(tmp_path, run_reference, flavour, request):
    """Equivalence: same views in the same order, F1 within 0.01, flown length within 2 %.  In the PX4 run the
    camera drops the third capture's CAMERA_IMAGE_CAPTURED: the companion asks for it again by index; in the
    ArduCopter run the companion loses 10 % of what it sends (``--loss``): commands are retried, the stream
    interpolated over the gaps.  Neither changes the mission."""
    ref, ref_rows = run_reference
    run = request.getfixturevalue("lossy_ardupilot") if flavour == "ardupilot" else _fly_lossy(tmp_path, flavour)
    s, folder = run["summary"], run["folder"]
    assert s["status"] == "COMPLETED" and s["flavour"] == flavour, s["detail"]
    assert s["views"] == list(ref["views"]) and len(s["views"]) >= 5
    assert abs(s["f1"] - ref["f1"]) <= 0.01
    rows = _steps(folder / "companion")
    assert _tour_flown(rows) == pytest.approx(_tour_flown(ref_rows), rel=0.02)
    assert s["captures"] == len(run["captured"]) == len(s["views"])
    assert s["pose_sources"] == ["frame file"] * len(s["views"])  # the geotag agreed with the full-precision pose
    if flavour == "px4":
        assert run["drop"] == set() and 3 in run["captured"]  # the third message was dropped once, then asked for
    else:
        assert s["faults"]["companion"]["dropped"] > 0.05 * s["faults"]["companion"]["sent"]
    assert len(s["planning_seconds_per_step"]) == len(s["views"])  # every choice, the last (None) included
    assert (folder / "companion" / "companion.tlog").stat().st_size > 0
    summary = json.loads((folder / "companion" / "summary.json").read_text())
    assert summary["status"] == "COMPLETED" and not summary.get("partial")
    assert run["landed"] and not run["armed"] and not run["crashed"]  # landed on the pad by the flavour's LAND mode


def test_a_stall_of_the_companion_changes_nothing_the_lossy_link_lets_through(tmp_path, lossy_ardupilot):
    """Regression: the ArduCopter equivalence failed once under load (views [0, 6, 3, ...] for [0, 4, 6, ...]).
    The companion's keeper sends HEARTBEATs and hold setpoints on the wall clock, so a stall (a loaded machine)
    changes how many packets go out; the loss took its fates from one generator in send order, so the same seed
    then dropped other streamed setpoints, the vehicle flew another reference and settled elsewhere.  Here a
    second lossy run hovers at s1 until the keeper has sent ten more hold setpoints: it captures at the same
    poses as the undisturbed run, to the bit."""
    stalls = []

    def stall(take_frame):
        def stalled(self, view):
            if self.captures == 0:  # at s1, before the first capture: the keeper's traffic only
                n = self.link.setpoints_sent
                wait_until(lambda: self.link.setpoints_sent >= n + 10, 30, "ten keep-alive setpoints")
                stalls.append(self.link.setpoints_sent - n)
            return take_frame(self, view)

        return stalled

    quiet, quiet_poses = lossy_ardupilot["summary"], lossy_ardupilot["poses"]
    run = _fly_lossy(tmp_path / "stalled", "ardupilot", stall)
    stalled, stalled_poses = run["summary"], run["poses"]
    assert quiet["status"] == "COMPLETED" and stalled["status"] == "COMPLETED", (quiet["detail"], stalled["detail"])
    assert len(stalls) == 1 and stalls[0] >= 10  # the keeper's wall-clock traffic went out meanwhile
    assert quiet["faults"]["companion"]["dropped"] > 0.05 * quiet["faults"]["companion"]["sent"]
    assert stalled["views"] == quiet["views"] and len(quiet["views"]) >= 5
    assert stalled_poses.shape == quiet_poses.shape and np.array_equal(stalled_poses, quiet_poses)


def _on_tour_leg(v, action, steps: int = 60):
    """Call ``action(v)`` ``steps`` physics steps into the vehicle's second streamed flight (its first tour leg
    for PX4, whose take-off is streamed; the route to s1 for ArduCopter, which takes off on NAV_TAKEOFF)."""
    count = {"n": 0, "done": False}
    pilot_step = v.pilot._on_step

    def on_step(t, state):
        if v.offboard.flying and v.offboard.flights == 2 and not count["done"]:
            count["n"] += 1
            if count["n"] == steps:
                count["done"] = True
                action(v)
        return pilot_step(t, state)

    v.pilot._on_step = on_step
    return count


def test_a_lost_link_mid_leg_stops_the_companion_and_px4_fails_safe(tmp_path):
    def cut(v):  # nothing more goes either way
        v.conn.write = lambda buf: None
        v.handle = lambda m: None

    box = {}
    # at PX4's own 1 Hz: the one companion flight against PX4 at the real HEARTBEAT rate
    with served(tmp_path, "px4", lambda v: box.setdefault("hook", _on_tour_leg(v, cut)), heartbeat_hz=1.0) as (v, port):
        s = fly_companion(tmp_path, port)
        wait_until(lambda: v.mode.name == "POSCTL" and not v.pilot.need_brake, 30, "the offboard-loss failsafe",
                   detail=lambda: f": {v.mode.name}, {v.statustexts[-3:]}")
    assert box["hook"]["done"]
    assert s["status"] == "LINK_LOST" and "no HEARTBEAT" in s["detail"]
    assert any("offboard setpoints lost" in t for _, t in v.statustexts) and not v.crashed and v.armed


def test_a_ground_station_mode_change_hands_the_vehicle_to_the_pilot(tmp_path):
    def loiter(v):  # what a ground station's DO_SET_MODE LOITER does
        v.request_mode(v.flavour.for_role(Behaviour.HOLD))

    box = {}
    with served(tmp_path, "ardupilot", lambda v: box.setdefault("hook", _on_tour_leg(v, loiter))) as (v, port):
        s = fly_companion(tmp_path, port)
        n_flights = v.offboard.flights
    assert box["hook"]["done"]
    assert s["status"] == "TAKEN_OVER" and "LOITER" in s["detail"], s["detail"]
    assert v.mode.name == "LOITER" and v.armed and not v.crashed and not v.landed
    assert n_flights == 2  # the companion started no flight after the pilot took over
    summary = json.loads((tmp_path / "companion" / "summary.json").read_text())
    assert summary["status"] == "TAKEN_OVER"


def test_a_low_battery_failsafe_is_named_and_the_autopilot_lands(tmp_path, monkeypatch):
    def low_battery(v):  # the autopilot's battery failsafe: SYS_STATUS says 12 %, STATUSTEXT, RTL
        def sys_status(m, snap, fence=False, battery=None):  # the modelled battery replaced by a low one
            m.sys_status_send(tm.SENSORS, tm.SENSORS, tm.SENSORS, 0, 3500, -1, 12, 0, 0, 0, 0, 0, 0)

        monkeypatch.setattr(tm, "send_sys_status", sys_status)
        v.statustext(2, "Battery 1 is low 3.50V; failsafe RTL")
        v.set_mode(v.flavour.for_role(Behaviour.RTL))

    box = {}
    with served(tmp_path, "ardupilot", lambda v: box.setdefault("hook", _on_tour_leg(v, low_battery))) as (v, port):
        s = fly_companion(tmp_path, port)
        wait_until(lambda: v.landed and not v.armed, 120, "the RTL landing")
        landed_at = v.body.state().position
    assert box["hook"]["done"]
    assert s["status"] == "FAILSAFE" and "low-battery" in s["detail"] and "RTL" in s["detail"], s["detail"]
    assert not v.crashed and np.hypot(*(landed_at[:2] - v.home_enu[:2])) < 0.05  # landed at home


def test_mavproxy_attached_as_a_ground_station_changes_nothing(tmp_path, run_reference):
    """MAVProxy (its defaults: 255/230, its stream-rate requests, its heartbeats) holds the vehicle's link and
    routes a second one, ``--out``, to the companion, as a companion behind a router on a real vehicle; the
    mission is the same as ``leafnbv run``'s."""
    import subprocess
    import sys

    pytest.importorskip("MAVProxy", reason="MAVProxy is installed by `make test` (pip install --no-deps mavproxy pyserial)")
    ref, ref_rows = run_reference
    second = free_udp_port()
    with served(tmp_path, "ardupilot", heartbeat_hz=1.0) as (v, port):
        cwd = tmp_path / "mavproxy"
        cwd.mkdir()
        script = Path(sys.executable).parent / "mavproxy.py"
        mp = subprocess.Popen([sys.executable, str(script), f"--master=udpin:127.0.0.1:{port}",
                               f"--out=udpout:127.0.0.1:{second}"], cwd=cwd, stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            s = fly_companion(tmp_path, second)
        finally:
            try:
                out, _ = mp.communicate(timeout=20)  # closes its input: MAVProxy stops
            except (subprocess.TimeoutExpired, BrokenPipeError, OSError):
                mp.kill()
                out, _ = mp.communicate(timeout=10)
    assert "online system 1" in out  # MAVProxy was the vehicle's ground station meanwhile
    assert s["status"] == "COMPLETED", s["detail"]
    assert s["views"] == list(ref["views"]) and abs(s["f1"] - ref["f1"]) <= 0.01
    assert _tour_flown(_steps(tmp_path / "companion")) == pytest.approx(_tour_flown(ref_rows), rel=0.02)
