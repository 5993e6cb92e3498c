"""Flight timings: real-time factor of physics + controller, Ruckig ms per leg, routing ms per leg, smooth-route planning.

Run: ``.venv/bin/python benchmarks/bench_flight.py``.  Prints figures, asserts nothing.
Target (issue 5): at least 20x real time on this machine.
"""

from __future__ import annotations

import time

import numpy as np

from leafnbv.flight.control import GeometricController
from leafnbv.flight.fly import fly
from leafnbv.flight.routing import Obstacle, route
from leafnbv.flight.trajectory import Waypoint, plan_leg
from leafnbv.planner.views import quarter_cylinder
from leafnbv.scenarios.cli.plant_jobs import BUNDLED_PLANT
from leafnbv.sim.plant.cloud import PLANT_CLASSES
from leafnbv.sim.plant.io import read_plant
from leafnbv.sim.quadrotor import QuadrotorBody
from leafnbv.sim.vehicles import hummingbird
from leafnbv.sim.world import SimWorld


def main() -> None:
    p = hummingbird()
    cloud = read_plant(BUNDLED_PLANT)
    model = cloud.crop_classes(PLANT_CLASSES)
    cands = quarter_cylinder(*model.bounds())
    wps = [Waypoint(np.array([0.6, 0.0, 0.5])), Waypoint(np.array([0.9, 0.3, 0.6]), 1.0), Waypoint(np.array([0.6, 0.0, 0.5]))]
    legs = [plan_leg(a, b) for a, b in zip(wps[:-1], wps[1:])]
    for label, with_plant in (("empty world", False), ("with the bundled plant", True)):
        with SimWorld() as w:
            if with_plant:
                w.load_plant(cloud)
            else:
                w.add_ground(0.0)
            q = QuadrotorBody(w, p, wps[0].position)
            t = time.perf_counter()
            log = fly(w, q, legs, GeometricController(p))
            wall = time.perf_counter() - t
        print(f"physics + controller, {label}: {log.duration:.1f} s simulated in {wall:.2f} s = {log.duration / wall:.1f}x real time "
              f"({len(log.t)} steps at 240 Hz, {1e6 * wall / len(log.t):.0f} us/step, status {log.status})")
    rng = np.random.default_rng(0)
    pairs = [(rng.uniform(-0.3, 0.3, 3), rng.uniform(-0.3, 0.3, 3)) for _ in range(200)]
    t = time.perf_counter()
    for a, b in pairs:
        plan_leg(Waypoint(a, 0.0, 0.0), Waypoint(b, 1.0, 0.3))
    print(f"Ruckig: {1e3 * (time.perf_counter() - t) / len(pairs):.3f} ms per leg (position + yaw/gimbal)")
    obs = Obstacle.from_points(model.points, cands.centre[:2])
    pos = cands.positions
    idx = [(i, j) for i in range(len(pos)) for j in range(len(pos)) if i < j]
    t = time.perf_counter()
    n_routed = sum(len(route(pos[i], pos[j], obs)) > 2 for i, j in idx)
    dt = time.perf_counter() - t
    print(f"routing: {1e3 * dt / len(idx):.2f} ms per leg over all {len(idx)} view pairs of the bundled plant "
          f"({n_routed} needed an arc)")
    from leafnbv.scenarios.config.mission import MissionScenario
    from leafnbv.scenarios.mission.geometry import mission_geometry

    geo = mission_geometry(MissionScenario(), cloud)
    pairs = [(0, 23), (23, 2), (2, 21), (3, 19)]
    t = time.perf_counter()
    plans = [geo.route(list(pq)) for pq in pairs]
    dt = time.perf_counter() - t
    print(f"smooth routed legs ({p.name}): {1e3 * dt / len(pairs):.0f} ms per routed move "
          f"({sum(len(pl.legs) for pl in plans)} legs over {len(pairs)} moves)")


if __name__ == "__main__":
    main()
