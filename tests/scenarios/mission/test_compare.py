"""``leafnbv compare``: a summary that is not one of ours is one error naming what it lacks."""

import json

import pytest

from leafnbv.scenarios.cli.main import main
from leafnbv.scenarios.mission.compare import compare


@pytest.mark.parametrize("body, lacks", [
    ({}, "status, plant, scenario, n_views"),
    ({"status": "COMPLETED", "plant": "p", "scenario": {}, "n_views": 3, "f1": 0.5}, "budget_m, chord_total_m"),
    ([1, 2], None),
])
def test_a_summary_without_its_keys_is_refused_naming_them(tmp_path, capsys, body, lacks):
    """Regression (issue 22, item 15): compare printed a column of None for a '{}' summary."""
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / "summary.json").write_text(json.dumps(body))
    assert main(["compare", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {tmp_path / 'r' / 'summary.json'}: not a mission summary") and err.count("\n") == 1
    assert (f"lacks {lacks}" if lacks else "a JSON object") in err


def test_a_failed_missions_summary_is_compared(tmp_path):
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / "summary.json").write_text(json.dumps(
        {"partial": False, "status": "FAILED", "detail": "x", "plant": None, "seed": 0, "scenario": {}, "views": [],
         "n_views": 0}))
    assert "FAILED" in compare([tmp_path / "r"])
