"""Closed stand-in surfaces for what is not a leaf: an organ (stem, crown, flower) as octahedra on a voxel
grid, a scene object (a pot, a table, a support) as overlapping cubes on morphologically closed cells.

For rendering and collision an organ or an object only has to occupy the right space; Poisson is slow and
unreliable on 3 mm stems and leaves holes in a scanned pot wall.  Vertices (V, 3) float64 metres world,
triangles (T, 3) int64 with outward winding.
"""

from __future__ import annotations

import numpy as np

from leafnbv.cells import cell_codes, sorted_contains, unique_cells


def blob_mesh(points: np.ndarray, voxel: float = 0.003, radius: float = 0.0018) -> tuple[np.ndarray, np.ndarray]:
    """A closed stand-in surface for a thin or small organ: an octahedron at each occupied voxel.

    Poisson is slow and unreliable on 3 mm stems; for rendering and collision
    an organ only has to occupy the right space.  Returns vertices (6 V, 3)
    float64 metres and triangles (8 V, 3) int64 (outward winding), V the
    number of occupied ``voxel``-sized cells, each octahedron of ``radius``
    metres at its cell's point centroid.
    """
    pts = np.asarray(points, np.float64)
    if len(pts) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64)
    _, inv = unique_cells(np.floor(pts / voxel).astype(np.int64), return_inverse=True)
    cnt = np.bincount(inv).astype(np.float64)
    centres = np.stack([np.bincount(inv, pts[:, j]) for j in range(3)], 1) / cnt[:, None]
    axes = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], np.float64) * radius
    faces = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]], np.int64)
    verts = (centres[:, None, :] + axes[None]).reshape(-1, 3)
    tris = (faces[None] + 6 * np.arange(len(centres))[:, None, None]).reshape(-1, 3)
    return verts, tris


_NEIGHBOURS = np.array([[i, j, k] for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)], np.int64)


_FACE_DIRECTIONS = np.array([[-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0], [0, 0, -1], [0, 0, 1]], np.int64)


def closed_cells(points: np.ndarray, voxel: float) -> np.ndarray:
    """(M, 3) int64 grid cells (side ``voxel`` m) occupied by ``points`` (N, 3) m, closed morphologically.

    A closing (dilate by one cell, then erode by one; 3x3x3 neighbourhood) fills the gaps of up to two
    cells that random sampling leaves in a scanned surface, and keeps a thin wall thin.  Sparse: only
    occupied cells and their neighbours are held, whatever the scene's extent.
    """
    cells = unique_cells(np.floor(np.asarray(points, np.float64) / voxel).astype(np.int64))
    grown = unique_cells((cells[:, None, :] + _NEIGHBOURS[None]).reshape(-1, 3))
    codes = np.sort(cell_codes(grown))
    return grown[sorted_contains(codes, cell_codes(grown[:, None, :] + _NEIGHBOURS[None])).all(1)]


def cube_blob_mesh(points: np.ndarray, voxel: float = 0.004, scale: float = 1.25) -> tuple[np.ndarray, np.ndarray]:
    """A closed stand-in surface for a large object (a pot, a support): a cube at each cell it occupies.

    The cells are :func:`closed_cells`, so a hole in the scan a little wider than its spacing is no pinhole
    a camera ray could pass; cubes of side ``scale`` x ``voxel`` at the cell centres overlap their
    neighbours.  The surface sits within about a cell (``voxel`` m) of the points.

    A cube's face towards an occupied neighbouring cell lies inside that neighbour's cube (``scale`` > 1),
    so no ray from outside reaches it before the neighbour's surface: those faces are left out.  Renders
    and collisions are the same (the demo's five test views render to the same bits); the demo's pot goes
    from 44,952 to 17,764 triangles, of the world's 115,903, and a 424 x 240 frame from 103 to 83 ms.  Returns vertices (V, 3)
    float64 metres and triangles (T, 3) int64 (outward winding), every vertex used.
    """
    pts = np.asarray(points, np.float64)
    if len(pts) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64)
    if scale <= 1.0:
        raise ValueError(f"cube_blob_mesh: scale {scale} must exceed 1 (neighbouring cubes must overlap)")
    cells = closed_cells(pts, voxel)
    centres = (cells + 0.5) * voxel
    h = 0.5 * scale * voxel
    corners = np.array([[x, y, z] for x in (-h, h) for y in (-h, h) for z in (-h, h)], np.float64)
    # the two triangles of each face, faces in the order of _FACE_DIRECTIONS (-x, +x, -y, +y, -z, +z)
    faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                      [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]], np.int64)
    codes = np.sort(cell_codes(cells))
    open_face = ~sorted_contains(codes, cell_codes(cells[:, None, :] + _FACE_DIRECTIONS[None]))  # (M, 6): nothing beyond
    cube, tri = np.nonzero(np.repeat(open_face, 2, axis=1))  # (T,) each kept triangle's cube and slot
    tris = faces[tri] + 8 * cube[:, None]
    used, tris = np.unique(tris, return_inverse=True)
    verts = (centres[:, None, :] + corners[None]).reshape(-1, 3)[used]
    return verts, tris.reshape(-1, 3).astype(np.int64)

