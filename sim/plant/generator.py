"""Procedural strawberry plants at the 14 LAST-Straw growth stages.

The real dataset cannot be downloaded here, so this module builds plants that
later code cannot tell from real scans: a labelled cloud in the dataset's
classes, about one point per square millimetre on leaf surfaces, sizes that
match the dataset's published leaf counts and areas (:mod:`sim.stages`).

A plant stands in one of three settings (:class:`GenParams`.setting): in a
pot on a table (``pot``, the dataset's), on a bare table (``table``), or
in a field with its crown on the soil (``field``).  The crown (class 5) sits on the soil, one
petiole (class 2) per leaf rising from it, each ending in a trifoliate leaf
(class 1: three serrated, cupped, midrib-folded leaflets sharing one
instance id), emergent leaves (class 9) folded upright at the centre, and from
mid-season flowers (4) and berries (3) on their own stalks (2).  Leaf count,
leaf size, petiole length and spread grow with stage, and so does inter-leaf
occlusion.  World frame: metres, z up, the plant's axis on the z axis, the
table (or the soil) at z = 0.  The same (cultivar, stage, seed, params) gives
the same cloud, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from leafnbv.sim.plant import organs
from leafnbv.sim.plant.cloud import BERRY, CROWN, EMERGENT_LEAF, FLOWER, LEAF, OTHER, STEM, TABLE, PlantCloud
from leafnbv.sim.plant.stages import StageSpec, stage_spec


@dataclass(frozen=True)
class CultivarShape:
    """Morphology of a cultivar preset; lengths in metres, angles in degrees."""

    petiole_len: tuple[float, float]
    """Petiole length at stage 1 and stage 14."""
    aspect: float
    """Leaflet width / length."""
    elev_young: float = 72.0
    """Petiole elevation above horizontal of the youngest leaf."""
    elev_old: tuple[float, float] = (48.0, 28.0)
    """Elevation of the oldest leaf at stage 1 and stage 14 (plants spread as they grow)."""
    lateral_yaw: float = 62.0
    """Angle between the terminal and each lateral leaflet."""
    fold: float = 14.0
    """Midrib fold angle of each leaflet half."""
    n_teeth: int = 11


CULTIVARS = {
    "A": CultivarShape(petiole_len=(0.11, 0.22), aspect=0.82),
    "B": CultivarShape(petiole_len=(0.09, 0.19), aspect=0.78, elev_young=75.0, n_teeth=13),
}


GROUND_CLEARANCE = 0.003
"""Metres above the table or soil (z = 0) below which no plant point lies: a drooping leaf rests on it."""


@dataclass(frozen=True)
class GenParams:
    """Sampling and scene parameters of the generator."""

    leaf_spacing: float = 0.001
    """Mean distance between points on leaves and stems, metres (LAST-Straw-like density)."""
    other_spacing: float = 0.002
    """Point spacing on pot and table, metres."""
    noise: float = 0.0002
    """Scanner range noise, standard deviation along the surface normal, metres."""
    setting: Literal["pot", "table", "field"] = "pot"
    """Where the plant stands: "pot" in a pot on a table (the dataset's), "table" its crown on a bare table,
    "field" its crown on the soil (soil points labelled as the support surface, class 8)."""
    pot_radius: float = 0.07
    pot_height: float = 0.12
    table_radius: float = 0.16
    """Radius of the scanned table patch around the pot; 0 leaves the table out."""
    soil_radius: float = 0.30
    """Radius of the scanned soil patch of a field plant, metres."""

    @staticmethod
    def scan_density(setting: str = "pot") -> "GenParams":
        """Spacings for about the dataset's 1.2 M points a scan (table and background included, FACTS.md):
        0.5 mm on the plant, 1 mm on a 0.3 m table or soil patch (the scanner's best is 0.2 mm)."""
        return GenParams(leaf_spacing=0.0005, other_spacing=0.001, table_radius=0.30, soil_radius=0.30, setting=setting)

    def __post_init__(self):
        if self.setting not in ("pot", "table", "field"):
            raise ValueError(f"setting must be 'pot', 'table' or 'field', got {self.setting!r}")
        if not (self.leaf_spacing > 0 and self.other_spacing > 0 and self.noise >= 0):
            raise ValueError("spacings must be > 0 and noise >= 0")


@dataclass(frozen=True)
class GeneratedPlant:
    """A generated plant and what it was built to match."""

    cloud: PlantCloud
    spec: StageSpec
    seed: int
    leaf_area_m2: np.ndarray = field(repr=False)
    """(L,) float64 m^2, one-sided area of each leaf's surface, aligned with ``cloud.leaf_keys``."""

    @property
    def total_leaf_area_m2(self) -> float:
        """Area of the class-1 leaves (emergent leaves excluded, as in the dataset's figures)."""
        is_leaf = self.cloud.leaf_keys[:, 0] == LEAF
        return float(self.leaf_area_m2[is_leaf].sum())


class _Builder:
    """Accumulates sampled organs; used only inside :func:`generate_plant`."""

    def __init__(self, rng: np.random.Generator, params: GenParams):
        self.rng, self.params = rng, params
        self.parts: list[tuple[np.ndarray, int, int, np.ndarray]] = []
        self.floor = -np.inf
        """Metres: points added from now on are lifted to at least this height."""

    def add(self, mesh: organs.Mesh, cls: int, inst: int, colour, spacing: float | None = None, jitter: float = 10.0):
        spacing = spacing or self.params.leaf_spacing
        pts = organs.sample_surface(mesh, spacing, self.rng, self.params.noise)
        pts[:, 2] = np.maximum(pts[:, 2], self.floor)
        base = np.asarray(colour, np.float64)
        shade = base + self.rng.normal(0.0, jitter, size=3)
        rgb = np.clip(shade + self.rng.normal(0.0, jitter / 2, size=(len(pts), 3)), 0, 255)
        self.parts.append((pts, cls, inst, rgb))

    def cloud(self, name: str, source: str) -> PlantCloud:
        pts = np.concatenate([p[0] for p in self.parts])
        cls = np.concatenate([np.full(len(p[0]), p[1]) for p in self.parts])
        inst = np.concatenate([np.full(len(p[0]), p[2]) for p in self.parts])
        rgb = np.concatenate([p[3] for p in self.parts]).round().astype(np.uint8)
        return PlantCloud(pts, rgb, cls, inst, name=name, source=source)


def _leaf_areas(spec: StageSpec, rng: np.random.Generator) -> np.ndarray:
    """(n_leaves,) m^2: split the stage's total leaf area, the largest leaf as published."""
    n = spec.n_leaves
    w = 0.55 + 0.45 * rng.random(n)
    total = spec.leaf_area_m2
    big = spec.largest_leaf_m2
    if big is not None and n > 1 and total / n < big < 0.6 * total:
        k = int(rng.integers(n))
        rest = np.delete(w, k)
        areas = np.insert(rest / rest.sum() * (total - big), k, big)
        # the others must stay below the largest
        return np.minimum(areas, big)
    return w / w.sum() * total


def _petiole_path(base: np.ndarray, azim: float, elev: float, length: float, droop: float) -> np.ndarray:
    """(24, 3) metres: a stalk from ``base`` leaving at ``elev`` radians, arching by ``droop`` x length."""
    d = np.array([np.cos(azim) * np.cos(elev), np.sin(azim) * np.cos(elev), np.sin(elev)])
    p0 = base
    p1 = base + d * length * 0.55 + np.array([0, 0, 0.15 * length])
    p2 = base + d * length + np.array([0, 0, -droop * length])
    s = np.linspace(0, 1, 24)[:, None]
    return (1 - s) ** 2 * p0 + 2 * s * (1 - s) * p1 + s**2 * p2


def _trifoliate(area: float, shape: CultivarShape, tip: np.ndarray, azim: float, pitch_deg: float,
                rng: np.random.Generator, fold: float, emergent: bool = False) -> organs.Mesh:
    """Three leaflets of total one-sided ``area`` m^2 at petiole ``tip``, world frame."""
    verts, tris, off = [], [], 0
    fractions = (0.38, 0.31, 0.31)
    yaws = (0.0, shape.lateral_yaw + rng.normal(0, 5), -shape.lateral_yaw + rng.normal(0, 5))
    for frac, dyaw in zip(fractions, yaws):
        unit = organs.leaflet(
            1.0, shape.aspect * rng.uniform(0.92, 1.08), fold_deg=fold + rng.normal(0, 3),
            cup=rng.uniform(0.03, 0.08), bend=rng.uniform(-0.12, 0.02),
            n_teeth=shape.n_teeth, tooth_depth=0.0 if emergent else 0.07,
        )
        k = np.sqrt(area * frac / organs.mesh_area(unit))
        yaw = azim + np.radians(dyaw)
        roll = np.radians(np.sign(dyaw) * rng.uniform(0, 12))
        pitch = -np.radians(pitch_deg + rng.normal(0, 6) - (4 if dyaw else 0))
        rot = organs.rotation_zyx(yaw, pitch, roll)
        stalk = rot @ np.array([0.004 if dyaw else 0.007, 0, 0])
        v, f = organs.transform(organs.scale(unit, k), rot, tip + stalk)
        verts.append(v)
        tris.append(f + off)
        off += len(v)
    return np.concatenate(verts), np.concatenate(tris)


def _scene(b: _Builder, params: GenParams) -> float:
    """Add what the plant stands on; returns the height of the soil surface the crown sits on, metres."""
    sp = params.other_spacing
    if params.setting == "field":
        # soil: a rough patch at z = 0 (a few mm of relief), the surface the plant stands on
        soil = organs.disc(params.soil_radius, nu=24, nv=96)
        v = soil[0].copy()
        v[:, 2] += 0.002 * np.sin(23 * v[:, 0]) * np.cos(19 * v[:, 1])
        b.add((v, soil[1]), TABLE, 0, (92, 70, 48), sp, 8)
        return 0.0
    if params.table_radius > 0:
        b.add(organs.disc(params.table_radius), TABLE, 0, (150, 150, 148), sp, 4)
    if params.setting == "table":
        return 0.0
    ph = params.pot_height
    wall = np.array([[0, 0, 0.0], [0, 0, ph]])
    b.add(organs.tube(np.linspace(wall[0], wall[1], 6), params.pot_radius, 48), OTHER, 0, (35, 35, 38), sp, 4)
    b.add(organs.transform(organs.disc(params.pot_radius * 0.97), np.eye(3), [0, 0, ph - 0.005]), OTHER, 1, (70, 50, 35), sp, 6)
    return ph


def generate_plant(cultivar: str, stage: int, seed: int = 0, params: GenParams = GenParams()) -> GeneratedPlant:
    """Build a labelled strawberry plant like LAST-Straw scan (cultivar, stage).

    Args:
        cultivar: "A" (like plant A2: fewer, larger leaves) or "B" (like B1).
        stage: growth stage 1..14.
        seed: random seed; with the other arguments it fixes every number.
    """
    spec = stage_spec(cultivar, stage)
    shape = CULTIVARS[spec.cultivar]
    rng = np.random.default_rng([int(seed), ord(spec.cultivar), spec.stage])
    g = (spec.stage - 1) / 13.0
    b = _Builder(rng, params)
    soil_z = _scene(b, params)
    b.floor = GROUND_CLEARANCE  # organs that would droop into the table or the soil rest on it instead
    crown_r = 0.012 + 0.012 * g
    crown_c = np.array([0, 0, soil_z + 0.006])
    b.add(organs.transform(organs.ellipsoid((crown_r, crown_r, 0.012)), np.eye(3), crown_c), CROWN, 0, (110, 80, 50))

    stem_id = 0
    base_z = crown_c + np.array([0, 0, 0.008])
    areas = _leaf_areas(spec, rng)
    n = spec.n_leaves
    az0 = rng.uniform(0, 2 * np.pi)
    elev_old = np.interp(g, [0, 1], shape.elev_old)
    plen = np.interp(g, [0, 1], shape.petiole_len)
    leaf_area = {}
    for i in range(n):  # i = 0 is the oldest, outermost leaf
        age = 1.0 - i / max(n - 1, 1)
        azim = az0 + i * np.radians(137.5) + rng.normal(0, 0.12)
        elev = np.radians(np.interp(age, [0, 1], [shape.elev_young, elev_old]) + rng.normal(0, 7))
        length = plen * rng.uniform(0.75, 1.15) * (0.8 + 0.2 * age)
        base = base_z + 0.6 * crown_r * np.array([np.cos(azim), np.sin(azim), 0])
        path = _petiole_path(base, azim, elev, length, droop=0.05 + 0.1 * age)
        b.add(organs.tube(path, 0.0016), STEM, stem_id, (95, 135, 60))
        stem_id += 1
        pitch = np.interp(age, [0, 1], [25.0, -12.0])
        mesh = _trifoliate(areas[i], shape, path[-1], azim, pitch, rng, fold=shape.fold)
        b.add(mesh, LEAF, i, (55, 115, 35), jitter=12)
        leaf_area[(LEAF, i)] = organs.mesh_area(mesh)

    for j in range(spec.n_emergent):
        azim = rng.uniform(0, 2 * np.pi)
        length = rng.uniform(0.03, 0.05) * (1 + g)
        path = _petiole_path(base_z, azim, np.radians(rng.uniform(78, 86)), length, droop=0.0)
        b.add(organs.tube(path, 0.0012), STEM, stem_id, (120, 160, 70))
        stem_id += 1
        mesh = _trifoliate(rng.uniform(8e-4, 2e-3) * (1 + g), shape, path[-1], azim, 55.0, rng, fold=55.0, emergent=True)
        b.add(mesh, EMERGENT_LEAF, j, (110, 170, 60), jitter=8)
        leaf_area[(EMERGENT_LEAF, j)] = organs.mesh_area(mesh)

    for kind, count in ((FLOWER, spec.n_flowers), (BERRY, spec.n_berries)):
        for j in range(count):
            azim = rng.uniform(0, 2 * np.pi)
            length = plen * rng.uniform(0.5, 0.85)
            droop = 0.25 if kind == BERRY else 0.05
            path = _petiole_path(base_z, azim, np.radians(rng.uniform(25, 50)), length, droop=droop)
            b.add(organs.tube(path, 0.0011), STEM, stem_id, (100, 140, 65))
            stem_id += 1
            tip = path[-1]
            if kind == FLOWER:
                rot = organs.rotation_zyx(azim, -np.radians(rng.uniform(20, 50)))
                b.add(organs.transform(organs.flower(rng.uniform(0.008, 0.011)), rot, tip), FLOWER, j, (240, 238, 225), jitter=5)
            else:
                ripe = rng.random() < 0.6
                mesh = organs.transform(organs.berry(rng.uniform(0.02, 0.032), rng.uniform(0.01, 0.014)), np.eye(3), tip)
                b.add(mesh, BERRY, j, (200, 35, 35) if ripe else (175, 195, 95), jitter=10)

    source = f"leafnbv generator cultivar={spec.cultivar} stage={spec.stage} seed={seed} setting={params.setting}"
    cloud = b.cloud(spec.name, source)
    areas_aligned = np.array([leaf_area[(int(c), int(k))] for c, k in cloud.leaf_keys])
    return GeneratedPlant(cloud=cloud, spec=spec, seed=int(seed), leaf_area_m2=areas_aligned)
