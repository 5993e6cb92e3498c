"""Growth-stage table of the two LAST-Straw plants the generator imitates.

Scan dates and, where the dataset authors published them, organ counts and
leaf areas per annotated scan (figures in ``shared/FACTS.md``).  Stages
without published figures are interpolated linearly in stage number between
the nearest published ones; counts are rounded.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Scan dates (MMDD, 2022) of the 14 scans of each plant.
DATES = {
    "A": ("0512", "0519", "0525", "0531", "0608", "0616", "0620", "0623", "0627", "0629", "0707", "0715", "0721", "0729"),
    "B": ("0513", "0520", "0526", "0531", "0609", "0617", "0620", "0623", "0627", "0630", "0707", "0715", "0721", "0729"),
}
#: Dataset plant each cultivar preset imitates (A: Katrina, fewer larger leaves; B: Zara, more smaller ones).
PLANT_ID = {"A": "A2", "B": "B1"}
N_STAGES = 14

# stage -> (leaves, berries, flowers, emergent, leaf area cm^2, largest leaf cm^2 or None)
_PUBLISHED = {
    "A": {
        1: (7, 0, 0, 0, 660, 223),
        2: (6, 0, 0, 1, 681, 255),
        3: (8, 0, 5, 1, 885, 211),
        4: (8, 0, 5, 1, 1175, None),  # published largest leaf (~52 cm^2) is an outlier
        5: (8, 1, 4, 3, 1176, 298),
        13: (14, 10, 12, 2, 1906, 313),
        14: (19, 6, 9, 1, 1600, 265),
    },
    "B": {
        1: (9, 0, 2, 0, 383, 96),
        2: (9, 0, 2, 0, 583, 156),
        11: (21, 5, 6, 0, 1534, 181),
        12: (25, 1, 9, 1, 1661, 200),
        13: (23, 5, 6, 2, 1865, 197),
        14: (24, 6, 2, 2, 1723, 215),
    },
}


@dataclass(frozen=True)
class StageSpec:
    """What a generated plant at one growth stage must look like."""

    cultivar: str
    """Preset letter, "A" or "B"."""
    stage: int
    """Growth stage 1..14 (scan order)."""
    name: str
    """Dataset-style scan name, e.g. ``A2_20220512_a``."""
    n_leaves: int
    """Trifoliate leaves (class 1)."""
    n_emergent: int
    """Emergent leaves (class 9)."""
    n_flowers: int
    n_berries: int
    leaf_area_m2: float
    """Total one-sided area of the class-1 leaves, m^2."""
    largest_leaf_m2: float | None
    """Area of the largest leaf, m^2, where published."""
    published: bool
    """True when the figures are the dataset's own, False when interpolated."""


def _check(cultivar: str, stage: int) -> str:
    c = str(cultivar).upper()
    if c not in DATES:
        raise ValueError(f"unknown cultivar {cultivar!r}: use 'A' (like A2) or 'B' (like B1)")
    if not (1 <= int(stage) <= N_STAGES):
        raise ValueError(f"stage must be 1..{N_STAGES}, got {stage}")
    return c


def stage_name(cultivar: str, stage: int) -> str:
    """Dataset-style name of a scan, e.g. ``stage_name('A', 1) == 'A2_20220512_a'``."""
    c = _check(cultivar, stage)
    return f"{PLANT_ID[c]}_2022{DATES[c][int(stage) - 1]}_a"


def stage_spec(cultivar: str, stage: int) -> StageSpec:
    """The published or interpolated figures for one stage."""
    c = _check(cultivar, stage)
    stage = int(stage)
    table = _PUBLISHED[c]
    known = sorted(table)
    if stage in table:
        row = table[stage]
        largest = row[5]
        published = True
    else:
        lo = max(k for k in known if k < stage)
        hi = min(k for k in known if k > stage)
        f = (stage - lo) / (hi - lo)
        row = tuple(np.interp(f, [0, 1], [table[lo][j], table[hi][j]]) for j in range(5))
        largest = None
        published = False
    leaves, berries, flowers, emergent, area = (row[j] for j in range(5))
    return StageSpec(
        cultivar=c, stage=stage, name=stage_name(c, stage),
        n_leaves=int(round(leaves)), n_emergent=int(round(emergent)),
        n_flowers=int(round(flowers)), n_berries=int(round(berries)),
        leaf_area_m2=float(area) * 1e-4,
        largest_leaf_m2=None if largest is None else float(largest) * 1e-4,
        published=published,
    )


def published_stages(cultivar: str) -> tuple[int, ...]:
    """Stages whose figures are the dataset's own."""
    return tuple(sorted(_PUBLISHED[_check(cultivar, 1)]))


def parse_stage(text: str) -> tuple[str, int]:
    """``'A7'``, ``'A2_20220616_a'`` or ``'B 3'`` -> (cultivar, stage)."""
    t = str(text).strip()
    for c in DATES:
        for k in range(1, N_STAGES + 1):
            if t == stage_name(c, k) or t == stage_name(c, k)[:-2]:
                return c, k
    c, rest = t[:1].upper(), t[1:].strip(" _")
    if c in DATES and rest.isdigit():
        _check(c, int(rest))
        return c, int(rest)
    raise ValueError(f"cannot read a stage from {text!r}: use e.g. 'A7' or 'A2_20220616_a'")
