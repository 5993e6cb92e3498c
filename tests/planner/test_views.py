"""Quarter-cylinder candidates, poses, budgets and tour costs."""

import numpy as np
import pytest

from leafnbv.planner.views import CylinderParams, budgets, distance_matrix, matrix_to_quat, quarter_cylinder, quat_to_matrix, tour_cost


def test_paper_defaults():
    lo, hi = np.array([-0.2, -0.1, 0.1]), np.array([0.2, 0.1, 0.3])
    cs = quarter_cylinder(lo, hi)
    assert len(cs) == 24
    assert cs.radius == pytest.approx(0.6 * 0.4)
    pos = cs.positions
    r = np.linalg.norm(pos[:, :2] - cs.centre[:2], axis=1)
    np.testing.assert_allclose(r, 0.24)
    az = sorted({round(v.azimuth, 9) for v in cs.views})
    np.testing.assert_allclose(az, np.radians([0, 45, 90]))
    np.testing.assert_allclose(sorted({round(p, 9) for p in pos[:, 2]}), np.linspace(0.1, 0.3, 8))
    # every camera looks at the box centre
    for v in cs.views:
        to_c = cs.centre - v.position
        np.testing.assert_allclose(v.forward, to_c / np.linalg.norm(to_c), atol=1e-12)
        R = v.rotation
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        assert R[2, 1] < 0  # camera y (down) points downward in the world
    assert cs.start == 0 and cs.views[0].column == 0 and cs.views[0].row == 0


def test_parameters_are_honoured():
    lo, hi = np.zeros(3), np.array([1.0, 0.5, 1.0])
    cs = quarter_cylinder(lo, hi, CylinderParams(arc_deg=(0, 180), n_columns=5, n_rows=2, radius_factor=1.0, standoff=0.1, start=(2, 1)))
    assert len(cs) == 10 and cs.radius == pytest.approx(1.1)
    assert cs.start == 2 * 2 + 1
    with pytest.raises(ValueError, match="outside"):
        CylinderParams(start=(3, 0))
    with pytest.raises(ValueError, match="look_at"):
        CylinderParams(look_at="sideways")


def test_quaternion_round_trip():
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        q = q if q[3] >= 0 else -q
        np.testing.assert_allclose(matrix_to_quat(quat_to_matrix(q)), q, atol=1e-10)


def test_budgets_and_closed_tour_cost():
    b = budgets(0.5)
    assert b["B1"] == pytest.approx(np.pi) and b["B3"] == pytest.approx(3 * np.pi)
    pts = np.array([[0, 0, 0], [3, 0, 0], [3, 4, 0]])
    d = distance_matrix(pts)
    assert tour_cost(d, [0, 1, 2]) == pytest.approx(3 + 4 + 5)
    assert tour_cost(d, [0]) == 0.0


@pytest.mark.parametrize("arc", [(0, 0), (45, 45), (0, 360), (-90, 270)])
def test_an_arc_whose_ends_coincide_is_refused_for_more_than_one_column(arc):
    """Regression (issue 22, item 15): arc_deg = [0, 0] with 3 columns gave every view three times."""
    with pytest.raises(ValueError, match=r"arc_deg .* same azimuth: the 3 columns would repeat views"):
        CylinderParams(arc_deg=arc, n_columns=3)
    CylinderParams(arc_deg=arc, n_columns=1)  # one column at that azimuth is fine
    cs = quarter_cylinder(np.zeros(3), np.ones(3), CylinderParams(arc_deg=(0, 270), n_columns=4, n_rows=2))
    assert len({tuple(np.round(v.position, 9)) for v in cs.views}) == 8
