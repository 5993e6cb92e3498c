"""The one hook the MAVLink vehicle adds to flight.fly.fly: ``on_step(t, state) -> bool`` after each step."""

import numpy as np

from leafnbv.flight.control import GeometricController
from leafnbv.flight.fly import FlightStatus, fly
from leafnbv.flight.trajectory import Limits, Waypoint, plan_leg
from leafnbv.sim.quadrotor import QuadrotorBody
from leafnbv.sim.vehicles import preset
from leafnbv.sim.world import SimWorld


def _fly(on_step=None):
    with SimWorld() as world:
        p = preset("crazyflie")
        body = QuadrotorBody(world, p, np.array([0.0, 0.0, 0.5]), 0.0)
        leg = plan_leg(Waypoint(np.array([0.0, 0.0, 0.5])), Waypoint(np.array([0.2, 0.1, 0.6]), 0.5), Limits())
        return fly(world, body, [leg], GeometricController(p), on_step=on_step)


def test_a_hook_that_never_stops_changes_nothing_and_one_that_stops_ends_the_flight():
    plain = _fly()
    seen = []
    hooked = _fly(lambda t, s: seen.append((t, s.position.copy())) or True)
    assert plain.status == hooked.status == FlightStatus.OK
    for k in ("t", "position", "velocity", "quat_xyzw", "rotor_speeds", "reference"):
        assert np.array_equal(getattr(plain, k), getattr(hooked, k)), k
    assert len(seen) == len(plain.t) - 1  # after every physics step (the first row is the start)
    np.testing.assert_allclose(seen[-1][0], plain.t[-1])
    stopped = _fly(lambda t, s: t < 0.5)
    assert stopped.status == FlightStatus.STOPPED and stopped.t[-1] < 0.5 < plain.t[-1]
    np.testing.assert_array_equal(stopped.position, plain.position[:len(stopped.position)])
