"""A routed polyline flown as one smooth, jerk-limited trajectory that stops only at its two ends.

Three-axis Ruckig legs chained with pass-through velocities loop: when the
velocity turns between two waypoints, time synchronisation can only find
durations far longer than either axis needs (Ruckig's blocked intervals), so
the reference wanders.  Here the geometry and the timing are separated:

* **path**: a clamped quintic B-spline whose control polygon is the route
  (each segment subdivided so that control points lie at most
  ``CONTROL_SPACING`` apart).  It starts and ends at the stops, is C^4, and
  stays within the route's corners (a B-spline lies in the convex hull of
  its control points), cutting each corner by millimetres to a few
  centimetres; the caller checks the result's clearance.
* **timing**: along the arc length ``s``, one 1-DOF Ruckig profile per
  route segment, from rest to rest over the whole path, joined with the
  speed the next segment allows.  A segment's speed is capped so that its
  centripetal acceleration ``v^2 kappa`` takes at most ``CURVE_SHARE`` of
  the acceleration limit; a forward and a backward pass keep each change of
  speed reachable within the segment under the acceleration and jerk limits.  The sampled norms of velocity,
  acceleration and jerk (which include the path's curvature terms, growing
  as v^2 and v^3) are then checked and the limits and speed shrunk until
  they hold.

Each route segment becomes one :class:`PathLeg` (a time window of the one
trajectory), so a route keeps one leg per routing point (the MAVLink export
lists them) while the vehicle flies through them without settling.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import BSpline

from leafnbv.flight.trajectory import Limits, TrajectoryError, Waypoint, wrap_angle

DEGREE = 5
CONTROL_SPACING = 0.05
"""Metres between control points of the path (route segments are subdivided to this)."""
CURVE_SHARE = 0.6
"""Share of the acceleration limit the centripetal acceleration may take on a segment."""
_TABLE = 4000  # samples of the spline parameter for the arc-length table
TABLE_DT = 1.0 / 960.0
"""Seconds between the stored states a flight reads (a quarter of a 240 Hz physics step)."""


class SmoothPath:
    """The geometry: positions (3,) metres world as a function of arc length s in [0, length]."""

    def __init__(self, points: np.ndarray):
        pts = np.asarray(points, float)
        ctrl, breaks = [pts[0]], [0]
        for a, b in zip(pts[:-1], pts[1:]):
            n = max(1, int(np.ceil(np.linalg.norm(b - a) / CONTROL_SPACING)))
            ctrl.extend(a + (b - a) * (np.arange(1, n + 1)[:, None] / n))
            breaks.append(len(ctrl) - 1)
        ctrl = np.array(ctrl)
        while len(ctrl) < DEGREE + 1:  # too few control points for a quintic: subdivide every segment
            mid = 0.5 * (ctrl[:-1] + ctrl[1:])
            ctrl = np.insert(ctrl, np.arange(1, len(ctrl)), mid, axis=0)
            breaks = [2 * b for b in breaks]
        k, n = DEGREE, len(ctrl)
        knots = np.r_[np.zeros(k), np.linspace(0.0, 1.0, n - k + 1), np.ones(k)]
        self.spline = BSpline(knots, ctrl, k)
        self.d1, self.d2, self.d3 = (self.spline.derivative(i) for i in (1, 2, 3))
        u = np.linspace(0.0, 1.0, _TABLE + 1)
        speed = np.linalg.norm(self.d1(u), axis=1)
        self.u_table = u
        self.s_table = np.r_[0.0, np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(u))]
        self.length = float(self.s_table[-1])
        # the route's vertices split the path: the spline point nearest each vertex, by control-point
        # Greville abscissa (the parameter a control point influences most)
        greville = np.array([knots[i + 1:i + k + 1].mean() for i in range(n)])
        self.breaks_s = np.array([float(np.interp(greville[b], u, self.s_table)) for b in breaks])
        self.breaks_s[0], self.breaks_s[-1] = 0.0, self.length

    def u_of(self, s):
        return np.interp(s, self.s_table, self.u_table)

    def geometry(self, s):
        """Position, unit tangent dp/ds and d^2p/ds^2 at arc length ``s`` (scalar or (K,)), world."""
        u = self.u_of(s)
        p, pu, puu = self.spline(u), self.d1(u), self.d2(u)
        nu = np.linalg.norm(pu, axis=-1, keepdims=True)
        t = pu / nu
        pss = (puu - np.sum(puu * t, axis=-1, keepdims=True) * t) / nu**2
        return p, t, pss

    def curvature_max(self, s0: float, s1: float, n: int = 60) -> float:
        _, _, pss = self.geometry(np.linspace(s0, s1, n))
        return float(np.linalg.norm(pss, axis=1).max())


def _profile_1d(s0, s1, v0, v1, vmax, amax, jmax):
    from ruckig import InputParameter, Result, Ruckig, Trajectory

    inp = InputParameter(1)
    inp.current_position, inp.target_position = [s0], [s1]
    inp.current_velocity, inp.target_velocity = [v0], [v1]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [vmax], [amax], [jmax]
    traj = Trajectory(1)
    try:
        res = Ruckig(1).calculate(inp, traj)
    except Exception as exc:  # RuckigError
        raise TrajectoryError(f"Ruckig rejected a path segment {s0:.3f}->{s1:.3f} m: {exc}") from exc
    if res not in (Result.Working, Result.Finished):
        raise TrajectoryError(f"Ruckig could not time a path segment {s0:.3f}->{s1:.3f} m: {res}")
    return traj


@dataclass(eq=False)
class TimedPath:
    """A :class:`SmoothPath` with its timing: one 1-DOF profile per segment, chained."""

    path: SmoothPath
    profiles: list
    starts: np.ndarray
    """(S + 1,) seconds at which each segment begins, and the end."""
    yaw0: float = 0.0
    """Heading at the start, rad."""

    @property
    def duration(self) -> float:
        return float(self.starts[-1])

    def __post_init__(self):
        self._grid = None

    def state(self, t: float):
        """Position, velocity, acceleration (3,) world SI at time ``t`` s (clamped), from a table
        of the exact state every ``TABLE_DT`` s, linearly interpolated (the physics loop reads it every step)."""
        if self._grid is None:
            ts = np.append(np.arange(0.0, self.duration, TABLE_DT), self.duration)
            self._grid = (ts, np.hstack(self.exact_many(ts)))
        ts, rows = self._grid
        t = min(max(t, 0.0), self.duration)
        i = min(max(int(np.searchsorted(ts, t)) - 1, 0), len(ts) - 2)
        w = (t - ts[i]) / (ts[i + 1] - ts[i]) if ts[i + 1] > ts[i] else 0.0
        r = rows[i] + w * (rows[i + 1] - rows[i])
        return r[0:3], r[3:6], r[6:9]

    def exact(self, t: float):
        """Position, velocity, acceleration (3,) world SI at time ``t`` s (clamped)."""
        t = min(max(t, 0.0), self.duration)
        i = min(int(np.searchsorted(self.starts, t, side="right")) - 1, len(self.profiles) - 1)
        prof = self.profiles[i]
        s, sd, sdd = (x[0] for x in prof.at_time(min(t - self.starts[i], prof.duration)))
        p, tan, pss = self.path.geometry(s)
        return p, tan * sd, pss * sd * sd + tan * sdd

    def exact_many(self, ts: np.ndarray):
        """(K, 3) positions, velocities, accelerations at the times ``ts`` (K,) s, vectorised over the path."""
        ts = np.clip(np.asarray(ts, float), 0.0, self.duration)
        idx = np.minimum(np.searchsorted(self.starts, ts, side="right") - 1, len(self.profiles) - 1)
        sv = np.empty((len(ts), 3))
        for k, (t, i) in enumerate(zip(ts, idx)):
            prof = self.profiles[i]
            sv[k] = [x[0] for x in prof.at_time(min(t - self.starts[i], prof.duration))]
        p, tan, pss = self.path.geometry(sv[:, 0])
        sd, sdd = sv[:, 1:2], sv[:, 2:3]
        return p, tan * sd, pss * sd * sd + tan * sdd

    def sample(self, dt: float):
        ts = np.append(np.arange(0.0, self.duration, dt), self.duration)
        return (ts, *self.exact_many(ts))

    def peaks(self, dt: float = 0.004) -> tuple[float, float, float]:
        """Peak norms of velocity, acceleration and jerk (finite differences of acceleration)."""
        ts, _, v, a = self.sample(dt)
        j = np.linalg.norm(np.diff(a, axis=0), axis=1) / np.maximum(np.diff(ts), 1e-12)
        return float(np.linalg.norm(v, axis=1).max()), float(np.linalg.norm(a, axis=1).max()), float(j.max())


def _distance_to_change(v0: float, v1: float, a: float, j: float) -> float:
    """Metres a jerk-limited (a, j) change of speed from ``v0`` to ``v1`` takes, at rest in acceleration at both ends."""
    dv = abs(v1 - v0)
    t = dv / a + a / j if dv >= a * a / j else 2.0 * np.sqrt(dv / j)
    return 0.5 * (v0 + v1) * t


def _reachable(v_from: float, cap: float, d: float, a: float, j: float) -> float:
    """The highest speed <= ``cap`` reachable from ``v_from`` within ``d`` metres (speeds may always fall... to it)."""
    if cap <= v_from or _distance_to_change(v_from, cap, a, j) <= d:
        return cap
    lo, hi = v_from, cap
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _distance_to_change(v_from, mid, a, j) <= d else (lo, mid)
    return lo


def time_path(path: SmoothPath, limits: Limits) -> TimedPath:
    """Time ``path`` within the norm limits (velocity, acceleration, jerk), at rest at both ends."""
    lim = np.array([limits.velocity, limits.acceleration, limits.jerk], float)
    scale = np.ones(3)
    b = path.breaks_s
    kappa = np.array([path.curvature_max(b[i], b[i + 1]) for i in range(len(b) - 1)])
    for _ in range(40):  # the curvature terms shrink slowly with speed: a few tens of rounds
        vl, al, jl = lim * scale
        cap = np.minimum(vl, np.sqrt(CURVE_SHARE * al / np.maximum(kappa, 1e-9)))
        v = np.r_[0.0, np.minimum(cap[:-1], cap[1:]), 0.0]
        seg = np.diff(b)
        for i in range(1, len(v)):  # speeds reachable within each segment, forwards and backwards
            v[i] = _reachable(v[i - 1], v[i], 0.9 * seg[i - 1], al, jl)
        for i in range(len(v) - 2, -1, -1):
            v[i] = _reachable(v[i + 1], v[i], 0.9 * seg[i], al, jl)
        profiles, starts = [], [0.0]
        for i in range(len(seg)):
            prof = _profile_1d(b[i], b[i + 1], v[i], v[i + 1], max(cap[i], v[i], v[i + 1]), al, jl)
            profiles.append(prof)
            starts.append(starts[-1] + prof.duration)
        timed = TimedPath(path, profiles, np.array(starts))
        peaks = np.array(timed.peaks())
        f = lim / np.maximum(peaks, 1e-12)
        if (f >= 1 - 1e-3).all():
            return timed
        # the curvature terms grow as v^2 (acceleration) and v^3 (jerk): slow down as well
        f = np.minimum(0.95 * f, 1.0)
        scale = scale * np.array([min(f[0], np.sqrt(f[1]), np.cbrt(f[2])), f[1], f[2]])
    raise TrajectoryError(f"no timing of a {path.length:.3f} m path keeps the limits {lim.tolist()}")


@dataclass(frozen=True, eq=False)
class PathLeg:
    """The part of a :class:`TimedPath` between two route points; the same interface as a ``Leg``.

    ``at(t)`` is the reference ``t`` s after the part begins.  Heading and
    gimbal pitch follow one 2-DOF profile ``ang`` shared by all parts of the
    path, starting at path time ``t_ang0`` (the end of the first segment,
    away from the stop): the body turns on the way, where the route keeps its
    full clearance, not beside the plant.  The last part may outlast the
    path's timing, holding position at the stop until the turn is done.
    """

    start: Waypoint
    end: Waypoint
    duration: float
    planned_length: float
    timed: TimedPath
    t0: float
    t1: float
    ang: object
    t_ang0: float
    start_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    end_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def passes_through(self) -> bool:
        return bool(np.any(self.end_velocity != 0))

    def angles(self, t_path: float) -> tuple[float, float, float]:
        """(yaw, yaw rate, pitch) at path time ``t_path``."""
        ta = min(max(t_path - self.t_ang0, 0.0), self.ang.duration)
        ap, av, _ = self.ang.at_time(ta)
        moving = 0.0 < t_path - self.t_ang0 < self.ang.duration
        return self._yaw0 + ap[0], (av[0] if moving else 0.0), ap[1]

    @property
    def _yaw0(self) -> float:
        return self.timed.yaw0

    def at(self, t: float):
        t = min(max(t, 0.0), self.duration)
        p, v, a = self.timed.state(min(self.t0 + t, self.t1))
        yaw, yaw_rate, pitch = self.angles(self.t0 + t)
        return p, v, a, yaw, yaw_rate, pitch

    def sample(self, dt: float):
        from leafnbv.flight.trajectory import LegSamples

        ts = np.append(np.arange(0.0, self.duration, dt), self.duration)
        rows = [self.at(t) for t in ts]
        return LegSamples(ts, *(np.array([r[i] for r in rows]) for i in range(6)))


def smooth_legs(a: Waypoint, b: Waypoint, points: np.ndarray, limits: Limits) -> list[PathLeg]:
    """Legs from stop ``a`` through the route ``points`` (K, 3; first and last are the stops) to stop ``b``."""
    from ruckig import InputParameter, Result, Ruckig, Trajectory

    path = SmoothPath(points)
    timed = time_path(path, limits)
    timed.yaw0 = float(a.yaw)
    n = len(timed.profiles)
    # turn between the end of the first segment and the start of the last (the arc, on a routed path)
    t_ang0 = float(timed.starts[1]) if n >= 3 else 0.0
    window = float(timed.starts[n - 1]) - t_ang0 if n >= 3 else timed.duration
    inp = InputParameter(2)
    inp.current_position, inp.target_position = [0.0, a.pitch], [wrap_angle(b.yaw - a.yaw), b.pitch]
    inp.max_velocity = [limits.yaw_rate, limits.pitch_rate]
    inp.max_acceleration = [limits.yaw_accel, 4 * limits.pitch_rate]
    inp.max_jerk = [limits.yaw_jerk, 16 * limits.pitch_rate]
    inp.minimum_duration = window
    ang = Trajectory(2)
    if Ruckig(2).calculate(inp, ang) not in (Result.Working, Result.Finished):
        raise TrajectoryError(f"Ruckig could not plan yaw/pitch {a.yaw:.2f}->{b.yaw:.2f}")
    legs = []
    for i in range(n):
        t0, t1 = float(timed.starts[i]), float(timed.starts[i + 1])
        p0, v0, _ = timed.state(t0)
        p1, v1, _ = timed.state(t1)
        last = i == n - 1
        dur = max(t1, t_ang0 + ang.duration) - t0 if last else t1 - t0
        yaw1, _, pitch1 = PathLeg(a, a, 0, 0, timed, 0, 0, ang, t_ang0).angles(t1)
        start = a if i == 0 else legs[-1].end
        end = b if last else Waypoint(p1, yaw1, pitch1)
        length = float(path.breaks_s[i + 1] - path.breaks_s[i])
        legs.append(PathLeg(start, end, dur, length, timed, t0, t1, ang, t_ang0, np.asarray(v0),
                            np.zeros(3) if last else np.asarray(v1)))
    return legs
