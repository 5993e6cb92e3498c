"""Report tables on hand-made rows: Table II's improvement formula, bold best, section replacement."""

from leafnbv.scenarios.report.tables import replace_section, table_f1, table_surface


def row(plant, budget, method, f1, hd=None):
    r = {"plant": plant, "budget": budget, "method": method, "f1": f1, "stage": 1}
    if hd is not None:
        r["surface"] = {"mean_hausdorff": hd, "mean_rms": hd / 2, "mean_area_rel_error_pct": 10.0}
    return r


def test_table_surface_is_improvement_over_benchmark_averaged_over_budgets():
    rows = [row("A2_x", "B1", "attention", 0.9, 0.010), row("A2_x", "B1", "cig", 0.9, 0.009), row("A2_x", "B1", "rh-cig", 0.9, 0.011),
            row("A2_x", "B2", "attention", 0.9, 0.020), row("A2_x", "B2", "cig", 0.9, 0.016), row("A2_x", "B2", "rh-cig", 0.9, 0.020)]
    t = table_surface(rows)
    line = [l for l in t.splitlines() if l.startswith("| A2_x")][0]
    cells = [c.strip() for c in line.strip("|").split("|")]
    # CIG: (10 % + 20 %) / 2 = +15 %; RH-CIG: (-10 % + 0 %) / 2 = -5 %; area error equal: 0
    assert cells[1:] == ["+15.00", "-5.00", "+15.00", "-5.00", "+0.00", "+0.00"]


def test_table_surface_skips_runs_whose_surface_is_none():
    """Mission runs carry ``"surface": None`` without metrics.surface: no table, no error."""
    rows = [dict(row("A2_x", "B1", m, 0.9), surface=None) for m in ("attention", "cig", "rh-cig")]
    assert table_surface(rows).startswith("(surface metrics not computed")
    rows[0]["surface"] = {"mean_hausdorff": 0.01, "mean_rms": 0.005, "mean_area_rel_error_pct": 10.0}
    assert table_surface(rows).startswith("(surface metrics not computed")  # one side only


def test_table_f1_marks_the_best_of_the_three_methods():
    rows = [row("B1_x", "B1", "attention", 0.91), row("B1_x", "B1", "cig", 0.95), row("B1_x", "B1", "rh-cig", 0.93),
            row("B1_x", "B1", "oracle", 0.99)]
    t = table_f1(rows)
    assert "**95.00**" in t and "**99.00**" not in t and "| **mean B1** |" in t


def test_replace_section_keeps_the_rest(tmp_path):
    p = tmp_path / "E.md"
    p.write_text("# Title\nintro\n")
    replace_section(p, "grid", "one")
    replace_section(p, "grid", "two")
    text = p.read_text()
    assert text.startswith("# Title\nintro\n") and "two" in text and "one" not in text
    assert text.count("BEGIN grid") == 1


def test_closed_loop_means_give_f1_at_5_mm_and_the_views_not_flown_to():
    from leafnbv.scenarios.report.closed_loop import method_means

    def mission(f1, f5, unsafe):
        return {"f1": f1, "f1_sensitivity": {"5mm": {"f1": f5}}, "n_views": 4, "status": "COMPLETED",
                "flown_tour_m": 1.2, "chord_tour_m": 1.0, "planned_tour_m": 1.1, "planned_total_m": 1.3,
                "budget_used_pct": 90.0, "unsafe_views": unsafe}

    ax = {"plant": "A2_x", "budget": "B1", "method": "cig"}
    t = method_means([(ax, mission(0.4, 0.8, [3, 4])), (dict(ax, plant="A2_y"), mission(0.6, 0.9, []))])
    cells = [c.strip() for c in t.splitlines()[2].strip("|").split("|")]
    assert cells[:9] == ["B1", "cig", "2", "2", "–", "50.00", "85.00", "– / 4.0", "1.0"]
    assert cells[9:] == ["1.20", "1.091", "90.0 %"]
    stopped = dict(mission(0.3, 0.0, []), f1_sensitivity={})  # stopped early: no 5 mm figure
    cells = [c.strip() for c in method_means([(ax, mission(0.4, 0.8, [])), (ax, stopped)]).splitlines()[2].split("|")]
    assert cells[6:8] == ["35.00", "80.00 (1 of 2)"]
    cells = [c.strip() for c in method_means([(ax, stopped)]).splitlines()[2].split("|")]
    assert cells[7] == "–"


def test_paper_comparison_marks_methods_the_grid_did_not_run():
    from leafnbv.scenarios.report.tables import paper_comparison

    rows = [dict(row("A2_x", "B1", "rh-cig", 0.98), views=12, budget_used=0.99)]
    line = [l for l in paper_comparison(rows).splitlines() if l.startswith("| A2 | B1")][0]
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[3:] == ["– / – / 98.00", "–", "12.0", "99.0 %"] and "nan" not in line
