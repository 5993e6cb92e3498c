"""MAVProxy, a ground station nobody here wrote, flies our scan against ``leafnbv mavlink serve``.

MAVProxy runs with its defaults (identity 255/230, its default modules and stream rates) in a temporary
folder, scripted through its standard input: ``wp load``, ``wp list``, ``mode AUTO``, ``arm throttle``.
(``--non-interactive`` would not do: MAVProxy then never reads its input, and commands given with
``--cmd`` run before the first HEARTBEAT, when ``mode AUTO`` is still an unknown mode.)  It is installed
without VTK and OpenCV (``pip install --no-deps mavproxy pyserial``, as ``make test`` does): its default
modules do not need them.  Regression for issue 12: MAVProxy printed "Loaded 81" and never "Sent all",
the vehicle's requests being addressed to 255/0.
"""

import subprocess
import sys
import threading
from pathlib import Path

import pytest

pytest.importorskip("MAVProxy", reason="MAVProxy is installed by `make test` (pip install --no-deps mavproxy pyserial)")

from leafnbv.flight.mavlink.mission import read_wpl  # noqa: E402
from waiting import wait_until  # noqa: E402

pytestmark = [pytest.mark.interop, pytest.mark.slow]  # real ground stations / processes


class MAVProxy:
    def __init__(self, port: int, cwd: Path):
        script = Path(sys.executable).parent / "mavproxy.py"
        self.p = subprocess.Popen([sys.executable, str(script), f"--master=udpin:127.0.0.1:{port}"], cwd=cwd,
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                  bufsize=1)
        self.lines: list[str] = []
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self):
        for line in self.p.stdout:
            self.lines.append(line.rstrip())

    def send(self, command: str):
        self.p.stdin.write(command + "\n")
        self.p.stdin.flush()

    def wait_for(self, text: str, timeout: float) -> None:
        wait_until(lambda: any(text in line for line in self.lines), timeout, f"MAVProxy printing {text!r}",
                   poll=0.1, detail=lambda: f"; last lines: {self.lines[-15:]}")

    def close(self):
        try:
            self.p.stdin.close()  # end of input: MAVProxy stops
            self.p.wait(20)
        except (subprocess.TimeoutExpired, BrokenPipeError, OSError):
            self.p.kill()
            self.p.wait(10)


def test_mavproxy_loads_lists_and_flies_our_scan(tmp_path, served):
    with served(tmp_path, "ardupilot") as (v, out, port):
        cwd = tmp_path / "mavproxy"
        cwd.mkdir()
        mp = MAVProxy(port, cwd)
        try:
            mp.wait_for("online system 1", 60)
            ours = read_wpl(out / "mission.waypoints")
            mp.send(f"wp load {out / 'mission.waypoints'}")
            mp.wait_for(f"Sent all {len(ours)} waypoints", 60)
            mp.wait_for("Got MISSION_ACK: TYPE_MISSION: ACCEPTED", 30)
            # what the vehicle holds is the file, within MAVProxy's truncation of degrees to degE7
            assert len(v.mission) == len(ours) and all(a.same_as(b, xy_tol=1) for a, b in zip(v.mission, ours))
            mp.send("wp list")
            mp.wait_for(f"Saved {len(ours)} waypoints to way.txt", 60)
            # MAVProxy's download as it writes it: truncated to degE7 on upload (1), then degrees with 6 decimals (5)
            back = read_wpl(cwd / "way.txt")
            diffs = [(a, b) for a, b in zip(back, ours) if not a.same_as(b, tol=1e-5, xy_tol=6)]
            assert len(back) == len(ours) and not diffs, diffs[:2]
            mp.send("mode AUTO")
            mp.wait_for("Got COMMAND_ACK: DO_SET_MODE: ACCEPTED", 30)
            mp.send("arm throttle")
            mp.wait_for("Got COMMAND_ACK: COMPONENT_ARM_DISARM: ACCEPTED", 30)
            mp.wait_for("AP: mission complete", 150)
            mp.wait_for("DISARMED", 30)
            assert not any("fence breach" in line for line in mp.lines)
        finally:
            mp.close()
    assert v.status == "COMPLETED" and v.landed and not v.crashed
    assert len(v.captures) == sum(1 for it in ours if it.command == 2000)
    assert v.reached[-1] == len(ours) - 1
