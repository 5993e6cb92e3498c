"""A generated plant's world is built from the surfaces its points were sampled from; a file's by Poisson."""

import numpy as np
import pytest

from leafnbv.sim.camera import Intrinsics
from leafnbv.sim.plant.cloud import PlantCloud
from leafnbv.sim.plant.generator import generate_plant
from leafnbv.sim.plant.meshing import points_to_mesh_distance
from leafnbv.sim.renderer import WorldRenderer
from leafnbv.sim.world import SimWorld


@pytest.fixture(scope="module")
def plant():
    return generate_plant("B", 2, 0).cloud


def test_each_leaf_surface_is_the_one_its_points_lie_on(plant):
    assert plant.leaf_surfaces is not None and len(plant.leaf_surfaces) == plant.n_leaves
    for k in range(plant.n_leaves):
        v, f = plant.leaf_surfaces[k]
        d = points_to_mesh_distance(plant.leaf_points(k), v, f)
        assert np.percentile(d, 95) < 0.001  # the generator's 0.2 mm noise, not another leaf's surface
        if k + 1 < plant.n_leaves:  # and not the next leaf's
            assert np.median(points_to_mesh_distance(plant.leaf_points(k + 1), v, f)) > 0.003


def test_a_new_cloud_drops_the_surfaces_and_bad_ones_are_refused(plant):
    assert plant.crop_classes((1,)).leaf_surfaces is None
    assert plant.voxel_downsample(0.003).leaf_surfaces is None
    with pytest.raises(ValueError, match="surfaces for"):
        PlantCloud(plant.points, plant.rgb, plant.class_ids, plant.instance_ids, leaf_surfaces=plant.leaf_surfaces[1:])
    v, f = plant.leaf_surfaces[0]
    bad = ((v, f + len(v)),) + plant.leaf_surfaces[1:]
    with pytest.raises(ValueError, match="outside"):
        PlantCloud(plant.points, plant.rgb, plant.class_ids, plant.instance_ids, leaf_surfaces=bad)


@pytest.mark.slow
def test_the_world_uses_them_and_a_scan_from_a_file_is_meshed_on_its_points(plant, tmp_path):
    as_read = PlantCloud(plant.points, plant.rgb, plant.class_ids, plant.instance_ids, name=plant.name)
    with SimWorld() as a, SimWorld() as b:
        a.load_plant(plant, cache_dir=tmp_path)
        b.load_plant(as_read, cache_dir=tmp_path)
        assert {m.method for m in a.plant.leaf_meshes} == {"surface"}
        assert {m.method for m in b.plant.leaf_meshes} <= {"charts", "poisson", "delaunay", "none"}
        assert "charts" in {m.method for m in b.plant.leaf_meshes}  # the scan's leaves are sheets on its points
        for m, (v, _) in zip(a.plant.leaf_meshes, plant.leaf_surfaces):
            assert np.array_equal(m.vertices, v)
        # rendered results are cached by what the camera can see: the two worlds never share an entry
        k = Intrinsics.d405()
        assert a.plant.digest != b.plant.digest
        assert WorldRenderer(a, k, "p").key != WorldRenderer(b, k, "p").key


def test_loading_a_world_leaves_the_garbage_collector_nothing_per_vertex(plant, tmp_path):
    """Regression: pybullet keeps a reference to every collision vertex it is handed; handed lists, each world
    left one tracked list per vertex behind (a test worker ended holding ~860,000, scanned by every full
    collection).  Handed tuples of floats, the collector untracks them."""
    import gc

    import leafnbv.sim.world as world

    with SimWorld() as w:
        w.load_plant(plant, cache_dir=tmp_path)  # the mesh cache warm: the second load meshes nothing
    world._COLLISION_SEQUENCES.clear()  # the second world builds its vertex tuples anew, as a new plant's would
    gc.collect()
    before = len(gc.get_objects())
    with SimWorld() as w:
        w.load_plant(plant, cache_dir=tmp_path)
        n_vertices = sum(len(m.vertices) for m in w.plant.leaf_meshes)
    gc.collect()
    grown = len(gc.get_objects()) - before
    assert n_vertices > 2000 and grown < 0.1 * n_vertices, (grown, n_vertices)


def test_a_second_world_of_the_same_plant_leaks_no_vertex_memory(plant, tmp_path):
    """pybullet never releases the vertex objects a collision shape is handed (about 270 bytes a vertex): a
    world of the same plant again hands it the same objects, so a process flying many episodes on one plant
    does not grow by a plant's vertices every world (measured: ~20 MB a world of the bundled plant before)."""
    import gc
    import tracemalloc

    with SimWorld() as w:
        w.load_plant(plant, cache_dir=tmp_path)
    tracemalloc.start()
    try:
        gc.collect()
        before = tracemalloc.get_traced_memory()[0]
        with SimWorld() as w:
            w.load_plant(plant, cache_dir=tmp_path)
            n_vertices = sum(len(m.vertices) for m in w.plant.leaf_meshes)
        del w  # its body map and meshes (a file's plant reads its leaf meshes anew) are not what is measured
        gc.collect()
        grown = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()
    # bytes, against the leaf vertices alone (the organs and the pot add as many again): a leak is ~270 a vertex
    assert n_vertices > 2000 and grown < 10 * n_vertices, (grown, n_vertices)
