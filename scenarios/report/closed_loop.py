"""Closed-loop tables: every mission of a grid, and the means per budget and method.

Rows are mission summaries (``summary.json``, or a sweep store's results)
with the axes that label them (plant, budget, method).  Offline rows of the
same plants, when given, put the paper-style F1 and view count beside each.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np


def _ratio(a, b) -> float:
    return a / b if a is not None and b else float("nan")


def _mean(values) -> float:
    """Mean of the finite values (NaN, without a warning, when there are none)."""
    v = [x for x in values if np.isfinite(x)]
    return float(np.mean(v)) if v else float("nan")


def f1_at(summary: dict, tolerance: str) -> float:
    """F1 (0-1) of a mission summary at ``tolerance`` ("1mm", "2mm", "5mm"); NaN when not computed."""
    f = (summary.get("f1_sensitivity") or {}).get(tolerance) or {}
    return float(f["f1"]) if f.get("f1") is not None else float("nan")


def _f1_5mm_cell(summaries: list[dict]) -> str:
    """Mean F1 at 5 mm, %: "–" when no mission has it (a mission that stopped early has only the scenario's
    tolerance), "(k of n)" when only some do, so a method whose missions failed does not look better."""
    v = [f1_at(s, "5mm") for s in summaries]
    have = [x for x in v if np.isfinite(x)]
    if not have:
        return "–"
    return f"{100 * np.mean(have):.2f}" + ("" if len(have) == len(v) else f" ({len(have)} of {len(v)})")


def mission_table(missions: list[tuple[dict, dict]], offline_rows: list[dict] = ()) -> str:
    """Markdown, one row per ``(axes, summary)``: F1 (offline beside it if known), views, lengths, status."""
    off = {(r["plant"], r["budget"], r["method"]): r for r in offline_rows}
    lines = ["| plant | budget | method | F1 offline | F1 closed loop | views offline / closed | Euclidean tour m | "
             "planned m | flown m | flown / Euclidean | budget used | status |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for ax, s in sorted(missions, key=lambda m: (m[0]["plant"], m[0]["budget"], m[0]["method"])):
        o = off.get((ax["plant"], ax["budget"], ax["method"]))
        f1_off, views_off = (f"{100 * o['f1']:.2f}", o["views"]) if o else ("–", "–")
        lines.append(
            f"| {ax['plant']} | {ax['budget']} | {ax['method']} | {f1_off} | "
            f"{100 * (s['f1'] or 0):.2f} | {views_off} / {s['n_views']} | {s['chord_tour_m']:.3f} | "
            f"{s.get('planned_tour_m', s['planned_total_m']):.3f} | {s['flown_tour_m']:.3f} | {_ratio(s['flown_tour_m'], s['chord_tour_m']):.2f} | "
            f"{s['budget_used_pct']:.1f} % | {s['status']} |")
    return "\n".join(lines) + "\n"


def method_means(missions: list[tuple[dict, dict]], offline_rows: list[dict] = ()) -> str:
    """Markdown: per budget and method, missions, completed, mean F1 (and offline's), views, length ratios."""
    off = {(r["plant"], r["budget"], r["method"]): r for r in offline_rows}
    groups = defaultdict(list)
    for ax, s in missions:
        groups[(ax["budget"], ax["method"])].append((s, off.get((ax["plant"], ax["budget"], ax["method"]))))
    lines = ["| budget | method | missions | completed | F1 offline | F1 closed loop | F1 closed loop at 5 mm | "
             "views offline / closed | unsafe candidates (not flown to) | flown / Euclidean tour | flown / planned | "
             "budget used |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for (budget, method), items in sorted(groups.items()):
        cl = [s for s, _ in items]
        of = [o for _, o in items if o]
        f1_off = f"{100 * np.mean([o['f1'] for o in of]):.2f}" if of else "–"
        views_off = f"{np.mean([o['views'] for o in of]):.1f}" if of else "–"
        lines.append(
            f"| {budget} | {method} | {len(cl)} | {sum(s['status'] == 'COMPLETED' for s in cl)} | {f1_off} | "
            f"{100 * np.mean([s['f1'] or 0 for s in cl]):.2f} | {_f1_5mm_cell(cl)} | "
            f"{views_off} / {np.mean([s['n_views'] for s in cl]):.1f} | "
            f"{np.mean([len(s.get('unsafe_views') or ()) for s in cl]):.1f} | "
            f"{_mean([_ratio(s['flown_tour_m'], s['chord_tour_m']) for s in cl]):.2f} | "
            f"{_mean([_ratio(s['flown_tour_m'], s.get('planned_tour_m', s['planned_total_m'])) for s in cl]):.3f} | "
            f"{np.mean([s['budget_used_pct'] for s in cl]):.1f} % |")
    return "\n".join(lines) + "\n"


def closed_loop_report(missions: list[tuple[dict, dict]], offline_rows: list[dict] = ()) -> str:
    """Both tables, means first, as one markdown document."""
    return ("## Means per budget and method\n\n" + method_means(missions, offline_rows)
            + "\n## Every mission\n\n" + mission_table(missions, offline_rows))
