"""Travel limits a vehicle can fly: checked against its figures, rejected with the limit named.

A trajectory's limits (norms of velocity, acceleration, jerk) are only
promises if the vehicle can keep them:

* **acceleration** in any direction needs tilt and thrust: sideways at most
  ``g tan(max_tilt)`` (the controller's tilt cap), upwards at most
  ``g (THRUST_MARGIN x thrust-to-weight - 1)`` (the rest of the thrust is kept
  for attitude control); the limit is the smaller.
* **speed**: the drag at that airspeed (parasitic plus rotor drag, at hover
  rotor speeds) may take at most ``DRAG_SHARE`` of the sideways acceleration
  above, so the vehicle can still manoeuvre at full speed.
* **jerk** turns the thrust vector at ``j / g`` rad/s; the attitude loop
  follows a tilt change at about its natural frequency ``w_a`` (the
  controller's designed gains), so ``j <= g x max_tilt x w_a x JERK_SHARE``.
* **yaw rate** is below ``MAX_YAW_RATE``.
"""

from __future__ import annotations

import math

from leafnbv.errors import LeafnbvError
from leafnbv.sim.quadrotor import G, QuadParams

THRUST_MARGIN = 0.8
"""Share of the maximum thrust a trajectory may use; the rest is kept for attitude control."""
DRAG_SHARE = 0.5
"""Share of the sideways acceleration that drag may take at the speed limit."""
JERK_SHARE = 0.25
MAX_YAW_RATE = 6.0
"""rad/s."""


class VehicleLimitError(LeafnbvError, ValueError):
    """A travel limit the vehicle cannot fly; names the limit, the vehicle and what it can fly."""


def max_acceleration(p: QuadParams) -> float:
    """m/s^2 in any direction."""
    side = G * math.tan(math.radians(p.max_tilt_deg))
    up = G * (THRUST_MARGIN * p.thrust_to_weight - 1.0)
    return max(0.0, min(side, up))


def max_speed(p: QuadParams) -> float:
    """m/s: the airspeed at which drag takes ``DRAG_SHARE`` of the sideways acceleration."""
    budget = DRAG_SHARE * G * math.tan(math.radians(p.max_tilt_deg)) * p.mass  # N
    quad = max(p.parasitic_drag[0], p.parasitic_drag[1])
    lin = 4 * p.hover_speed * p.rotor_drag[0]
    if quad <= 0:
        return budget / lin if lin > 0 else math.inf
    return (-lin + math.sqrt(lin * lin + 4 * quad * budget)) / (2 * quad)


def max_jerk(p: QuadParams, attitude_bandwidth: float | None = None) -> float:
    """m/s^3; ``attitude_bandwidth`` (rad/s) defaults to the designed controller's."""
    if attitude_bandwidth is None:
        from leafnbv.flight.control import design_gains

        attitude_bandwidth = math.sqrt(design_gains(p).kr)
    return G * math.radians(p.max_tilt_deg) * attitude_bandwidth * JERK_SHARE


def check_limits(p: QuadParams) -> None:
    """Raise :class:`VehicleLimitError` naming the first of ``max_speed``, ``max_accel``, ``max_jerk``,
    ``max_yaw_rate`` that ``p`` cannot fly (or that is not a positive number)."""
    can = {"max_speed": (max_speed(p), "m/s", "drag would take more than half the tilt authority"),
           "max_accel": (max_acceleration(p), "m/s^2",
                         f"tilt cap {p.max_tilt_deg:g} deg, thrust-to-weight {p.thrust_to_weight:.2f} "
                         f"with {THRUST_MARGIN:.0%} usable"),
           "max_jerk": (max_jerk(p), "m/s^3", "the attitude loop cannot turn the thrust faster"),
           "max_yaw_rate": (MAX_YAW_RATE, "rad/s", "yaw rate cap")}
    for key, (limit, unit, why) in can.items():
        value = getattr(p, key)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise VehicleLimitError(f"{key} = {value!r} must be a positive number ({unit})")
        if value > limit:
            raise VehicleLimitError(f"{key} = {value:g} {unit} is more than the {p.name} can fly: at most "
                                    f"{limit:.3g} {unit} ({why})")
