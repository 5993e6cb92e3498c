"""The labelled plant point cloud every other layer works on.

A :class:`PlantCloud` is immutable: its arrays are made read-only on
construction, and every helper returns a new cloud.  Coordinates are metres in
the world frame (ENU, z up); LAST-Straw files are millimetres and are converted
once, in :mod:`sim.plantio`.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import numpy as np

# LAST-Straw class codes (dataset paper, Table 1).
LEAF = 1
STEM = 2
BERRY = 3
FLOWER = 4
CROWN = 5
BACKGROUND = 6
OTHER = 7
TABLE = 8
EMERGENT_LEAF = 9
#: Code used inside the package for points of an unlabelled (6-column) scan.
UNLABELLED = 0

CLASS_NAMES = {
    UNLABELLED: "unlabelled",
    LEAF: "leaf",
    STEM: "stem",
    BERRY: "berry",
    FLOWER: "flower",
    CROWN: "crown",
    BACKGROUND: "background",
    OTHER: "other",
    TABLE: "table",
    EMERGENT_LEAF: "emergent leaf",
}
#: Codes that may appear in a labelled file.
VALID_CLASSES = frozenset(range(1, 10))
#: Classes whose instances are leaves (keyed by the pair (class, instance)).
LEAF_CLASSES = (LEAF, EMERGENT_LEAF)
#: Classes that belong to the plant (not table, background or other clutter).
PLANT_CLASSES = (LEAF, STEM, BERRY, FLOWER, CROWN, EMERGENT_LEAF)
#: Classes of the scene around the plant that a vehicle can hit and a camera cannot see through
#: (pot, supports and other objects); the table is the ground plane, background is optional.
SCENE_CLASSES = (OTHER,)


def pack_label(class_ids: np.ndarray, instance_ids: np.ndarray) -> np.ndarray:
    """(N,) int64 that sorts like the pair (class, instance); instance may be negative."""
    return class_ids.astype(np.int64) * (1 << 33) + (instance_ids.astype(np.int64) + (1 << 31))


def unpack_label(packed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`pack_label`: (class (N,) int64, instance (N,) int64)."""
    return packed >> 33, (packed & ((1 << 33) - 1)) - (1 << 31)


def _frozen(a: np.ndarray, dtype) -> np.ndarray:
    out = np.array(a, dtype=dtype, copy=True)
    out.setflags(write=False)
    return out


def _checked_surfaces(surfaces, n_leaves: int) -> tuple:
    """``surfaces`` as a tuple of frozen (vertices, triangles) pairs, one per leaf; ValueError if malformed."""
    surfaces = tuple(surfaces)
    if len(surfaces) != n_leaves:
        raise ValueError(f"leaf_surfaces has {len(surfaces)} surfaces for {n_leaves} leaves")
    out = []
    for k, (v, f) in enumerate(surfaces):
        v, f = np.asarray(v, np.float64), np.asarray(f, np.int64)
        if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
            raise ValueError(f"leaf surface {k}: vertices must be (V, 3) and triangles (T, 3), T > 0; "
                             f"got {v.shape} and {f.shape}")
        if f.min() < 0 or f.max() >= len(v) or not np.isfinite(v).all():
            raise ValueError(f"leaf surface {k}: triangle indices outside its {len(v)} vertices or vertices not finite")
        out.append((_frozen(v, np.float64), _frozen(f, np.int64)))
    return tuple(out)


