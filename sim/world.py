"""The pybullet world: ground, the plant and its scene as static mesh bodies, and a place for the vehicle.

:class:`SimWorld` owns exactly one pybullet client and passes its
``physicsClientId`` on every call; it is a context manager that always
disconnects.  :meth:`SimWorld.load_plant` takes a whole labelled scan and
loads one static body per leaf (a double-sided OBJ for the renderer, its
one-sided triangles for concave triangle-mesh collision), one per other
plant organ (stems, crown, flowers, berries), one per scene object (class 7:
pot, supports, other; class 6 background only if asked), and a ground plane
at the table's height (or the scan's lowest point).  Leaves are meshed by :mod:`leafnbv.sim.plant.meshing`; organs and
scene objects are built of small closed blobs on a voxel grid.  ``body_leaf``
maps a body uid to its dense leaf index (-1 for everything that is not a
leaf), which is how segmentation pixels are labelled: scene bodies occlude
and collide, but are never scored as leaves.  The vehicle body is added later
by the flight layer through :meth:`SimWorld.add_body`.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from leafnbv.sim.plant.mesh_cache import default_cache_dir, mesh_leaves
from leafnbv.sim.plant.blob_meshes import blob_mesh, cube_blob_mesh
from leafnbv.sim.plant.meshing import LeafMesh, MeshParams, sampled_surface_mesh
from leafnbv.sim.plant.obj import write_obj
from leafnbv.sim.plant.cloud import BACKGROUND, LEAF_CLASSES, PLANT_CLASSES, SCENE_CLASSES, PlantCloud


@dataclass(frozen=True)
class WorldParams:
    """How the world is built."""

    gui: bool = False
    """Open pybullet's GUI instead of DIRECT (needs a display)."""
    gravity: float = 9.81
    """m/s^2, along -z."""
    timestep: float = 1.0 / 240.0
    """Physics step, seconds."""
    ground: bool = True
    """A ground plane at the table height (or the plant's lowest point)."""
    mesh: MeshParams = field(default_factory=MeshParams.render)
    """How leaves are meshed for rendering and collision (depth from the point spacing)."""
    organ_min_points: int = 12
    """Non-leaf organs with fewer points are left out of the world (too small to occlude)."""
    organ_voxel: float = 0.003
    """Non-leaf organs (stems, crown, flowers, berries) are built of octahedra on this voxel grid, metres."""
    scene_voxel: float = 0.004
    """Scene objects (pot, supports) are built of overlapping cubes on this grid, metres: closed, so a camera
    cannot see through a pot wall."""
    background: bool = False
    """Load background points (class 6) as bodies too."""


@dataclass(frozen=True, eq=False)
class PlantBodies:
    """What the world holds of the plant.

    Attributes:
        body_leaf: body uid -> dense leaf index (-1: not a leaf).
        body_organ: body uid -> (class, instance) of the organ or scene object.
        leaf_meshes: the render mesh of each leaf, in dense leaf order.
        ground_z: height of the ground plane, metres (NaN if none).
        scene_meshes: (class, instance, vertices (V, 3) metres world, triangles (T, 3)) of each scene body.
    """

    body_leaf: dict[int, int]
    body_organ: dict[int, tuple[int, int]]
    leaf_meshes: tuple[LeafMesh, ...]
    ground_z: float
    scene_meshes: tuple = ()
    digest: str = ""
    """SHA-1 of every body's mesh: what a camera in this world can see (cache keys of rendered results)."""


_COLLISION_SEQUENCES: dict = {}
"""(mesh digest, shapes) -> (vertex tuples, index tuple) handed to pybullet, least recently used first, for at
most _COLLISION_VERTICES vertices."""
_COLLISION_VERTICES = 400_000


def _collision_sequences(v: np.ndarray, f: np.ndarray, key: str | None) -> tuple[tuple, tuple]:
    """``v`` (V, 3) m and ``f`` (T, 3) as the tuples pybullet's ``createCollisionShape`` takes.

    Tuples, not lists: pybullet 3.2.7 keeps a reference to every vertex it is handed (never released, 1,000
    vertices leave 1,000 objects behind).  A tuple of floats is no work for the garbage collector, a list is:
    with lists, a test worker ended holding ~860,000 of them, each scanned by every full collection.  The memory
    itself leaks (about 270 bytes a vertex with the index tuples; see test_world_surfaces), so a mesh with a
    ``key`` (its digest) keeps its tuples here and every later world of the same plant hands pybullet the same
    objects: nothing more leaks, and nothing is converted again (about 50 ms a world of the bundled plant).
    What is held here pybullet holds already; past ``_COLLISION_VERTICES`` (about 110 MB) the least recently
    used are let go.
    """
    if key is None:
        return _as_sequences(v, f)
    k = (key, np.shape(v), np.shape(f))
    hit = _COLLISION_SEQUENCES.pop(k, None)
    if hit is not None:
        _COLLISION_SEQUENCES[k] = hit  # put back: now the most recently used (what is held is unchanged)
        return hit
    hit = _COLLISION_SEQUENCES[k] = _as_sequences(v, f)
    held = sum(len(vs) for vs, _ in _COLLISION_SEQUENCES.values())
    while held > _COLLISION_VERTICES and len(_COLLISION_SEQUENCES) > 1:
        held -= len(_COLLISION_SEQUENCES.pop(next(iter(_COLLISION_SEQUENCES)))[0])
    return hit


