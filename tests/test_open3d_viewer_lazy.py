"""Open3D imported through leafnbv skips its Plotly / Dash viewer until the viewer is called."""

import subprocess
import sys

PROBE = """
import sys, leafnbv, open3d as o3d, numpy as np
print("dash at import:", "dash" in sys.modules)
pc = o3d.geometry.PointCloud()
pc.points = o3d.utility.Vector3dVector(np.random.default_rng(0).random((30, 3)))
fig = o3d.visualization.get_plotly_fig([pc])
print("figure:", type(fig).__module__.split(".")[0], type(fig).__name__, "dash after:", "dash" in sys.modules)
"""


def test_open3d_is_imported_without_dash_and_its_plotly_viewer_still_draws():
    done = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "dash at import: False" in done.stdout
    assert "figure: plotly Figure dash after: True" in done.stdout


def test_nothing_is_replaced_when_open3d_came_first():
    probe = "import sys, open3d, leafnbv; m = sys.modules['open3d.visualization.draw_plotly']; " \
            "print(getattr(m, '__leafnbv_stand_in__', False), 'dash' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split() == ["False", "True"]
