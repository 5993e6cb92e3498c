"""A served simulated vehicle for the MAVLink tests: ``leafnbv mavlink serve`` in a thread (the ``served`` fixture
and the companion's lockstep runs)."""

import fcntl
import os
import pickle
import threading
from contextlib import contextmanager

from leafnbv.scenarios.mavlink.dry_run import free_udp_port

REDUCED = ["views.n_rows=3", 'planner.budget="B1"', "camera.width=160", "camera.height=90"]
SPEED = 6.0
"""Six times real time: the reduced scan (~30 s of flight) takes 5 s and the clients' timers
still run at their real pace; the machine keeps up with it (benchmarks/bench_mavlink.py)."""


@contextmanager
def served_vehicle(tmp_path, flavour: str, connect: str | None = None, speed: float | None = SPEED, overrides=(),
                   on_ready=None, duration: float = 240):
    """Yields ``(vehicle, out_dir, port)``: the demo scenario, reduced, served on ``udpout`` to ``port``
    (``speed`` None: in lockstep); ``on_ready(vehicle)`` runs in the serving thread before it flies."""
    from leafnbv.scenarios.mavlink.serve import serve

    port = free_udp_port()
    connect = connect or f"udpout:127.0.0.1:{port}"
    out = tmp_path / f"serve_{flavour}"
    ready, box = threading.Event(), {}

    def ready_with(v):
        box["vehicle"] = v
        if on_ready is not None:
            on_ready(v)
        ready.set()

    def run():
        try:
            box["summary"] = serve("demo", connect, out, speed=speed, flavour=flavour, overrides=REDUCED + list(overrides),
                                   duration=duration, on_ready=ready_with)
        except BaseException as exc:  # reported by the test, not lost in the thread
            box["error"] = exc
            ready.set()

    th = threading.Thread(target=run, name="served-vehicle", daemon=True)
    th.start()
    assert ready.wait(180), "the served vehicle did not start"
    if "error" in box:
        raise box["error"]
    try:
        yield box["vehicle"], out, port
    finally:
        box["vehicle"].stop()
        th.join(30)
    if "error" in box:
        raise box["error"]


def computed_once(tmp_path_factory, name: str, compute):
    """``compute(folder)`` once across the pytest-xdist workers of this run, its (picklable) result shared.

    The workers of one run share the parent of their basetemps (as tests/conftest.py's mesh cache does); the
    first worker to take the lock computes into ``<shared>/<name>/`` and pickles the result there, the others
    wait for the lock and read it.  Without xdist the basetemp itself is the shared folder.  Results must not
    be written into by their readers: ``folder`` is read by every worker."""
    base = tmp_path_factory.getbasetemp()
    root = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base
    folder, done = root / name, root / name / "result.pickle"
    with open(root / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        if done.exists():
            return pickle.loads(done.read_bytes())
        folder.mkdir(exist_ok=True)
        result = compute(folder)
        part = folder / "result.pickle.part"
        part.write_bytes(pickle.dumps(result))
        part.replace(done)
        return result
