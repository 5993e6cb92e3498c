"""The flown mission's own sections: camera, state estimate, reconstruction, vehicle, flight, routing,
pad, battery, scene, outputs and MAVLink.

Each is a frozen dataclass whose annotations carry the ranges the loader checks (``schema.Range``); the
figures' sources are in their docstrings.  :mod:`~leafnbv.scenarios.config.mission` puts them together
into a mission and a closed-loop grid.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Literal

from leafnbv.scenarios.config.schema import Range, positive
from leafnbv.scenarios.config.sections import Cultivar, Stage
from leafnbv.sim.state_estimate import MOCAP_POSITION_SIGMA


@dataclass(frozen=True)
class CameraSection:
    """The depth camera: a RealSense D405 by default (figures and sources in ``sim/camera.py``)."""

    width: Annotated[int, Range(ge=8, le=4096)] = 848
    height: Annotated[int, Range(ge=8, le=4096)] = 480
    """848 x 480: the D405's recommended depth mode (Intel's D405 pages; its minimum depth there is 70 mm)."""
    hfov_deg: Annotated[float, Range(gt=0, lt=180, why="degrees, a pinhole camera")] = 87.0
    vfov_deg: Annotated[float, Range(gt=0, lt=180, why="degrees, a pinhole camera")] = 58.0
    near: Annotated[float, Range(ge=0, le=10, why="metres; 0 = the D405's minimum depth at this width")] = 0.0
    """Minimum valid depth, metres; 0 takes the D405's at this resolution (Intel's table: 40 mm at 424x240).
    Nearer surfaces still occlude; their pixels read invalid."""
    far: Annotated[float, positive("metres", le=100)] = 0.50
    noise: bool = True
    """Sensor noise in closed loop (stereo depth error, dropout); the keys below switch its parts."""
    subpixel: Annotated[float, Range(ge=0, le=5, why="pixels of disparity error")] = 0.0
    """Disparity error sigma_d, pixels; 0 = the D405's (Intel's +/-2 % at 50 cm: 0.486 px)."""
    baseline: Annotated[float, positive("metres", le=1)] = 0.018
    """Stereo baseline, metres (the D405's 18 mm)."""
    sigma_per_m2: Annotated[float, Range(ge=0, le=1)] = 0.0
    """If positive, the axial noise is this x z^2 metres instead of the stereo model z^2 sigma_d / (f b)."""
    noise_correlation_px: Annotated[float, Range(ge=0, le=50, why="pixels")] = 2.598
    """Spatial correlation of the noise, pixels (Gaussian sigma; 0 = independent per pixel).  Default: the
    D405's 9 x 9 census window as a box's spread, 9 / sqrt(12) (``sim/camera.D405_CORRELATION_PX``, an estimate)."""
    flying_pixels: Annotated[float, Range(ge=0, le=1)] = 0.5
    """Probability that a pixel at a depth edge returns a depth between its two surfaces (0 = off; an estimate)."""
    holes: Annotated[float, Range(ge=0, lt=1, why="a fraction of the image")] = 0.01
    """Fraction of the image lost in patches where stereo matching fails (0 = off; an estimate)."""
    match_tolerance: Annotated[float, positive("metres", le=0.05)] = 0.004
    """Observed points within this of a model point mark it observed (bookkeeping), metres."""

    def __post_init__(self):
        if self.near and not self.near < self.far:
            raise ValueError(f"near ({self.near}) must be below far ({self.far})")

    def intrinsics(self):
        """The camera's :class:`~leafnbv.sim.camera.Intrinsics`."""
        from leafnbv.sim.camera import Intrinsics, d405_min_depth

        near = self.near or d405_min_depth(self.width)
        if not near < self.far:
            raise ValueError(f"[camera] near ({near} m) must be below far ({self.far} m)")
        return Intrinsics.from_fov(self.width, self.height, self.hfov_deg, self.vfov_deg, near, self.far)

    def noise_model(self):
        """The :class:`~leafnbv.sim.camera.NoiseModel` these keys describe (whether or not ``noise`` is on)."""
        from leafnbv.sim.camera import NoiseModel

        extra = {"subpixel": self.subpixel} if self.subpixel > 0 else {}
        return NoiseModel(baseline=self.baseline, sigma_per_m2=self.sigma_per_m2,
                          correlation_px=self.noise_correlation_px, flying_pixels=self.flying_pixels,
                          holes=self.holes, **extra)


@dataclass(frozen=True)
class StateSection:
    """Where the vehicle thinks it is when a frame is captured: the pose its points are placed with.

    Figures and sources in ``sim/state_estimate.py``."""

    estimate: Literal["truth", "mocap", "vio"] = "vio"
    """"truth" (exact poses, the paper's), "mocap" (motion capture: 0.6 mm per axis / 0.1 deg, independent per frame) or
    "vio" (visual-inertial odometry: drifts with the distance flown)."""
    mocap_position_sigma: Annotated[float, Range(ge=0, le=0.05, why="metres; motion capture is sub-cm")] = MOCAP_POSITION_SIGMA
    """Metres per axis, one standard deviation (99 % of the 3-D error under Vicon's 2 mm: sim/state_estimate.py)."""
    mocap_attitude_deg: Annotated[float, Range(ge=0, le=5, why="degrees")] = 0.1
    vio_drift: Annotated[float, Range(ge=0, le=0.1, why="a fraction of the distance flown; published VIO: 0.1-1 %")] = 0.005
    """Position drift of the VIO estimate as a fraction of the distance flown."""
    vio_yaw_drift_deg_per_m: Annotated[float, Range(ge=0, le=10, why="degrees per metre flown")] = 0.25
    """Heading drift of the VIO estimate (roll and pitch are observed through gravity; position and yaw are not)."""

    def model(self):
        """The :class:`~leafnbv.sim.state_estimate.EstimateModel` these keys describe."""
        from leafnbv.sim.state_estimate import EstimateModel

        return EstimateModel(self.estimate, self.mocap_position_sigma, self.mocap_attitude_deg, self.vio_drift,
                             self.vio_yaw_drift_deg_per_m)


@dataclass(frozen=True)
class ReconstructionSection:
    """How the frames become the reconstruction that is scored, and how its points are labelled."""

    method: Literal["raw", "fused", "tsdf"] = "fused"
    """"raw" (every frame's points merged on 1 mm cells as they are), "fused" (each frame's depth averaged with
    the other frames' where they agree) or "tsdf" (Open3D's tensor VoxelBlockGrid)."""
    labels: Literal["camera", "model"] = "model"
    """"camera" (the camera's per-pixel leaf label: a perfect segmenter, the paper's assumption) or "model" (each
    point takes the leaf of the nearest point of the planner's model within ``label_tolerance``)."""
    label_tolerance: Annotated[float, positive("metres", le=0.05)] = 0.004
    """Metres: a point farther than this from every model leaf point is not a leaf point (``labels = "model"``);
    never less than half a cell's diagonal of the model's ``[plant] voxel`` (a coarse model's points lie apart)."""
    registration: bool = True
    """Align each frame to the frames before it (gated ICP edges in a pose graph) before it joins."""
    fusion_agreement: Annotated[float, Range(gt=0, le=10, why="standard deviations of the depth noise")] = 2.5
    """Two frames' depths at a point agree when they differ by less than this many of the sensor's sigma."""
    tsdf_voxel: Annotated[float, Range(ge=0.0002, le=0.01, why="metres")] = 0.001


@dataclass(frozen=True)
class VehicleSection:
    """The vehicle: a preset (figures and sources in ``sim/vehicles.py``) and its travel limits."""

    preset: str = "hummingbird"
    """"hummingbird" (an AscTec Hummingbird-class quadrotor that can lift the D405; the default)
    or "crazyflie" (a Crazyflie 2.x: it cannot, its payload is ~15 g)."""
    max_speed: Annotated[float, positive("m/s")] = 0.5
    max_accel: Annotated[float, positive("m/s^2")] = 1.0
    max_jerk: Annotated[float, positive("m/s^3")] = 4.0
    motor_tau: Annotated[float, Range(ge=0, le=1, why="seconds; 0 = the preset's sourced figure")] = 0.0
    """Motor time constant, s (0 = the preset's; the controller is still designed for the preset's)."""

    def params(self):
        """The preset's :class:`~leafnbv.sim.quadrotor.QuadParams` with these limits (not yet checked)."""
        from leafnbv.sim.vehicles import preset

        extra = {"motor_tau": self.motor_tau} if self.motor_tau > 0 else {}
        return preset(self.preset, max_speed=self.max_speed, max_accel=self.max_accel, max_jerk=self.max_jerk, **extra)


WindComponent = Annotated[float, Range(ge=-20, le=20, why="m/s; a small multirotor does not scan plants in a gale")]


@dataclass(frozen=True)
class FlightSection:
    """How legs are flown and judged, and the air they are flown in."""

    max_tracking_error: Annotated[float, Range(ge=0, le=1, why="metres; 0 = off")] = 0.05
    """A leg whose tracking error exceeds this ends the flight as TRACKING_ERROR, metres (0 = off)."""
    wind_mean: tuple[WindComponent, WindComponent, WindComponent] = (0.0, 0.0, 0.0)
    """Mean air velocity, m/s, world ENU."""
    gust_sigma: Annotated[float, Range(ge=0, le=10, why="m/s")] = 0.0
    """Standard deviation of each gust component, m/s (Dryden-type, seeded)."""
    gust_length: Annotated[float, positive("metres", le=1000)] = 1.0
    """Turbulence length scale, metres (near the ground, about the height)."""

    def wind(self):
        """The :class:`~leafnbv.sim.wind.WindParams` these keys describe."""
        from leafnbv.sim.wind import WindParams

        return WindParams(tuple(float(v) for v in self.wind_mean), (self.gust_sigma,) * 3, self.gust_length)

    def fly_params(self):
        """The :class:`~leafnbv.flight.fly.FlyParams` of this section."""
        from leafnbv.flight.fly import FlyParams

        return FlyParams(max_tracking_error=self.max_tracking_error or None)


VIEW_MARGIN = 0.01
"""Metres added to the vehicle's body radius when clearances come from the vehicle."""


@dataclass(frozen=True)
class RoutingSection:
    clearance: Annotated[float, Range(ge=0, le=1)] = 0.0
    """Metres between the vehicle centre and any plant point while travelling; 0 = from the vehicle:
    its body radius (the collision box's horizontal half-diagonal) + 0.01 m."""
    view_clearance: Annotated[float, Range(ge=0, le=1)] = 0.0
    """Candidate views whose body position (centre) is closer than this to the plant are not flown to;
    0 = from the vehicle: views where its collision box, level at the view's heading, comes within
    0.01 m of the plant."""
    obstacle: Literal["truth", "model"] = "truth"
    """What routing and the view clearance keep away from: "truth" (the true plant and scene, as the vehicle's
    own obstacle sensing would) or "model" (the planner's model: with a prior, a plant that has grown since
    can be hit).  The same with planner.model = "truth"."""

    def resolved(self, vehicle) -> tuple[float, float]:
        """(clearance, view_clearance), metres, for a vehicle (:class:`~leafnbv.sim.quadrotor.QuadParams`)."""
        own = vehicle.body_radius + VIEW_MARGIN
        return self.clearance or own, self.view_clearance or own


@dataclass(frozen=True)
class PadSection:
    """The home pad: a mission starts landed on it, takes off to s1, flies the tour and lands back on it."""

    azimuth_offset_deg: Annotated[float, Range(ge=-180, le=180)] = 0.0
    """Degrees about the plant's axis from s1's azimuth (0: straight out from s1, on the aisle side)."""
    outside: Annotated[float, Range(ge=0, le=5)] = 0.10
    """Metres between the candidate cylinder and the edge of the landed body (the pad's centre is this plus
    the vehicle's body radius outside the cylinder)."""
    charge: bool = False
    """Charge the take-off and landing to the budget too (the paper charges the closed tour only)."""


@dataclass(frozen=True)
class BatterySection:
    """The battery (model and sources in ``sim/battery.py``), its failsafe (``flight/battery.py``) and what
    planning costs it."""

    capacity_mah: Annotated[float, Range(ge=0, le=100000, why="mAh; 0 = the vehicle preset's sourced pack")] = 0.0
    initial_soc: Annotated[float, Range(gt=0, le=1, why="state of charge at take-off, 0-1")] = 1.0
    low_soc: Annotated[float, Range(ge=0, le=1, why="PX4 BAT_LOW_THR, 0-1")] = 0.15
    """At or below this remaining charge the low failsafe acts (``low_action``)."""
    critical_soc: Annotated[float, Range(ge=0, le=1, why="PX4 BAT_CRIT_THR, 0-1")] = 0.07
    low_volt: Annotated[float, Range(ge=0, le=60, why="volts; ArduPilot BATT_LOW_VOLT, 0 = off")] = 0.0
    critical_volt: Annotated[float, Range(ge=0, le=60, why="volts; ArduPilot BATT_CRT_VOLT, 0 = off")] = 0.0
    low_timer: Annotated[float, Range(ge=0, le=120, why="seconds; ArduPilot BATT_LOW_TIMER")] = 10.0
    low_action: Literal["none", "land", "rtl"] = "rtl"
    """ArduPilot BATT_FS_LOW_ACT 0 / 1 / 2.  In a mission both land and rtl fly home to the pad (landing on a
    plant is not a landing); ``mavlink serve`` switches to the flavour's LAND or RTL mode."""
    critical_action: Literal["none", "land", "rtl"] = "land"
    think_factor: Annotated[float, Range(ge=0, le=100, why="companion-computer seconds per second here; 0 = free")] = 3.0
    """Each planning step's wall time here times this is hovered: an ESTIMATE of how much slower the
    vehicle's companion computer (an embedded ARM board) runs the planner than this machine."""

    def __post_init__(self):
        if self.critical_soc > self.low_soc:
            raise ValueError(f"critical_soc ({self.critical_soc}) must not be above low_soc ({self.low_soc})")

    def failsafe(self):
        """The :class:`~leafnbv.flight.battery.FailsafeParams` of this section."""
        from leafnbv.flight.battery import FailsafeParams

        return FailsafeParams(self.low_soc, self.critical_soc, self.low_volt, self.critical_volt, self.low_timer,
                              self.low_action, self.critical_action)

    def model(self, vehicle):
        """The :class:`~leafnbv.sim.battery.EnergyModel` of ``vehicle`` (QuadParams) with this capacity."""
        from leafnbv.sim.battery import energy_model

        return energy_model(vehicle, self.capacity_mah / 1000.0)

    def monitor(self, vehicle):
        """A fresh :class:`~leafnbv.flight.battery.BatteryMonitor` at ``initial_soc``."""
        from leafnbv.flight.battery import BatteryMonitor
        from leafnbv.sim.battery import Charge

        return BatteryMonitor(self.model(vehicle), self.failsafe(), Charge(soc=self.initial_soc))


@dataclass(frozen=True)
class SceneSection:
    """What of the scan besides the plant is in the world."""

    background: bool = False
    """Background points (class 6) become bodies too (pot, supports and other objects, class 7, always do)."""
    row: Annotated[int, Range(ge=0, le=50, why="plants in the row; 0 = the one [plant]")] = 0
    """Plants in a row along +x (generated from [plant]'s cultivar, stage and seed, varied by ``row_cultivars``,
    ``row_stages`` and seed + k), one pad at the row's head; scanned in turn on one battery
    (:mod:`~leafnbv.scenarios.mission.row`).  Needs an energy budget: ``planner.budget = "energy:WH"``."""
    row_spacing: Annotated[float, Range(ge=0.3, le=20, why="metres between plant centres")] = 1.0
    row_stages: tuple[Stage, ...] = ()
    """Stages of the row's plants, cycled (empty: [plant] stage for every plant)."""
    row_cultivars: tuple[Cultivar, ...] = ()
    """Cultivars, cycled (empty: [plant] cultivar)."""
    row_share: Literal["even", "by_size"] = "even"
    """How what is left of the energy budget is shared among the plants still to scan: "even" (equal shares)
    or "by_size" (in proportion to their leaf points)."""


@dataclass(frozen=True)
class OutputSection:
    rrd: bool = True
    figure: bool = True
    meshes: bool = True
    """Per-leaf meshes of the reconstruction."""


@dataclass(frozen=True)
class MavlinkSection:
    """How ``leafnbv mavlink serve`` / ``export`` / ``dry-run`` present the scan to MAVLink ground stations."""

    home_lat: Annotated[float, Range(ge=-90, le=90, why="degrees")] = 52.2385
    """Latitude of the world origin (the plant's base), degrees."""
    home_lon: Annotated[float, Range(ge=-180, le=180, why="degrees")] = -0.5683
    home_alt: Annotated[float, Range(ge=-430, le=9000, why="metres above mean sea level, Dead Sea to Everest")] = 30.0
    flavour: Literal["ardupilot", "px4"] = "ardupilot"
    """Which autopilot the simulated vehicle announces itself as (HEARTBEAT, modes, item 0 as home)."""
    system_id: Annotated[int, Range(ge=1, le=250, why="MAVLink system id; 251-255 are ground stations by custom")] = 1
    heartbeat_hz: Annotated[float, Range(gt=0, le=10)] = 1.0
    status_hz: Annotated[float, Range(gt=0, le=50)] = 2.0
    """SYS_STATUS, GPS_RAW_INT, EXTENDED_SYS_STATE, MISSION_CURRENT per second."""
    position_hz: Annotated[float, Range(gt=0, le=100)] = 10.0
    """GLOBAL_POSITION_INT and LOCAL_POSITION_NED per second."""
    attitude_hz: Annotated[float, Range(gt=0, le=100)] = 10.0
    geofence_margin: Annotated[float, Range(ge=0.05, le=10, why="metres")] = 0.3
    """The fence is the cylinder around the plant holding every candidate view, home and the RTL
    altitude, widened by this margin; targets outside it are refused."""
    rtl_clearance: Annotated[float, Range(ge=0, le=2, why="metres")] = 0.1
    """RTL climbs to this far above the plant's top (plus the routing clearance) before flying home."""
