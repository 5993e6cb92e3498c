"""Candidate viewpoints on a quarter cylinder around the plant, tour costs and budgets.

Camera poses use the optical frame convention of OpenCV and Rerun (RDF):
camera x right, y down, z forward along the viewing direction.  A pose is
``cam_to_world``: position (3,) metres world and quaternion (4,) [x, y, z, w]
rotating camera-frame vectors into the world frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
from scipy.spatial.transform import Rotation

from leafnbv.errors import LeafnbvError

BudgetName = Literal["B1", "B2", "B3"]
"""The paper's travel budgets (:func:`budgets`)."""
BUDGET_NAMES: tuple[str, ...] = get_args(BudgetName)


@dataclass(frozen=True, eq=False)
class View:
    """One candidate camera pose."""

    index: int
    """Position in the candidate list (0-based)."""
    position: np.ndarray
    """(3,) float64 metres, world: the camera centre."""
    quat_xyzw: np.ndarray
    """(4,) float64 unit quaternion [x, y, z, w], camera (RDF) to world."""
    azimuth: float
    """Radians about the cylinder axis, from world +x."""
    column: int
    row: int

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) float64 camera-to-world rotation; its third column is the viewing direction."""
        return quat_to_matrix(self.quat_xyzw)

    @property
    def forward(self) -> np.ndarray:
        """(3,) unit viewing direction, world."""
        return self.rotation[:, 2]

    def cam_to_world(self) -> np.ndarray:
        """(4, 4) float64 homogeneous camera-to-world transform."""
        t = np.eye(4)
        t[:3, :3] = self.rotation
        t[:3, 3] = self.position
        return t


class ViewsError(LeafnbvError, ValueError):
    """No candidate view can be placed (the plant is below the lowest height a vehicle may fly, ...)."""


MIN_ALTITUDE = 0.10
"""Metres, default lowest height of a candidate view above the ground or table: sized for the default
vehicle (the D405-carrying Hummingbird-class quadrotor, rotor radius 0.10 m, collision half height 0.04 m):
its rotor plane one rotor radius above the surface, where ground effect adds about 7 % thrust and falls off
fast above (Cheeseman and Bennett 1955: T_IGE / T_OGE = 1 / (1 - (R / 4z)^2)), its body 6 cm clear."""
MAX_VIEWS = 200
"""Candidates at the most: the receding horizon scores up to M^w sequences a step (M = 200, w = 3: 8 M)."""


@dataclass(frozen=True)
class CylinderParams:
    """The candidate set; defaults are the paper's (Sec. VI)."""

    arc_deg: tuple[float, float] = (0.0, 90.0)
    """Azimuth range, degrees, both ends included."""
    n_columns: int = 3
    """Azimuth columns."""
    n_rows: int = 8
    """Elevation rows, spanning the plant's Z range bottom to top."""
    radius_factor: float = 0.6
    """Cylinder radius = this x the larger XY extent of the plant's box."""
    standoff: float = 0.0
    """Extra radius added, metres."""
    look_at: Literal["centre", "horizontal"] = "centre"
    """"centre": every camera faces the box centre; "horizontal": cameras look level at the axis."""
    start: tuple[int, int] = (0, 0)
    """(column, row) of the start view s1, the row counted among the rows that remain.  Default: the first
    column's lowest row, the corner of the sector a UAV reaches first from the field aisle."""
    min_altitude: float = MIN_ALTITUDE
    """Metres: candidate views stay at least this high above the ground or table, where a vehicle's body and
    its rotor wash clear the surface (the default is sized for the default vehicle; see scenarios' [views])."""
    low_rows: Literal["lift", "drop"] = "lift"
    """Rows that would lie below ``ground + min_altitude``: "lift" spreads the rows from there to the plant's
    top; "drop" leaves them out."""

    def __post_init__(self):
        if self.n_columns < 1 or self.n_rows < 1:
            raise ValueError(f"n_columns and n_rows must be >= 1, got {self.n_columns} x {self.n_rows}")
        if self.n_columns * self.n_rows > MAX_VIEWS:
            raise ValueError(f"n_columns x n_rows = {self.n_columns * self.n_rows} candidate views; at most {MAX_VIEWS} "
                             "(the receding horizon scores up to M^w sequences at every step)")
        lo, hi = self.arc_deg
        if not (np.isfinite(lo) and np.isfinite(hi) and 0 <= hi - lo <= 360):
            raise ValueError(f"arc_deg must be [start, end] degrees with 0 <= end - start <= 360, got {list(self.arc_deg)}")
        if self.n_columns > 1 and (hi - lo) % 360 == 0:  # both ends are included: the first and last column coincide
            raise ValueError(f"arc_deg {list(self.arc_deg)}: its ends are the same azimuth: the {self.n_columns} columns "
                             f"would repeat views (use n_columns = 1, or an arc that ends elsewhere: n columns round "
                             f"the full circle are [0, 360 - 360/n])")
        if not 0 < self.radius_factor <= 10:
            raise ValueError(f"radius_factor must be in (0, 10] (times the plant's XY extent), got {self.radius_factor}")
        if not 0 <= self.standoff <= 10:
            raise ValueError(f"standoff must be in [0, 10] metres, got {self.standoff}")
        if not 0 <= self.min_altitude <= 5:
            raise ValueError(f"min_altitude must be in [0, 5] metres, got {self.min_altitude}")
        if self.low_rows not in ("lift", "drop"):
            raise ValueError(f"low_rows must be 'lift' or 'drop', got {self.low_rows!r}")
        if self.look_at not in ("centre", "horizontal"):
            raise ValueError(f"look_at must be 'centre' or 'horizontal', got {self.look_at!r}")
        c, r = self.start
        if not (0 <= c < self.n_columns and 0 <= r < self.n_rows):
            raise ValueError(f"start {list(self.start)} outside the {self.n_columns} x {self.n_rows} grid of (column, row)")


