"""Closed-loop missions beside the offline plans: markdown tables for EXPERIMENTS.md."""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import numpy as np


def load_missions(root) -> list[dict]:
    """Final summaries of every mission folder under ``root`` (partial ones are skipped)."""
    out = []
    for f in sorted(Path(root).glob("*/summary.json")):
        s = json.loads(f.read_text())
        if not s.get("partial", True):
            s["_dir"] = f.parent.name
            out.append(s)
    return out


def _key(s: dict) -> tuple[str, str, str]:
    plant, budget, method = s["_dir"].split("__")
    return plant, budget, method


def closed_vs_offline(missions: list[dict], offline_rows: list[dict]) -> str:
    """Per (plant, budget, method): F1 and views offline vs closed loop; chord, planned and flown length."""
    off = {(r["plant"], r["budget"], r["method"]): r for r in offline_rows}
    lines = ["| plant | budget | method | F1 offline | F1 closed loop | views offline / closed | Euclidean tour m | planned m | flown m | flown / Euclidean | budget used | status |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for s in sorted(missions, key=_key):
        plant, budget, method = _key(s)
        o = off.get((plant, budget, method))
        chord = s.get("chord_tour_m") or float("nan")
        f1o = f"{100 * o['f1']:.2f}" if o else "–"
        vo = str(o["views"]) if o else "–"
        lines.append(f"| {plant} | {budget} | {method} | {f1o} | {100 * (s['f1'] or 0):.2f} | {vo} / {s['n_views']} | "
                     f"{chord:.3f} | {s['planned_total_m']:.3f} | {s['flown_tour_m']:.3f} | {s['flown_tour_m'] / chord:.2f} | "
                     f"{s['budget_used_pct']:.1f} % | {s['status']} |")
    return "\n".join(lines) + "\n"


def method_means(missions: list[dict], offline_rows: list[dict]) -> str:
    """Means per method and budget over the plants flown."""
    off = {(r["plant"], r["budget"], r["method"]): r for r in offline_rows}
    groups = defaultdict(list)
    for s in missions:
        plant, budget, method = _key(s)
        groups[(budget, method)].append((s, off.get((plant, budget, method))))
    lines = ["| budget | method | missions | F1 offline | F1 closed loop | views offline / closed | flown / Euclidean tour | flown / planned | budget used |",
             "|---|---|---|---|---|---|---|---|---|"]
    for (budget, method), items in sorted(groups.items()):
        cl = [s for s, _ in items]
        of = [o for _, o in items if o]
        lines.append(
            f"| {budget} | {method} | {len(cl)} | {100 * np.mean([o['f1'] for o in of]):.2f} | "
            f"{100 * np.mean([s['f1'] or 0 for s in cl]):.2f} | {np.mean([o['views'] for o in of]):.1f} / "
            f"{np.mean([s['n_views'] for s in cl]):.1f} | {np.mean([s['flown_tour_m'] / s['chord_tour_m'] for s in cl]):.2f} | "
            f"{np.mean([s['flown_tour_m'] / s['planned_total_m'] for s in cl]):.3f} | {np.mean([s['budget_used_pct'] for s in cl]):.1f} % |")
    return "\n".join(lines) + "\n"


def predict_comparison(hpr: list[dict], render: list[dict]) -> str:
    """RH-CIG closed loop predicting with HPR vs with rendering, same plants and budgets."""
    by = {_key(s): s for s in hpr}
    lines = ["| plant | budget | F1 (HPR-predicted) | F1 (render-predicted) | views | same tour |", "|---|---|---|---|---|---|"]
    for r in sorted(render, key=_key):
        h = by.get(_key(r))
        if not h:
            continue
        lines.append(f"| {_key(r)[0]} | {_key(r)[1]} | {100 * (h['f1'] or 0):.2f} | {100 * (r['f1'] or 0):.2f} | "
                     f"{h['n_views']} / {r['n_views']} | {'yes' if h['views'] == r['views'] else 'no'} |")
    return "\n".join(lines) + "\n"
