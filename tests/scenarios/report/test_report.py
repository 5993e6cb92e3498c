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