@dataclass(frozen=True, eq=False)
class CandidateSet:
    """The candidate views of one plant and the geometry they came from."""

    views: tuple[View, ...]
    centre: np.ndarray
    """(3,) metres: the plant box centre the views face."""
    radius: float
    """Cylinder radius, metres."""
    start: int
    """Index of s1."""
    params: CylinderParams

    @property
    def positions(self) -> np.ndarray:
        """(M, 3) float64 metres, world."""
        return np.array([v.position for v in self.views])

    def __len__(self) -> int:
        return len(self.views)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(3, 3) rotation of a unit quaternion [x, y, z, w] (scipy's scalar-last order, as pybullet's)."""
    return Rotation.from_quat(np.asarray(q, dtype=np.float64)).as_matrix()


def matrix_to_quat(r: np.ndarray) -> np.ndarray:
    """(4,) unit quaternion [x, y, z, w] with w >= 0 of a (3, 3) rotation."""
    q = Rotation.from_matrix(np.asarray(r, dtype=np.float64)).as_quat()
    return q if q[3] >= 0 else -q


def look_at_rotation(position: np.ndarray, target: np.ndarray, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """(3, 3) camera-to-world rotation (RDF) of a camera at ``position`` facing ``target``."""
    fwd = np.asarray(target, float) - np.asarray(position, float)
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, up)
    if np.linalg.norm(right) < 1e-9:  # looking straight up or down
        right = np.cross(fwd, [1.0, 0.0, 0.0])
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    return np.stack([right, down, fwd], axis=1)


def quarter_cylinder(bounds_lo: np.ndarray, bounds_hi: np.ndarray, params: CylinderParams = CylinderParams(),
                     ground_z: float | None = None) -> CandidateSet:
    """Candidate views facing the plant from a cylinder sector.

    Args:
        bounds_lo, bounds_hi: (3,) metres, the plant's axis-aligned box (plant
            classes; the table is not part of the plant).
        ground_z: metres, the height of the ground or table the plant stands on; rows below
            ``ground_z + params.min_altitude`` are lifted or dropped (``params.low_rows``).  None: the
            paper's rows over the plant's whole Z range.

    Views are ordered column-major: ``index = column * rows + row``, column 0
    at the first azimuth, row 0 the lowest row kept.

    Raises:
        ViewsError: no candidate is reachable (the plant's top is below the lowest height allowed).
    """
    lo, hi = np.asarray(bounds_lo, float), np.asarray(bounds_hi, float)
    centre = 0.5 * (lo + hi)
    radius = params.radius_factor * max(hi[0] - lo[0], hi[1] - lo[1]) + params.standoff
    if radius <= 0:
        raise ViewsError("the plant's box has no XY extent: cannot place a cylinder around it")
    zs = _rows(lo[2], hi[2], params, ground_z)
    if params.start[1] >= len(zs):
        raise ViewsError(f"views.start row {params.start[1]} but only {len(zs)} row(s) remain above ground "
                         f"+ min_altitude")
    az = np.radians(np.linspace(params.arc_deg[0], params.arc_deg[1], params.n_columns))
    views = []
    for c, a in enumerate(az):
        for r, z in enumerate(zs):
            pos = np.array([centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a), z])
            target = centre if params.look_at == "centre" else np.array([centre[0], centre[1], z])
            rot = look_at_rotation(pos, target)
            views.append(View(len(views), pos, matrix_to_quat(rot), float(a), c, r))
    start = params.start[0] * len(zs) + params.start[1]
    return CandidateSet(tuple(views), centre, float(radius), start, params)


def _rows(z_lo: float, z_hi: float, params: CylinderParams, ground_z: float | None) -> np.ndarray:
    """Heights of the candidate rows, metres: the paper's spread over [z_lo, z_hi], then the floor applied."""
    if params.n_rows == 1:
        zs = np.array([0.5 * (z_lo + z_hi)])
    else:
        zs = np.linspace(z_lo, z_hi, params.n_rows)
    if ground_z is None:
        return zs
    floor = ground_z + params.min_altitude
    if z_hi < floor - 1e-9:
        raise ViewsError(f"no candidate view is reachable: the plant's top ({z_hi:.3f} m) is below the ground "
                         f"({ground_z:.3f} m) + views.min_altitude ({params.min_altitude:.3f} m)")
    if params.low_rows == "drop":
        kept = zs[zs >= floor - 1e-9]
        if len(kept) == 0:  # pragma: no cover - z_hi >= floor keeps the top row
            raise ViewsError("no candidate row lies above ground + views.min_altitude")
        return kept
    if z_lo >= floor:
        return zs
    return np.linspace(floor, z_hi, params.n_rows) if params.n_rows > 1 else np.array([max(floor, zs[0])])


def distance_matrix(positions: np.ndarray) -> np.ndarray:
    """(M, M) float64 metres: Euclidean distances between view positions."""
    p = np.asarray(positions, float)
    return np.linalg.norm(p[:, None, :] - p[None, :, :], axis=-1)


def tour_cost(dist: np.ndarray, sequence) -> float:
    """Closed tour length, metres: s1 -> ... -> s_k -> s1 (the paper's Cost(S))."""
    seq = list(sequence)
    if len(seq) < 2:
        return 0.0
    legs = sum(dist[a, b] for a, b in zip(seq[:-1], seq[1:]))
    return float(legs + dist[seq[-1], seq[0]])


def budgets(radius: float) -> dict[str, float]:
    """The paper's budgets: B1 = circumference at the cylinder radius, B2 = 2 B1, B3 = 3 B1 (metres)."""
    b1 = 2.0 * np.pi * radius
    return {"B1": b1, "B2": 2 * b1, "B3": 3 * b1}
