"""``leafnbv compare``: missions side by side, from their folders' ``summary.json``."""

from __future__ import annotations

from pathlib import Path

COMPARE_KEYS = ("status", "plant", "n_views", "budget_m", "chord_total_m", "planned_total_m", "flown_tour_m",
                "budget_used_pct", "f1", "precision", "recall", "reconstruction_points")
SUMMARY_KEYS = ("status", "plant", "scenario", "n_views")
"""What every mission's ``summary.json`` holds, a failed one's too."""


def load_summary(folder) -> dict:
    """A run folder's ``summary.json``; a missing or damaged one is a clear error naming the file."""
    import json

    from leafnbv.errors import LeafnbvError

    f = Path(folder) / "summary.json"
    try:
        s = json.loads(f.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise LeafnbvError(f"{folder}: no summary.json (is it a mission folder?)") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise LeafnbvError(f"{f}: not a readable summary ({exc})") from None
    if not isinstance(s, dict):
        raise LeafnbvError(f"{f}: not a mission summary (a JSON object), a JSON {type(s).__name__}")
    # every summary has the first; one of a mission that flew (a view or more) has the compared values too
    need = SUMMARY_KEYS + (COMPARE_KEYS if isinstance(s.get("n_views"), int) and s["n_views"] > 0 else ())
    lacks = [k for k in dict.fromkeys(need) if k not in s]
    if lacks:
        raise LeafnbvError(f"{f}: not a mission summary: it lacks {', '.join(lacks)} (written by 'leafnbv run'?)")
    return s


def compare(dirs) -> str:
    """A side-by-side table of run folders."""
    sums = [load_summary(d) for d in dirs]
    scen = [s.get("scenario", {}) for s in sums]
    rows = [("run", [Path(d).name for d in dirs]), ("method", [c.get("planner", {}).get("method") for c in scen]),
            ("visibility", [c.get("visibility", {}).get("model") for c in scen])]
    rows += [(k, [s.get(k) for s in sums]) for k in COMPARE_KEYS]
    width = max(14, *(len(str(v)) for _, vs in rows for v in vs))
    lines = []
    for name, vals in rows:
        cells = [f"{v:.4f}" if isinstance(v, float) else str(v) for v in vals]
        lines.append(f"{name:>22}  " + "  ".join(f"{c:>{width}}" for c in cells))
    return "\n".join(lines)
