"""Screenshots of recordings in the real Rerun viewer, headless: what a person sees on opening them.

Run: ``python -m leafnbv.scenarios.viz.screenshots RRD [RRD ...] --out runs/screenshots`` (``make
screenshots`` runs the demo and the validation first).  Needs Xvfb and a Vulkan driver
(Debian: ``xvfb``, ``mesa-vulkan-drivers`` for Mesa's software rasteriser lavapipe).

For each recording a fresh viewer (``rerun FILE --renderer vulkan``, its own empty state directory, so
nothing a person changed earlier is restored) opens the file on a virtual X display; once it has
loaded and two successive frames are identical the script saves ``NAME.png`` (the whole window)
and ``NAME_3d.png`` (the 3D view alone), then quits the viewer; NAME is the file's stem, after its
folder's name when they differ (``runs/demo/mission.rrd`` -> ``demo_mission``).  Nothing is clicked: the pictures show
the layout the recording's blueprint opens on.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from glob import glob
from pathlib import Path

from leafnbv.errors import LeafnbvError

LAVAPIPE_ICDS = "/usr/share/vulkan/icd.d/lvp_icd.*.json"


class ViewerSetupError(LeafnbvError):
    """The headless viewer cannot run here (a tool or driver is missing)."""


def find_tools() -> tuple[str, str, str]:
    """(Xvfb, rerun executable, lavapipe ICD file), or a clear error naming what to install."""
    xvfb = shutil.which("Xvfb")
    icds = sorted(glob(LAVAPIPE_ICDS))
    rerun = shutil.which("rerun", path=os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")]))
    missing = [name for name, ok in (("xvfb (Xvfb)", xvfb), ("mesa-vulkan-drivers (lavapipe)", icds)) if not ok]
    if missing:
        raise ViewerSetupError(f"headless viewer: missing {' and '.join(missing)}; install them (Debian/Ubuntu: "
                               "sudo apt-get install xvfb mesa-vulkan-drivers), or run `make screenshots` as root")
    if rerun is None:
        raise ViewerSetupError("headless viewer: no `rerun` executable next to this Python or on PATH "
                               "(pip install rerun-sdk)")
    return xvfb, rerun, icds[0]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class VirtualDisplay:
    """An Xvfb server on a free display number (``-displayfd``); stopped on exit."""

    def __init__(self, xvfb: str, size: tuple[int, int]):
        self.xvfb, self.size, self.proc, self.display = xvfb, size, None, None

    def __enter__(self) -> "VirtualDisplay":
        r, w = os.pipe()
        self.proc = subprocess.Popen([self.xvfb, "-displayfd", str(w), "-screen", "0",
                                      # twice the window: the pointer starts at the screen's centre, outside it
                                      f"{2 * self.size[0]}x{2 * self.size[1]}x24",
                                      "-nolisten", "tcp"], pass_fds=(w,), stdout=subprocess.DEVNULL,
                                     stderr=subprocess.DEVNULL)
        os.close(w)
        with os.fdopen(r) as f:
            number = f.readline().strip()
        if not number:
            self.proc.kill()
            raise ViewerSetupError("Xvfb did not start")
        self.display = f":{number}"
        return self

    def __exit__(self, *exc) -> None:
        if self.proc is not None:
            self.proc.terminate()
            self.proc.wait(timeout=10)


def _stable_screenshot(client, timeout: float, settle: float) -> bytes:
    """A PNG of the whole viewer once loading is done and two frames ``settle`` s apart are identical."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        st = client.get_state()
        if st.recordings and not st.loading:
            break
        time.sleep(0.5)
    last = b""
    while time.monotonic() < deadline:
        time.sleep(settle)
        png = client.take_screenshot()
        if png == last:
            return png
        last = png
    return last


def screenshot(rrd: Path, out_dir: Path, tools, size=(1600, 1000), timeout: float = 120.0,
               settle: float = 3.0) -> list[Path]:
    """Open ``rrd`` in a fresh headless viewer and save its screenshots into ``out_dir``; returns their paths."""
    from rerun.experimental import ViewerClient

    xvfb, rerun, icd = tools
    rrd = Path(rrd)
    if not rrd.is_file():
        raise LeafnbvError(f"{rrd}: no such recording")
    out_dir.mkdir(parents=True, exist_ok=True)
    port = _free_port()
    saved = []
    with VirtualDisplay(xvfb, size) as disp, tempfile.TemporaryDirectory() as state:
        os.chmod(state, 0o700)
        env = dict(os.environ, DISPLAY=disp.display, VK_ICD_FILENAMES=icd, XDG_RUNTIME_DIR=state,
                   XDG_DATA_HOME=f"{state}/data", XDG_CONFIG_HOME=f"{state}/config", XDG_CACHE_HOME=f"{state}/cache",
                   HOME=state)
        viewer = subprocess.Popen([rerun, str(rrd), "--renderer", "vulkan", "--port", str(port),
                                   "--window-size", f"{size[0]}x{size[1]}", "--hide-welcome-screen"], env=env,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        try:
            client = _connect(ViewerClient, port, viewer, timeout)
            png = _stable_screenshot(client, timeout, settle)
            name = rrd.stem if rrd.parent.name in ("", ".", rrd.stem) else f"{rrd.parent.name}_{rrd.stem}"
            path = out_dir / f"{name}.png"
            path.write_bytes(png)
            saved.append(path)
            views = [v for v in client.get_state().views if v.view_class == "3D"]
            for i, v in enumerate(views):
                p = out_dir / f"{name}_3d{'' if len(views) == 1 else f'_{i}'}.png"
                p.write_bytes(client.take_screenshot(v.view_id))
                saved.append(p)
        finally:
            os.killpg(viewer.pid, signal.SIGTERM)
            try:
                viewer.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(viewer.pid, signal.SIGKILL)
                viewer.wait()
    return saved


def _connect(cls, port: int, viewer, timeout: float):
    deadline = time.monotonic() + timeout
    err = None
    while time.monotonic() < deadline:
        if viewer.poll() is not None:
            raise ViewerSetupError(f"the viewer exited with status {viewer.returncode} before it could be reached")
        try:
            client = cls.connect(f"rerun+http://127.0.0.1:{port}/proxy")
            client.get_state()
            return client
        except Exception as exc:  # not listening yet
            err = exc
            time.sleep(0.5)
    raise ViewerSetupError(f"the viewer did not answer on port {port} within {timeout:.0f} s ({err})")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rrd", nargs="+", type=Path, help=".rrd recordings to open")
    ap.add_argument("--out", type=Path, default=Path("runs/screenshots"), help="folder for the PNGs")
    ap.add_argument("--size", default="1600x1000", help="window size in pixels, WxH")
    args = ap.parse_args(argv)
    try:
        w, h = (int(x) for x in args.size.lower().split("x"))
        tools = find_tools()
        for rrd in args.rrd:
            for p in screenshot(rrd, args.out, tools, (w, h)):
                print(p)
    except (LeafnbvError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
