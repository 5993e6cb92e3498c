"""MAVLink timings: upload of a 60-item mission at 0 % and 20 % loss each way, and the lockstep dry-run's
real-time factor.

Run: ``.venv/bin/python benchmarks/bench_mavlink.py``.  Prints figures, asserts nothing.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "flight" / "mavlink"))
from leafnbv.flight.mavlink.faults import Faults  # noqa: E402
from leafnbv.scenarios.mavlink.dry_run import dry_run  # noqa: E402
from test_mavlink_link import Link, sixty_items  # noqa: E402


def main() -> None:
    items = sixty_items()
    for loss in (0.0, 0.2):
        times = []
        for seed in range(3):
            lk = Link(Faults(loss=loss), seed=seed)
            try:
                t = time.perf_counter()
                lk.link.upload(items)
                times.append(time.perf_counter() - t)
            finally:
                lk.close()
        print(f"upload of {len(items)} items, {100 * loss:.0f} % loss each way (timeout 0.2 s): "
              f"{min(times):.2f} / {sum(times) / len(times):.2f} / {max(times):.2f} s (min / mean / max of 3)")
    with tempfile.TemporaryDirectory() as d:
        s = dry_run("demo", Path(d))
    print(f"dry-run of demo.toml ({s['mission_items']} items, {len(s['views'])} views): {s['sim_seconds']:.1f} s simulated "
          f"in {s['wall_seconds']:.1f} s wall (incl. planning and world setup) = {s['sim_seconds'] / s['wall_seconds']:.1f}x")


if __name__ == "__main__":
    main()
