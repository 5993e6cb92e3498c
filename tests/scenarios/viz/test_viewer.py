"""Opening a recording in the Rerun viewer: started in the background where a window can open, else one warning."""

import sys

import pytest

import leafnbv.scenarios.viz.rerun as rl
from leafnbv.errors import LeafnbvWarning


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="DISPLAY decides only on Linux")
def test_no_display_is_one_warning_and_no_viewer(tmp_path, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(rl.subprocess, "Popen", lambda *a, **k: pytest.fail("a viewer was started"))
    with pytest.warns(LeafnbvWarning, match=r"--spawn: no display .* recording is kept in .*m.rrd"):
        assert rl.open_in_viewer(tmp_path / "m.rrd") is False


def test_with_a_display_the_viewer_opens_the_file_without_being_waited_for(tmp_path, monkeypatch):
    monkeypatch.setenv("DISPLAY", ":0")
    started = []

    class Viewer:
        def __init__(self, argv, **kw):
            started.append((argv, kw))

        def wait(self, *a, **k):
            pytest.fail("waited for the viewer")

    monkeypatch.setattr(rl.subprocess, "Popen", Viewer)
    assert rl.open_in_viewer(tmp_path / "m.rrd") is True
    (argv, kw), = started
    assert argv == [sys.executable, "-m", "rerun", str(tmp_path / "m.rrd")] and kw["start_new_session"]


def test_a_viewer_that_cannot_be_started_is_one_warning(tmp_path, monkeypatch):
    monkeypatch.setenv("DISPLAY", ":0")

    def fail(*a, **k):
        raise FileNotFoundError(2, "No such file or directory")

    monkeypatch.setattr(rl.subprocess, "Popen", fail)
    with pytest.warns(LeafnbvWarning, match=r"the viewer did not start \(No such file or directory\)"):
        assert rl.open_in_viewer(tmp_path / "m.rrd") is False