def _as_sequences(v: np.ndarray, f: np.ndarray) -> tuple[tuple, tuple]:
    return (tuple(map(tuple, np.asarray(v, float).reshape(-1, 3).tolist())),
            tuple(np.asarray(f, np.int64).ravel().tolist()))


_SCENE_BLOBS: dict = {}
"""(sha1 of a scene object's points, voxel) -> its read-only cube-blob mesh: the pot or table of a plant is built
once a process, not at every world (about 45 ms each, a third of loading the bundled plant's world)."""


def _scene_blob(points: np.ndarray, voxel: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`cube_blob_mesh` of ``points`` (N, 3) m world, remembered for the last few objects."""
    pts = np.ascontiguousarray(points, np.float64)
    key = (hashlib.sha1(pts.tobytes()).hexdigest(), len(pts), float(voxel))
    hit = _SCENE_BLOBS.get(key)
    if hit is None:
        v, f = cube_blob_mesh(pts, voxel)
        v.setflags(write=False)
        f.setflags(write=False)
        if len(_SCENE_BLOBS) >= 8:
            _SCENE_BLOBS.pop(next(iter(_SCENE_BLOBS)))  # the oldest
        hit = _SCENE_BLOBS[key] = (v, f)
    return hit


class SimWorld:
    """One pybullet client and the bodies in it.  Use as ``with SimWorld(...) as w:``."""

    def __init__(self, params: WorldParams = WorldParams()):
        from leafnbv.sim.pybullet_quiet import pybullet

        self.pb = pb = pybullet()
        self.params = params
        self.client = pb.connect(pb.GUI if params.gui else pb.DIRECT)
        if self.client < 0:
            raise RuntimeError("pybullet could not connect" + (" a GUI (is there a display?)" if params.gui else ""))
        pb.setGravity(0, 0, -params.gravity, physicsClientId=self.client)
        pb.setTimeStep(params.timestep, physicsClientId=self.client)
        self.plant: PlantBodies | None = None
        self.ground_uid: int | None = None
        self.vehicle_uid: int | None = None  # set by the flight layer

    # ---------------------------------------------------------------- lifetime
    def close(self) -> None:
        if self.client is not None and self.client >= 0:
            try:
                self.pb.disconnect(physicsClientId=self.client)
            finally:
                self.client = None

    def __enter__(self) -> "SimWorld":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ bodies
    def add_ground(self, z: float) -> int:
        """A static plane at height ``z`` metres; returns its uid."""
        pb, c = self.pb, self.client
        col = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=c)
        vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=[2.0, 2.0, 0.0005], rgbaColor=[0.55, 0.55, 0.53, 1],
                                   physicsClientId=c)
        self.ground_uid = pb.createMultiBody(0, col, vis, basePosition=[0, 0, z - 0.0005], physicsClientId=c)
        return self.ground_uid

    def add_mesh_body(self, obj_path: Path, rgba=(0.3, 0.6, 0.2, 1.0), collision=None,
                      collision_key: str | None = None) -> int:
        """A static body from an OBJ file (world coordinates), concave collision; returns its uid.

        ``collision``: ``(vertices (V, 3) m world, triangles (T, 3))`` to collide with instead of the file's
        mesh.  The world passes each body's one-sided mesh: a Bullet triangle collides on both faces, so the
        file's back faces (there for the renderer) only doubled the triangles, and handing pybullet the
        arrays skips its OBJ parse (a plant's 47 shapes: 0.49 s -> 0.15 s).  ``collision_key``, a digest of
        those arrays, lets a later world hand pybullet the same vertex objects again (below).
        """
        pb, c = self.pb, self.client
        vis = pb.createVisualShape(pb.GEOM_MESH, fileName=str(obj_path), rgbaColor=list(rgba), physicsClientId=c)
        if collision is None:
            col = pb.createCollisionShape(pb.GEOM_MESH, fileName=str(obj_path), flags=pb.GEOM_FORCE_CONCAVE_TRIMESH,
                                          physicsClientId=c)
        else:
            verts, tris = _collision_sequences(*collision, collision_key)
            col = pb.createCollisionShape(pb.GEOM_MESH, vertices=verts, indices=tris,
                                          flags=pb.GEOM_FORCE_CONCAVE_TRIMESH, physicsClientId=c)
        if vis < 0 or col < 0:
            raise RuntimeError(f"pybullet could not load mesh {obj_path}")
        return pb.createMultiBody(0, col, vis, basePosition=[0, 0, 0], physicsClientId=c)

    def add_body(self, uid_factory) -> int:
        """Add a body built by ``uid_factory(pb, client) -> uid`` (the vehicle's hook)."""
        return int(uid_factory(self.pb, self.client))

    def load_plant(self, cloud: PlantCloud, cache_dir: Path | None = None, progress: bool = False) -> PlantBodies:
        """Mesh and load every leaf, organ and scene object of the labelled scan ``cloud`` (metres, world);
        returns (and keeps) the body map."""
        cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
        obj_dir = cache / "bodies"
        mp = self.params.mesh
        body_leaf, body_organ, meshes, scene = {}, {}, [], []
        bodies_hash = hashlib.sha1()
        organs = []
        for k, idx in enumerate(cloud.leaf_slices()):
            cls, inst = (int(x) for x in cloud.leaf_keys[k])
            organs.append((k, cls, inst, cloud.points[idx]))
        scene_classes = SCENE_CLASSES + ((BACKGROUND,) if self.params.background else ())
        other = np.isin(cloud.class_ids, PLANT_CLASSES + scene_classes) & ~np.isin(cloud.class_ids, LEAF_CLASSES)
        keys = np.unique(np.stack([cloud.class_ids[other], cloud.instance_ids[other]], 1), axis=0)
        for cls, inst in keys:
            pts = cloud.points[other & (cloud.class_ids == cls) & (cloud.instance_ids == inst)]
            if len(pts) >= self.params.organ_min_points:
                organs.append((-1, int(cls), int(inst), pts))
        # every leaf meshed (in parallel where not cached yet) before anything is loaded; a generated plant
        # brings the surfaces its points were sampled from, and those are its leaves
        if cloud.leaf_surfaces is not None:
            leaf_meshes = [sampled_surface_mesh(o[3], *cloud.leaf_surfaces[o[0]]) for o in organs if o[0] >= 0]
        else:
            leaf_meshes = mesh_leaves([o[3] for o in organs if o[0] >= 0], mp, cache, progress=progress,
                                      label=cloud.name)
        it = organs
        if progress:
            from tqdm import tqdm

            it = tqdm(organs, desc=f"loading {cloud.name}", unit="organ")
        for leaf, cls, inst, pts in it:
            if leaf >= 0:
                m = leaf_meshes[leaf]
                meshes.append(m)
                if m.method == "none":
                    continue  # unmeshable (degenerate points): the world goes on without this leaf's body
                v, f, two_sided = m.vertices, m.triangles, True
            elif cls in scene_classes:
                v, f = _scene_blob(pts, self.params.scene_voxel)
                two_sided = False
                scene.append((cls, inst, v, f))
            else:
                v, f = blob_mesh(pts, self.params.organ_voxel, 0.6 * self.params.organ_voxel)
                two_sided = False
            h = hashlib.sha1(v.tobytes() + f.tobytes()).hexdigest()[:20]
            bodies_hash.update(h.encode())
            path = obj_dir / f"{h}.obj"
            if not path.exists():
                write_obj(path, v, f, two_sided=two_sided)
            rgba = (0.25, 0.55, 0.2, 1.0) if leaf >= 0 else (
                (0.3, 0.3, 0.33, 1.0) if cls in scene_classes else (0.45, 0.4, 0.25, 1.0))
            uid = self.add_mesh_body(path, rgba, collision=(v, f), collision_key=h)
            body_leaf[uid] = leaf
            body_organ[uid] = (cls, inst)
        ground_z = float("nan")
        if self.params.ground:
            ground_z = cloud.ground_z()
            self.add_ground(ground_z)
        bodies_hash.update(repr(ground_z).encode())
        self.plant = PlantBodies(body_leaf, body_organ, tuple(meshes), ground_z, tuple(scene),
                                 bodies_hash.hexdigest()[:16])
        return self.plant
