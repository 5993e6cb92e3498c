"""One error type for what a user can fix: it crosses process boundaries, and the CLI prints it as one line."""

import pickle

import pytest

from leafnbv.atomicio import NotWritableError
from leafnbv.errors import LeafnbvError
from leafnbv.flight.mavlink.link import MavlinkConnectError, MavlinkRejected, MavlinkTimeout
from leafnbv.flight.mavlink.mission import MissionFileError
from leafnbv.flight.routing import RoutingError
from leafnbv.flight.trajectory import TrajectoryError
from leafnbv.planner.hpr import VisibilityError
from leafnbv.scenarios.cli.main import main
from leafnbv.scenarios.config import ConfigError
from leafnbv.scenarios.evaluation.metrics import MetricsInputError
from leafnbv.scenarios.sweep.executors import ExecutorError
from leafnbv.scenarios.sweep.store import StoreError
from leafnbv.sim.plant.io import PlantFileError


@pytest.mark.parametrize("exc", [
    PlantFileError("plants/a.xyz", "column 7 is not a number: 'x'", 12),  # __init__(path, message, line)
    ConfigError("s.toml [planner] window: must be an integer"), VisibilityError("view 3: Qhull failed"),
    RoutingError("no route"), TrajectoryError("Ruckig rejected"), MavlinkTimeout("no answer"),
    MavlinkRejected("refused"), MavlinkConnectError("bad address"), MissionFileError("m.waypoints: bad"),
    StoreError("locked"), ExecutorError("no dask"), MetricsInputError("empty"),
    NotWritableError("--rrd ro/v.rrd: cannot write into ro (Read-only file system)"),
], ids=lambda e: type(e).__name__)
def test_every_error_is_a_leafnbv_error_and_pickles(exc):
    """Regression: PlantFileError raised in a pool worker came back as BrokenProcessPool (it did not unpickle)."""
    assert isinstance(exc, LeafnbvError)
    back = pickle.loads(pickle.dumps(exc))
    assert type(back) is type(exc) and str(back) == str(exc) and back.__dict__ == exc.__dict__


def test_a_bug_keeps_its_traceback_and_a_user_error_is_one_line(monkeypatch, capsys, tmp_path):
    """Regression: the CLI caught every ValueError, so a bug in numpy printed one error line and no traceback."""
    import leafnbv.scenarios.cli.commands as commands

    def buggy(a):
        raise ValueError("operands could not be broadcast together")

    monkeypatch.setattr(commands, "compare", buggy)
    with pytest.raises(ValueError, match="broadcast"):
        main(["compare", str(tmp_path)])
    monkeypatch.undo()
    assert main(["compare", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and "no summary.json" in err


def test_an_os_error_on_a_user_path_is_one_line(capsys, tmp_path):
    assert main(["plant", "info", str(tmp_path)]) == 2  # a folder where a plant file was expected
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(tmp_path) in err