@dataclass(frozen=True, eq=False)
class PlantCloud:
    """A labelled plant scan.

    Attributes:
        points: (N, 3) float64, metres, world frame.
        rgb: (N, 3) uint8 colour per point.
        class_ids: (N,) int16 LAST-Straw class code per point (0 = unlabelled).
        instance_ids: (N,) int32 organ instance within its class.
        name: short name, e.g. the scan's file stem.
        source: where the cloud came from (file path or generator spec).
        leaf_index: (N,) int32 dense leaf number per point, -1 for non-leaf
            points; derived from ``leaf_keys``, never passed in.
        leaf_keys: (L, 2) int32 the (class, instance) pair of each leaf, in
            ascending order; ``leaf_index == k`` selects leaf ``leaf_keys[k]``.
        leaf_surfaces: None, or per leaf (aligned with ``leaf_keys``) the
            surface its points were sampled from: ``(vertices (V, 3) float64
            metres world, triangles (T, 3) int64)``.  A generated plant knows
            it, so its world is built without Poisson; a scan read from a file
            does not.  Every new cloud made from this one (subset, crop,
            downsample) drops it: its points no longer are the sample.
    """

    points: np.ndarray
    rgb: np.ndarray
    class_ids: np.ndarray
    instance_ids: np.ndarray
    name: str = "plant"
    source: str = ""
    leaf_surfaces: tuple | None = field(default=None, repr=False)
    leaf_index: np.ndarray = field(init=False, repr=False)
    leaf_keys: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        pts = np.asarray(self.points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise ValueError(f"points must have shape (N, 3), got {pts.shape}")
        n = len(pts)
        for name, arr, width in (
            ("rgb", self.rgb, 3),
            ("class_ids", self.class_ids, None),
            ("instance_ids", self.instance_ids, None),
        ):
            shape = np.shape(arr)
            want = (n, width) if width else (n,)
            if shape != want:
                raise ValueError(f"{name} must have shape {want}, got {shape}")
        set_ = object.__setattr__
        set_(self, "points", _frozen(pts, np.float64))
        set_(self, "rgb", _frozen(self.rgb, np.uint8))
        set_(self, "class_ids", _frozen(self.class_ids, np.int16))
        set_(self, "instance_ids", _frozen(self.instance_ids, np.int32))
        is_leaf = np.isin(self.class_ids, LEAF_CLASSES)
        packed = pack_label(self.class_ids[is_leaf], self.instance_ids[is_leaf])
        uniq, inverse = np.unique(packed, return_inverse=True)  # 1-D unique: a plain sort
        keys = np.stack(unpack_label(uniq), axis=1)
        leaf_index = np.full(n, -1, dtype=np.int32)
        leaf_index[is_leaf] = inverse.reshape(-1)
        set_(self, "leaf_index", _frozen(leaf_index, np.int32))
        set_(self, "leaf_keys", _frozen(keys.reshape(-1, 2), np.int32))
        if self.leaf_surfaces is not None:
            set_(self, "leaf_surfaces", _checked_surfaces(self.leaf_surfaces, len(keys)))

    # ------------------------------------------------------------------ facts
    def __len__(self) -> int:
        return len(self.points)

    @property
    def labelled(self) -> bool:
        """True unless every point carries the unlabelled code 0."""
        return bool(len(self) == 0 or np.any(self.class_ids != UNLABELLED))

    @property
    def n_leaves(self) -> int:
        """Number of leaves (distinct (class, instance) pairs of classes 1 and 9)."""
        return len(self.leaf_keys)

    def leaf_points(self, k: int) -> np.ndarray:
        """(M, 3) float64 metres: the points of dense leaf ``k``."""
        return self.points[self.leaf_index == k]

    def leaf_slices(self) -> list[np.ndarray]:
        """Per leaf ``k`` the (M_k,) int64 indices of its points, in cloud order."""
        order = np.argsort(self.leaf_index, kind="stable")
        counts = np.bincount(self.leaf_index[self.leaf_index >= 0], minlength=self.n_leaves)
        start = int(np.sum(self.leaf_index < 0))
        out = []
        for c in counts:
            out.append(order[start : start + c])
            start += c
        return out

    def class_counts(self) -> dict[int, int]:
        """Points per class code present."""
        codes, counts = np.unique(self.class_ids, return_counts=True)
        return {int(c): int(k) for c, k in zip(codes, counts)}

    def instance_counts(self) -> dict[int, int]:
        """Number of distinct instances (organs) per class code present."""
        out = {}
        for c in np.unique(self.class_ids):
            out[int(c)] = int(len(np.unique(self.instance_ids[self.class_ids == c])))
        return out

    def bounds(self, classes: tuple[int, ...] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned box ``(lo, hi)``, each (3,) float64 metres, of the given classes (all if None)."""
        pts = self.points if classes is None else self.points[np.isin(self.class_ids, classes)]
        if len(pts) == 0:
            raise ValueError("bounding box of an empty selection")
        return pts.min(axis=0), pts.max(axis=0)

    def ground_z(self) -> float:
        """Height of what the plant stands on, metres: the median of the table (class 8) points, else the
        lowest point of the cloud (a scan without a labelled table)."""
        table = self.points[self.class_ids == TABLE]
        if len(table):
            return float(np.median(table[:, 2]))
        if len(self) == 0:
            raise ValueError("ground height of an empty cloud")
        return float(self.points[:, 2].min())

    def digest(self) -> str:
        """Hex SHA-1 of points and labels: a cache key that changes when the data does."""
        h = hashlib.sha1()
        for a in (self.points, self.class_ids, self.instance_ids):
            h.update(np.ascontiguousarray(a).tobytes())
        return h.hexdigest()

    # -------------------------------------------------------------- new clouds
    def subset(self, mask_or_index: np.ndarray, name: str | None = None) -> "PlantCloud":
        """A cloud of the selected points (boolean mask or integer indices)."""
        sel = np.asarray(mask_or_index)
        return PlantCloud(
            self.points[sel], self.rgb[sel], self.class_ids[sel], self.instance_ids[sel],
            name=self.name if name is None else name, source=self.source,
        )

    def crop_classes(self, classes: tuple[int, ...]) -> "PlantCloud":
        """Only the points whose class code is in ``classes``."""
        return self.subset(np.isin(self.class_ids, classes))

    def voxel_downsample(self, voxel: float) -> "PlantCloud":
        """One point per occupied voxel of edge ``voxel`` metres, labels kept.

        In each voxel the (class, instance) label held by most points wins
        (ties go to the smaller class, then instance); the output point and
        colour are the mean of the winning label's points, so a point never
        sits between two organs with the label of one.  Output order is by
        voxel, deterministic.
        """
        if voxel <= 0:
            raise ValueError(f"voxel size must be > 0, got {voxel}")
        if len(self) == 0:
            return self
        cell = np.floor((self.points - self.points.min(axis=0)) / voxel).astype(np.int64)
        span = cell.max(axis=0) + 1
        if np.prod(span.astype(float)) < 2**62:  # pack (x, y, z) cells into one key: 1-D unique is a plain sort
            key = (cell[:, 0] * span[1] + cell[:, 1]) * span[2] + cell[:, 2]
            _, vox = np.unique(key, return_inverse=True)
        else:  # pragma: no cover - a cloud kilometres wide at micrometre voxels
            _, vox = np.unique(cell, axis=0, return_inverse=True)
        vox = vox.reshape(-1)
        label = pack_label(self.class_ids, self.instance_ids)
        labels, label_rank = np.unique(label, return_inverse=True)
        # group identical (voxel, label) pairs, count them (packed the same way, same order as rows)
        pair_key = vox.astype(np.int64) * len(labels) + label_rank.reshape(-1)
        uniq_pair, pair_of_point, pair_counts = np.unique(pair_key, return_inverse=True, return_counts=True)
        pair_keys = np.stack([uniq_pair // len(labels), labels[uniq_pair % len(labels)]], axis=1)
        # per voxel the pair with the highest count (first in sorted order on ties)
        order = np.lexsort((pair_keys[:, 1], -pair_counts, pair_keys[:, 0]))
        first = np.ones(len(order), dtype=bool)
        first[1:] = pair_keys[order[1:], 0] != pair_keys[order[:-1], 0]
        winners = order[first]  # one pair id per voxel, voxel-ascending
        win_slot = np.full(len(pair_keys), -1, dtype=np.int64)
        win_slot[winners] = np.arange(len(winners))
        slot = win_slot[pair_of_point]
        keep = slot >= 0
        m = len(winners)
        cnt = np.bincount(slot[keep], minlength=m).astype(np.float64)
        pts = np.stack([np.bincount(slot[keep], self.points[keep, j], m) for j in range(3)], axis=1) / cnt[:, None]
        rgb = np.stack([np.bincount(slot[keep], self.rgb[keep, j].astype(np.float64), m) for j in range(3)], axis=1)
        rgb = np.round(rgb / cnt[:, None]).astype(np.uint8)
        cls, inst = unpack_label(pair_keys[winners, 1])
        return PlantCloud(
            pts, rgb, cls.astype(np.int16), inst.astype(np.int32),
            name=self.name, source=self.source,
        )


def planner_model_of(cloud: "PlantCloud", voxel: float) -> "PlantCloud":
    """The cloud a planner plans on (its "model" of the plant): ``cloud``'s plant classes
    (:data:`PLANT_CLASSES`) only, voxel-downsampled on ``voxel`` metres (0: every point).  The one builder:
    the mission geometry, the offline runs, the F1 reference and the validations all take it from here."""
    cloud = cloud.crop_classes(PLANT_CLASSES)
    return cloud.voxel_downsample(voxel) if voxel else cloud
