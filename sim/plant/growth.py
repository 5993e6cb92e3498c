"""The life of one generated plant over the 14 scan dates: which organ exists when, and how big it is.

A seed is one plant.  :func:`plant_life` schedules every organ it ever has,
each under one instance id for its whole life, so that the organ counts at
every stage are exactly those of :mod:`~leafnbv.sim.plant.stages`:

* a leaf may emerge at the crown as an emergent leaf (class 9), unfolds into
  a trifoliate leaf (class 1, same id), grows to its mature size over a few
  stages, spreads (its petiole lowers) as it ages, and senesces: old leaves
  first, at the latest :data:`LEAF_LIFE` stages after unfolding, earlier when
  the published count drops or when the leaves would hold clearly more area
  than the stage's figure (:data:`TURNOVER`: an old leaf goes, a young one
  comes).  Leaves that emerged and unfolded between two scans appear
  directly as young class-1 leaves;
* a flower (class 4) sets fruit and becomes a berry (class 3, same id) after
  :data:`FLOWER_STAGES`; berries are picked after :data:`BERRY_STAGES`;
  flowers that do not set wither.

Each leaf's mature area is fitted (bounded least squares around a per-leaf
random draw) so that the class-1 leaf area at every stage is close to the
published or interpolated total; the small remaining misfit is a per-stage
factor applied by the generator.  Everything is a pure function of
(cultivar, seed): the same plant whatever was computed before.  Angles in
degrees, lengths in metres, areas in m^2.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from leafnbv.sim.plant.stages import N_STAGES, stage_spec

LEAF_LIFE = 10
"""Stages (about 60 days at the dataset's ~6-day scan interval) a leaf lives after unfolding at the latest.
A guess: strawberry leaves are commonly said to live 1-3 months; the published counts force earlier losses."""
EMERGENT_STAGES = 2
"""Stages at most a leaf stays emergent (folded at the crown) before it unfolds (a guess: about a week or two)."""
FLOWER_STAGES = 1
"""Stages from an open flower to a set fruit (petals last a few days: a guess at one scan interval)."""
BERRY_STAGES = 5
"""Stages from fruit set to picking (about 30 days from anthesis to a ripe berry: a guess at 5 intervals)."""
EXPANSION = (0.35, 0.70, 0.92, 1.0)
"""Fraction of its mature area a leaf has 0, 1, 2 and >= 3 stages after unfolding (a guess: two weeks to expand)."""
EMERGENT_AREA = 0.06
"""Area of an emergent (folded) leaf as a fraction of the leaf's mature area, per stage it has been emergent."""
TURNOVER = 1.1
"""Leaves turn over (oldest out, a young one in) while their expected area exceeds the stage's figure by this."""
SIZE_SPREAD = 0.45
"""Half-width of the uniform per-leaf factor on the expected mature area (leaves of one plant differ ~2x)."""


@dataclass(frozen=True)
class LeafLife:
    """One leaf over its life; stages are 1..14 (``born`` and ``unfolds`` may be < 1: before the first scan)."""

    id: int
    """Instance id, for life: the class-9 id while emergent and the class-1 id after."""
    born: int
    """First stage it exists (as emergent leaf if ``born < unfolds``)."""
    unfolds: int
    """First stage as a class-1 leaf."""
    dies: int
    """Last stage it exists (> 14: alive at the last scan)."""
    order: int
    """Position in the plant's phyllotaxis: the k-th leaf ever made sits 137.5 k degrees round."""
    mature_area: float
    """One-sided area when fully expanded, m^2."""

    def exists(self, stage: int) -> bool:
        return self.born <= stage <= self.dies

    def is_leaf(self, stage: int) -> bool:
        """Class 1 (unfolded) at ``stage``."""
        return self.unfolds <= stage <= self.dies

    def age(self, stage: int) -> int:
        """Stages since unfolding (negative while emergent)."""
        return stage - self.unfolds

    def area(self, stage: int) -> float:
        """Area before the generator's per-stage correction, m^2 (emergent leaves: their folded size)."""
        a = self.age(stage)
        if a < 0:
            return self.mature_area * EMERGENT_AREA * (1 + stage - self.born)
        return self.mature_area * EXPANSION[min(a, len(EXPANSION) - 1)]


@dataclass(frozen=True)
class TrussLife:
    """One flower and the berry it becomes (``sets`` > ``dies``: it never sets), or a berry seen only as one."""

    id: int
    """Instance id, for life: the class-4 id while a flower and the class-3 id as a berry."""
    opens: int
    """First stage as an open flower (== ``sets`` for a berry that set between two scans)."""
    sets: int
    """First stage as a berry."""
    dies: int
    """Last stage it exists (picked or withered after it)."""

    def kind(self, stage: int) -> str | None:
        """"flower", "berry" or None (not there) at ``stage``."""
        if not self.opens <= stage <= self.dies:
            return None
        return "berry" if stage >= self.sets else "flower"

    def berry_age(self, stage: int) -> int:
        return stage - self.sets


@dataclass(frozen=True)
class PlantLife:
    """Every organ a plant (cultivar, seed) ever has, and the per-stage leaf-area correction."""

    cultivar: str
    seed: int
    leaves: tuple[LeafLife, ...]
    trusses: tuple[TrussLife, ...]
    area_scale: tuple[float, ...]
    """Per stage 1..14, the factor that makes the class-1 leaf area the stage's figure exactly."""

    def leaves_at(self, stage: int) -> list[LeafLife]:
        return [lf for lf in self.leaves if lf.exists(stage)]

    def trusses_at(self, stage: int) -> list[TrussLife]:
        return [t for t in self.trusses if t.kind(stage) is not None]


def _schedule_leaves(cultivar: str):
    """[(id, born, unfolds, dies)] so that stage k has exactly the published class-1 and class-9 counts."""
    specs = [stage_spec(cultivar, k) for k in range(1, N_STAGES + 1)]
    mature_at = _expected_mature(cultivar)
    lives: dict[int, list[int]] = {}  # id -> [born, unfolds, dies]
    first = specs[0]
    # an established plant: its leaves unfolded one a stage before the first scan (oldest = id 0)
    leaves = list(range(first.n_leaves))
    for i in leaves:
        lives[i] = [1 - (first.n_leaves - i), 1 - (first.n_leaves - 1 - i), N_STAGES + 1]
    emergent = list(range(first.n_leaves, first.n_leaves + first.n_emergent))
    for i in emergent:
        lives[i] = [1, N_STAGES + 1, N_STAGES + 1]
    next_id = first.n_leaves + first.n_emergent

    def senesce(ids, k):
        for i in ids:
            lives[i][2] = k - 1
            leaves.remove(i)

    for k in range(2, N_STAGES + 1):
        spec = specs[k - 1]
        senesce([i for i in leaves if k - lives[i][1] >= LEAF_LIFE], k)  # oldest first: ids in unfolding order
        need = spec.n_leaves - len(leaves)
        if need < 0:
            senesce(leaves[:-need], k)
            need = 0
        stale = [i for i in emergent if k - lives[i][0] >= EMERGENT_STAGES]
        n_unfold = min(len(emergent), max(need, len(stale), len(emergent) - spec.n_emergent))
        unfolding, emergent = emergent[:n_unfold], emergent[n_unfold:]
        extra = n_unfold - need  # unfolded beyond the count: as many of the oldest leaves go
        if extra > 0:
            senesce(leaves[:extra], k)
        for i in unfolding:
            lives[i][1] = k
        leaves.extend(unfolding)
        for _ in range(max(0, need - n_unfold)):  # emerged and unfolded between the scans
            lives[next_id] = [k, k, N_STAGES + 1]
            leaves.append(next_id)
            next_id += 1
        for _ in range(spec.n_emergent - len(emergent)):
            lives[next_id] = [k, N_STAGES + 1, N_STAGES + 1]
            emergent.append(next_id)
            next_id += 1
        leaves.sort(key=lambda i: (lives[i][1], i))
        # turnover: where the leaves would hold clearly more area than the stage's figure, the oldest leaf
        # senesces and a young one replaces it (the count stays; the area falls, as from A13 to A14)
        while (len(leaves) > 1 and k - lives[leaves[0]][1] >= len(EXPANSION)
               and _expected_area([lives[i] for i in leaves], k, mature_at) > TURNOVER * spec.leaf_area_m2):
            senesce(leaves[:1], k)
            lives[next_id] = [k, k, N_STAGES + 1]
            leaves.append(next_id)
            next_id += 1
    return [(i, *lives[i]) for i in sorted(lives)]


def _expansion(age: int) -> float:
    return EXPANSION[min(age, len(EXPANSION) - 1)] if age >= 0 else 0.0


def _expected_mature(cultivar: str) -> np.ndarray:
    """(14,) m^2: the mature area expected of a leaf grown at stage k (the stage's mean leaf, a little more)."""
    specs = [stage_spec(cultivar, k) for k in range(1, N_STAGES + 1)]
    return 1.25 * np.array([s.leaf_area_m2 / s.n_leaves for s in specs])


def _expected_area(lives, k: int, mature_at: np.ndarray) -> float:
    """m^2 of class-1 leaves ``[(born, unfolds, dies)]`` at stage ``k`` with their expected mature areas."""
    grown = lambda u: int(np.clip(u + len(EXPANSION) - 1, 1, N_STAGES))
    return float(sum(mature_at[grown(u) - 1] * _expansion(k - u) for _, u, _ in lives))


def _schedule_trusses(cultivar: str) -> list[TrussLife]:
    """Flowers and berries so that stage k has exactly the published counts of each."""
    specs = [stage_spec(cultivar, k) for k in range(1, N_STAGES + 1)]
    lives: dict[int, list[int]] = {}  # id -> [opens, sets, dies]
    flowers = list(range(specs[0].n_flowers))
    berries = list(range(len(flowers), len(flowers) + specs[0].n_berries))
    for i in flowers:
        lives[i] = [1, N_STAGES + 1, N_STAGES + 1]
    for i in berries:
        lives[i] = [1, 1, N_STAGES + 1]
    next_id = len(flowers) + len(berries)

    def end(ids, k, pool):
        for i in ids:
            lives[i][2] = k - 1
            pool.remove(i)

    for k in range(2, N_STAGES + 1):
        spec = specs[k - 1]
        end([i for i in berries if k - lives[i][1] >= BERRY_STAGES], k, berries)  # picked
        due = [i for i in flowers if k - lives[i][0] >= FLOWER_STAGES]
        n_set = len(due)
        short = spec.n_berries - (len(berries) + n_set)
        if short > 0:  # younger flowers set too
            n_set = min(len(flowers), n_set + short)
        elif short < 0:  # fewer set; then more are picked
            n_set = max(0, n_set + short)
        setting, flowers = flowers[:n_set], flowers[n_set:]
        over = len(berries) + n_set - spec.n_berries
        if over > 0:
            end(berries[:over], k, berries)
        for i in setting:
            lives[i][1] = k
        berries.extend(setting)
        for _ in range(spec.n_berries - len(berries)):  # flowered and set between the scans
            lives[next_id] = [k, k, N_STAGES + 1]
            berries.append(next_id)
            next_id += 1
        if len(flowers) > spec.n_flowers:  # the oldest unset flowers wither
            end(flowers[: len(flowers) - spec.n_flowers], k, flowers)
        for _ in range(spec.n_flowers - len(flowers)):
            lives[next_id] = [k, N_STAGES + 1, N_STAGES + 1]
            flowers.append(next_id)
            next_id += 1
    return [TrussLife(i, *lives[i]) for i in sorted(lives)]


def _fit_mature_areas(cultivar: str, sched, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(mature area per scheduled leaf, per-stage correction): bounded least squares on the stages' leaf areas."""
    from scipy.optimize import lsq_linear

    specs = [stage_spec(cultivar, k) for k in range(1, N_STAGES + 1)]
    target = np.array([s.leaf_area_m2 for s in specs])
    n = len(sched)
    # expected mature size (:func:`_expected_mature` when the leaf is grown), times a per-leaf factor
    mature_at = _expected_mature(cultivar)
    prior = np.empty(n)
    expand = np.zeros((N_STAGES, n))
    for j, (_, born, unfolds, dies) in enumerate(sched):
        grown = int(np.clip(unfolds + len(EXPANSION) - 1, 1, N_STAGES))
        prior[j] = mature_at[grown - 1] * (1.0 + SIZE_SPREAD * (2 * rng.random() - 1))
        for k in range(1, N_STAGES + 1):
            if unfolds <= k <= dies:
                expand[k - 1, j] = _expansion(k - unfolds)
    # rows: relative misfit of each stage's total; then a weak pull of each leaf towards its own draw
    weight = 0.15
    a = np.vstack([expand / target[:, None], weight * np.diag(1.0 / prior)])
    b = np.r_[np.ones(N_STAGES), weight * np.ones(n)]
    fit = lsq_linear(a, b, bounds=(0.4 * prior, 2.5 * prior), method="bvls")
    mature = fit.x
    total = expand @ mature
    return mature, target / total


@lru_cache(maxsize=16)
def plant_life(cultivar: str, seed: int) -> PlantLife:
    """The life of plant ``seed`` of ``cultivar`` ("A" or "B"); cached (it is a pure function)."""
    c = stage_spec(cultivar, 1).cultivar
    sched = _schedule_leaves(c)
    rng = np.random.default_rng([int(seed), ord(c), 1000])
    mature, scale = _fit_mature_areas(c, sched, rng)
    leaves = tuple(LeafLife(i, born, unfolds, dies, order, float(m))
                   for order, ((i, born, unfolds, dies), m) in enumerate(zip(sched, mature)))
    return PlantLife(c, int(seed), leaves, tuple(_schedule_trusses(c)), tuple(float(x) for x in scale))
