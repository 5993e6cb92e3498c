"""Flying the vehicle: jerk-limited legs, collision-safe routes, the controller, flying legs in physics, MAVLink.

* :mod:`~leafnbv.flight.trajectory`: Ruckig legs and their limits;
* :mod:`~leafnbv.flight.routing`: routes around the plant; :mod:`~leafnbv.flight.route_plan`: legs for a sequence of views;
* :mod:`~leafnbv.flight.control`: the geometric controller;
* :mod:`~leafnbv.flight.fly`: flying legs in pybullet with contacts checked, and the flight log;
* :mod:`~leafnbv.flight.mavlink`: frames, missions, the ground link and a simulated vehicle.
"""
