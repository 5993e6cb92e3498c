"""pybullet's build-time banner never reaches the terminal; what is printed after it still does."""

import subprocess
import sys


def test_a_world_prints_no_build_time_banner_and_stderr_still_works():
    code = ("import sys\n"
            "from leafnbv.sim.world import SimWorld\n"
            "with SimWorld():\n"
            "    pass\n"
            "print('after the world', file=sys.stderr)\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "pybullet build time" not in p.stderr + p.stdout
    assert "after the world" in p.stderr  # descriptor 2 is restored
