"""ICP places a prior scan in the current scene's frame and says how well it fits."""

import numpy as np
import pytest

from leafnbv.sim.plant.generator import generate_plant
from leafnbv.sim.plant.organs import rotation_zyx
from leafnbv.sim.plant.registration import RegistrationError, register, register_scans, transform_cloud


def _offset():
    t = np.eye(4)
    t[:3, :3] = rotation_zyx(np.radians(8.0), np.radians(2.0))
    t[:3, 3] = (0.03, -0.02, 0.01)
    return t


def _error(found, applied):
    """(mm, degrees) left after undoing ``applied`` with ``found``."""
    e = found @ applied
    return np.linalg.norm(e[:3, 3]) * 1e3, np.degrees(np.arccos(np.clip((np.trace(e[:3, :3]) - 1) / 2, -1, 1)))


@pytest.mark.slow
def test_icp_recovers_a_known_offset_of_last_weeks_scan_and_reports_its_residual():
    current = generate_plant("A", 7, 0).cloud.voxel_downsample(0.002)
    prior = generate_plant("A", 6, 0).cloud.voxel_downsample(0.002)
    moved = transform_cloud(prior, _offset())
    placed, r = register_scans(moved, current)
    mm, deg = _error(r.transform, _offset())
    assert mm < 4.0 and deg < 2.0  # the offset is undone (the plant grew: not exactly)
    assert 0.5 < r.fitness < 0.95 and 0.001 < r.rmse < 0.006  # a residual: last week's plant is not this one
    np.testing.assert_allclose(placed.points, transform_cloud(moved, r.transform).points)
    d = r.to_dict()
    assert d["method"] == "icp" and d["rmse_m"] == r.rmse and len(d["transform"]) == 4
    # the same scan moved comes back exactly, with (almost) no residual
    same = register(transform_cloud(current, _offset()).points, current.points)
    mm, deg = _error(same.transform, _offset())
    assert mm < 0.5 and deg < 0.1 and same.fitness > 0.99 and same.rmse < 0.001


def test_a_scan_far_away_is_found_from_the_centroids_and_too_few_points_are_an_error():
    c = generate_plant("B", 3, 0).cloud.voxel_downsample(0.004).points
    far = c + np.array([0.6, -0.4, 0.2])  # beyond ICP's reach from no motion
    r = register(far, c)
    assert r.start == "centroids" and np.allclose(r.translation, [-0.6, 0.4, -0.2], atol=1e-3) and r.fitness > 0.99
    with pytest.raises(RegistrationError, match="too few points"):
        register(c[:5], c)
