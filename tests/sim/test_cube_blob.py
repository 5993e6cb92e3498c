"""The scene objects' cube blobs: faces that touch an occupied neighbour are left out, and nothing a camera
or a collision sees changes."""

import numpy as np
import pytest

from leafnbv.sim.plant.blob_meshes import closed_cells, cube_blob_mesh


def _all_cubes(points, voxel, scale=1.25):
    """Every face of every cube (what cube_blob_mesh built before it left the hidden faces out)."""
    centres = (closed_cells(points, voxel) + 0.5) * voxel
    h = 0.5 * scale * voxel
    corners = np.array([[x, y, z] for x in (-h, h) for y in (-h, h) for z in (-h, h)])
    faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                      [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return ((centres[:, None] + corners[None]).reshape(-1, 3),
            (faces[None] + 8 * np.arange(len(centres))[:, None, None]).reshape(-1, 3))


def _pot_wall(seed=0, n=6000):
    """(N, 3) points of a pot's side, 10 cm across and 8 cm high, metres."""
    rng = np.random.default_rng(seed)
    a, z = rng.uniform(0, 2 * np.pi, n), rng.uniform(0, 0.08, n)
    return np.stack([0.05 * np.cos(a), 0.05 * np.sin(a), z], 1)


def test_a_solid_block_keeps_only_its_outside():
    voxel = 0.004
    pts = (np.stack(np.meshgrid(*[np.arange(5)] * 3, indexing="ij"), -1).reshape(-1, 3) + 0.5) * voxel
    v, f = cube_blob_mesh(pts, voxel)
    assert len(f) == 6 * 25 * 2  # the 5 x 5 x 5 block's six sides, two triangles a cell face
    assert len(np.unique(f)) == len(v)  # every vertex kept is used
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    out = v[f].mean(1) - pts.mean(0)
    assert np.all(np.einsum("ij,ij->i", n, out) > 0)  # outward winding kept


def test_rays_from_outside_hit_the_same_surface_as_with_every_cube():
    from leafnbv.sim.pybullet_quiet import pybullet

    pb = pybullet()
    pts = _pot_wall()
    full, culled = _all_cubes(pts, 0.004), cube_blob_mesh(pts, 0.004)
    assert len(culled[1]) < 0.5 * len(full[1])
    rng = np.random.default_rng(1)
    d = rng.normal(size=(400, 3))
    starts = 0.3 * d / np.linalg.norm(d, axis=1, keepdims=True) + [0, 0, 0.04]
    ends = rng.uniform([-0.06, -0.06, -0.01], [0.06, 0.06, 0.09], (400, 3))  # through the wall and inside
    hits = []
    for v, f in (full, culled):
        c = pb.connect(pb.DIRECT)
        try:
            col = pb.createCollisionShape(pb.GEOM_MESH, vertices=v.tolist(), indices=f.ravel().tolist(),
                                          flags=pb.GEOM_FORCE_CONCAVE_TRIMESH, physicsClientId=c)
            pb.createMultiBody(0, col, physicsClientId=c)
            hits.append(np.array([h[2] for h in pb.rayTestBatch(starts.tolist(), ends.tolist(), physicsClientId=c)]))
        finally:
            pb.disconnect(c)
    assert np.count_nonzero(hits[0] < 1) > 100  # the rays do reach the pot
    np.testing.assert_allclose(hits[1], hits[0], atol=1e-6)


def test_a_scale_that_leaves_gaps_between_cubes_is_refused():
    with pytest.raises(ValueError, match="scale"):
        cube_blob_mesh(_pot_wall(n=100), 0.004, scale=1.0)
