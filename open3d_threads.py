"""Open3D's registration on one thread, so that the same inputs give the same bits.

Open3D 0.20 runs ICP's and the information matrix's sums as parallel reductions on oneAPI TBB, whose split of
the work between threads changes from call to call: the same two clouds registered eight times on this 2-core
machine gave eight different transforms in their last bits (four of eight with two threads set explicitly, one
of eight with ``set_max_threads(1)`` or on one core).  A mission's registered poses, its fused reconstruction
and the aligned F1's transform then differed between runs of the same scenario and seed (by ~1e-11 relative;
the views and every F1 were the same).  The flown pipeline's registration runs in :func:`one_thread`; the aligned
F1's ICP, which two threads run in half the time, rounds its transform instead
(``scenarios/evaluation/fixed_density.py``), as the scan-to-scan registration already did
(``sim/plant/registration.py``).  ``OMP_NUM_THREADS`` does not reach TBB: Open3D's own
``open3d.utility.set_max_threads`` does.

On the demo the pipeline's registration took the same on one thread as on two (0.90-0.99 s against
0.86-1.10 s for 16 frames, alternating runs): its frames hold a few thousand points, too few for a second
thread to pay for itself.
"""

from __future__ import annotations

import threading
from contextlib import contextmanager

from leafnbv.processors import available_cpus

_LOCK = threading.Lock()
_DEPTH = [0, 0]
"""[blocks open, the limit to put back when the last closes (0: Open3D's automatic default)]."""


@contextmanager
def one_thread():
    """Inside: Open3D uses one CPU thread (a process-wide limit, so threads of one process share the block);
    on leaving the last open block, the limit is what it was before the first (no limit, if none was set).
    An Open3D without ``set_max_threads`` (before 0.20: OpenMP, where ``OMP_NUM_THREADS`` is the knob) is
    left as it is."""
    import open3d as o3d

    u = o3d.utility
    if not hasattr(u, "set_max_threads"):
        yield
        return
    with _LOCK:
        if _DEPTH[0] == 0:
            before = u.get_max_threads()
            _DEPTH[1] = 0 if before == available_cpus() else before  # what Open3D reports with no limit set
            u.set_max_threads(1)
        _DEPTH[0] += 1
    try:
        yield
    finally:
        with _LOCK:
            _DEPTH[0] -= 1
            if _DEPTH[0] == 0:
                u.set_max_threads(_DEPTH[1])
