"""The model-source report on hand-made store records: paired losses, missions that did not start kept apart."""

from leafnbv.scenarios.report.model_sources import advantage_table, loss_table, rows_of, source_label, stage_table


def rec(stage, method, model, f1, age=1, status="COMPLETED"):
    """A store record of a closed-loop mission as the sweep keeps it."""
    planner = {"budget": "B1", "method": method, "model": model, "prior_age": age, "prior_file": ""}
    return {"kind": "mission", "axes": {"plant": f"A{stage}"}, "seconds": 1.0,
            "config": {"scenario": {"plant": {"file": "", "cultivar": "A", "stage": stage}, "planner": planner}},
            "result": {"f1": f1, "n_views": 5, "budget_m": 1.0, "status": status}}


def _cells(table, start):
    line = next(l for l in table.splitlines() if l.startswith(start))
    return [c.strip() for c in line.strip("|").split("|")]


def test_losses_are_paired_and_a_mission_that_did_not_start_is_counted_not_scored():
    recs = []
    for stage, truth, prior in ((8, 0.90, 0.86), (12, 0.80, 0.79)):
        for m, bonus in (("attention", 0.0), ("cig", 0.01), ("rh-cig", 0.02)):
            recs += [rec(stage, m, "truth", truth + bonus), rec(stage, m, "prior", prior + bonus)]
    recs += [rec(4, "cig", "truth", 0.95), rec(4, "cig", "prior", 0.0, status="UNSAFE_START")]
    rows = rows_of(recs)
    assert {r["source"] for r in rows} == {"truth", "prior k-1"}
    t = loss_table(rows)
    # CIG on a prior: three plants, one did not start; losses 4 and 1 points over the two that flew
    assert _cells(t, "| B1 | CIG | prior k-1")[3:] == ["3", "1", "83.50", "86.00", "+2.50", "+1.00 / +4.00"]
    assert _cells(t, "| B1 | CIG | truth")[3:6] == ["3", "0", "89.00"]  # 91, 81 and 95
    s = stage_table(rows)
    assert _cells(s, "| 4 ")[1] == "no start" and _cells(s, "| 8 ")[1] == "+4.00"
    # RH-CIG is 1 point above CIG, the better greedy method, on both plants where every method flew
    assert _cells(advantage_table(rows), "| prior k-1 | B1")[2:] == ["2", "82.50", "83.50", "84.50", "+1.00", "2 of 2"]


def test_source_labels():
    assert source_label({"model": "truth", "prior_age": 2}) == "truth"
    assert source_label({"model": "observed", "prior_age": 2}) == "observed k-2"
