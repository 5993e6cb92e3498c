"""What planning without the ground truth costs: F1 per model source against planning on the truth.

Reads the missions (or offline runs) of a sweep over ``planner.model`` and
``planner.prior_age`` (``scenarios/sweeps/model_sources.toml``) from its
store and writes ``model_sources.md`` (tables) and ``model_sources_loss.png``
(F1 lost against the truth per stage, one panel per budget); with
``--experiments`` it also puts them into EXPERIMENTS.md between
``<!-- BEGIN model-sources -->`` and ``<!-- END model-sources -->``.

Every loss is paired: the same (cultivar, stage, budget, method) planned on
the truth and on the other source; F1 always against the truth's G.

    python -m leafnbv.scenarios.report.model_sources scenarios/sweeps/model_sources.toml \\
        [--out runs/model_sources] [--set KEY=VALUE ...] [--experiments EXPERIMENTS.md] [--label TEXT]
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from leafnbv.atomicio import atomic_path, write_text_atomic

METHODS = ("attention", "cig", "rh-cig")
METHOD_LABEL = {"attention": "attention", "cig": "CIG", "rh-cig": "RH-CIG"}


def source_label(planner: dict) -> str:
    """"truth", "prior k-1", "observed k-2", ... from a run's ``[planner]`` section."""
    model = planner.get("model", "truth")
    if model == "truth":
        return "truth"
    age = planner.get("prior_age")
    return f"{model} file" if planner.get("prior_file") and not age else f"{model} k-{age}"


def rows_of(recs: list[dict]) -> list[dict]:
    """One plain row per stored run: cultivar, stage, budget, method, source, F1, views, budget, status."""
    out = []
    for rec in recs:
        res, sc = rec["result"], rec["config"]["scenario"]
        if rec["kind"] == "mission":
            plant = sc["plant"]
            row = {"cultivar": plant["cultivar"] if not plant["file"] else None,
                   "stage": plant["stage"] if not plant["file"] else None, "budget": sc["planner"]["budget"],
                   "method": sc["planner"]["method"], "f1": res["f1"] or 0.0, "views": res["n_views"],
                   "budget_m": res["budget_m"], "status": res["status"]}
        else:
            row = {"cultivar": res.get("cultivar"), "stage": res.get("stage"), "budget": res["budget"],
                   "method": res["method"], "f1": res["f1"], "views": res["views"], "budget_m": res["budget_m"],
                   "status": "COMPLETED"}
        row["plant"] = rec["axes"].get("plant")
        row["source"] = source_label(sc["planner"])
        row["seconds"] = rec.get("seconds")
        out.append(row)
    return out


def _sources(rows) -> list[str]:
    order = lambda s: (s != "truth", s.split()[0] != "prior", s)
    return sorted({r["source"] for r in rows}, key=order)


def _paired(rows):
    """{(plant, budget, method): {source: row}}."""
    table = defaultdict(dict)
    for r in rows:
        table[(r["plant"], r["budget"], r["method"])][r["source"]] = r
    return table


def _fmt(v, signed=False) -> str:
    if v is None or not np.isfinite(v):
        return "–"
    return f"{v:+.2f}" if signed else f"{v:.2f}"


def _mean(values) -> float:
    v = [x for x in values if x is not None and np.isfinite(x)]
    return float(np.mean(v)) if v else float("nan")


def flew(row) -> bool:
    """Whether a mission flew at all (a start view too close to the plant ends it before take-off)."""
    return row["status"] != "UNSAFE_START"


def _losses(pairs, source, select=lambda key: True):
    """Paired losses F1(truth) - F1(source) over missions that both flew, and how many of ``source``'s did not."""
    loss, grounded = [], 0
    for key, p in pairs.items():
        if not select(key) or source not in p or "truth" not in p:
            continue
        if not flew(p[source]):
            grounded += 1
        elif flew(p["truth"]):
            loss.append(p["truth"]["f1"] - p[source]["f1"])
    return loss, grounded


def loss_table(rows) -> str:
    """Markdown: per budget, method and source, mean F1 (%) of the missions that flew, the truth's on the same
    plants, and the paired loss; missions that could not start are counted, not scored."""
    pairs = _paired(rows)
    lines = ["| budget | method | source | missions | did not start | F1 | F1 truth, same plants | loss | loss min / max |",
             "|---|---|---|---|---|---|---|---|---|"]
    for b in sorted({r["budget"] for r in rows}):
        for m in METHODS:
            for src in _sources(rows):
                cells = [p for (_, bb, mm), p in pairs.items() if bb == b and mm == m and src in p]
                if not cells:
                    continue
                both = [p for p in cells if "truth" in p and flew(p[src]) and flew(p["truth"])]
                grounded = sum(not flew(p[src]) for p in cells)
                f1 = _mean(p[src]["f1"] for p in cells if flew(p[src]))
                loss = [p["truth"]["f1"] - p[src]["f1"] for p in both]
                rng = f"{_fmt(100 * min(loss), True)} / {_fmt(100 * max(loss), True)}" if loss and src != "truth" else "–"
                lines.append(f"| {b} | {METHOD_LABEL[m]} | {src} | {len(cells)} | {grounded} | {_fmt(100 * f1)} | "
                             f"{_fmt(100 * _mean(p['truth']['f1'] for p in both))} | "
                             f"{_fmt(100 * _mean(loss), True) if src != 'truth' else '–'} | {rng} |")
    return "\n".join(lines) + "\n"


def stage_table(rows) -> str:
    """Markdown: F1 points lost against the truth per stage (mean over methods and cultivars, missions that
    flew), per budget; "no start" where none of a source's missions could start."""
    others = [s for s in _sources(rows) if s != "truth"]
    pairs = _paired(rows)
    budgets = sorted({r["budget"] for r in rows})
    stage_of = {r["plant"]: r["stage"] for r in rows}
    lines = ["| stage | " + " | ".join(f"{b} {s}" for b in budgets for s in others) + " |",
             "|" + "---|" * (1 + len(budgets) * len(others))]
    for k in sorted({r["stage"] for r in rows if r["stage"] is not None}):
        cells = []
        for b in budgets:
            for s in others:
                loss, grounded = _losses(pairs, s, lambda key: key[1] == b and stage_of.get(key[0]) == k)
                cell = _fmt(100 * _mean(loss), True) if loss else ("no start" if grounded else "–")
                cells.append(cell + (f" ({grounded} did not start)" if loss and grounded else ""))
        lines.append(f"| {k} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def advantage_table(rows) -> str:
    """Markdown: does RH-CIG stay ahead?  Per source and budget, over the plants where every method flew: mean
    F1 of each method, RH-CIG's margin over the better greedy method, and on how many plants it is best."""
    pairs = _paired(rows)
    lines = ["| source | budget | plants | attention | CIG | RH-CIG | RH-CIG - best greedy | RH-CIG best on |",
             "|---|---|---|---|---|---|---|---|"]
    for s in _sources(rows):
        for b in sorted({r["budget"] for r in rows}):
            plants = sorted({pl for (pl, bb, _), p in pairs.items() if bb == b and s in p})
            by = {m: {pl: pairs[(pl, b, m)][s] for pl in plants if s in pairs.get((pl, b, m), {})} for m in METHODS}
            full = [pl for pl in plants if all(pl in by[m] and flew(by[m][pl]) for m in METHODS)]
            if not full:
                continue
            f1 = {m: {pl: by[m][pl]["f1"] for pl in full} for m in METHODS}
            margin = [f1["rh-cig"][pl] - max(f1["attention"][pl], f1["cig"][pl]) for pl in full]
            best = sum(f1["rh-cig"][pl] >= max(f1["attention"][pl], f1["cig"][pl]) - 1e-12 for pl in full)
            lines.append(f"| {s} | {b} | {len(full)} | " + " | ".join(_fmt(100 * _mean(f1[m].values())) for m in METHODS)
                         + f" | {_fmt(100 * _mean(margin), True)} | {best} of {len(full)} |")
    return "\n".join(lines) + "\n"


def figure_loss(rows, path) -> Path:
    """PNG: F1 points lost against the truth vs growth stage, one line per source, one panel per budget."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    others = [s for s in _sources(rows) if s != "truth"]
    pairs = _paired(rows)
    stage_of = {r["plant"]: r["stage"] for r in rows}
    budgets = sorted({r["budget"] for r in rows})
    fig, axes = plt.subplots(1, len(budgets), figsize=(4.4 * len(budgets), 3.4), squeeze=False, sharey=True)
    for ax, b in zip(axes[0], budgets):
        for s in others:
            by_stage = defaultdict(list)
            for (pl, bb, _), p in pairs.items():
                if (bb == b and s in p and "truth" in p and stage_of.get(pl) is not None and flew(p[s])
                        and flew(p["truth"])):
                    by_stage[stage_of[pl]].append(100 * (p["truth"]["f1"] - p[s]["f1"]))
            if by_stage:
                st = sorted(by_stage)
                age = s.split()[-1]
                ax.plot(st, [np.mean(by_stage[k]) for k in st], marker="o", ms=3, label=s,
                        ls="--" if s.startswith("observed") else "-",
                        c={"k-1": "tab:blue", "k-2": "tab:orange"}.get(age, "tab:green"))
        ax.axhline(0.0, c="0.5", lw=0.8)
        ax.set_title(f"budget {b}")
        ax.set_xlabel("growth stage")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("F1 lost against truth (points)")
    fig.suptitle("mean over methods and cultivars, missions that flew", fontsize=9)
    if axes[0][-1].get_legend_handles_labels()[0]:
        axes[0][-1].legend(fontsize=8)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)
    return Path(path)


def report_markdown(rows, figure_name: str, label: str = "", wall: str = "") -> str:
    """The EXPERIMENTS.md section: how it was made, the three tables and the figure."""
    n = len(rows)
    cultivars = sorted({r["cultivar"] for r in rows if r["cultivar"]})
    stages = sorted({r["stage"] for r in rows if r["stage"] is not None})
    head = "## Planning without the ground truth (issue 16)" + (f": {label}" if label else "")
    return "\n".join([
        head, "",
        f"{n} missions: cultivars {', '.join(cultivars) or '–'}, stages {', '.join(map(str, stages)) or '–'}, "
        f"budgets {', '.join(sorted({r['budget'] for r in rows}))}, "
        f"{', '.join(METHOD_LABEL[m] for m in METHODS if any(r['method'] == m for r in rows))} predicting with HPR, "
        "planned on the truth, on the same generated plant one or two stages earlier (prior k-1, k-2), or on that "
        "prior with its leaves replaced by what the mission observed (observed). The camera, the world, routing "
        "and G are the true plant's; candidates and budgets come from what the planner knows (the prior's "
        "cylinder). Loss = F1(truth) - F1(source), paired by plant, budget and method, in F1 points, over the "
        "missions that flew: a mission whose start view lies within routing.view_clearance of the true plant does "
        "not start (UNSAFE_START) and is counted apart."
        + (f" {wall}" if wall else ""), "",
        f"![F1 lost against truth]({figure_name})", "",
        "### F1 (%) and loss per budget, method and source", "", loss_table(rows),
        "### F1 points lost per stage (mean over methods)", "", stage_table(rows),
        "### Does RH-CIG stay ahead?", "", advantage_table(rows),
    ])


def write_model_source_report(recs, folder, label: str = "", wall: str = "", experiments=None) -> dict:
    """``model_sources.md`` and ``model_sources_loss.png`` in ``folder`` (and the EXPERIMENTS.md section)."""
    rows = rows_of(recs)
    folder = Path(folder)
    fig = figure_loss(rows, folder / "model_sources_loss.png")
    md = report_markdown(rows, fig.name, label, wall)
    write_text_atomic(folder / "model_sources.md", md)
    out = {"table": str(folder / "model_sources.md"), "figure": str(fig), "runs": len(rows)}
    if experiments:
        import shutil

        from leafnbv.scenarios.report.tables import replace_section

        exp = Path(experiments)
        target = exp.parent / "EXPERIMENTS_model_sources.png"
        shutil.copyfile(fig, target)
        replace_section(exp, "model-sources", report_markdown(rows, target.name, label, wall))
        out["experiments"] = str(exp)
    return out


def main(argv=None) -> int:
    from leafnbv.errors import LeafnbvError
    from leafnbv.scenarios.sweep.driver import default_out, finished_records
    from leafnbv.scenarios.sweep.spec import load_sweep
    from leafnbv.scenarios.sweep.store import StoreError

    ap = argparse.ArgumentParser(prog="python -m leafnbv.scenarios.report.model_sources", description=__doc__.split("\n")[0])
    ap.add_argument("spec", help="the sweep TOML (scenarios/sweeps/model_sources.toml)")
    ap.add_argument("--out", default=None, help="sweep folder (default runs/SPEC)")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    ap.add_argument("--experiments", default=None, help="put the section into this EXPERIMENTS.md")
    ap.add_argument("--label", default="", help="said in the section's title, e.g. 'reduced run, to be re-run'")
    ap.add_argument("--wall", default="", help="a sentence on the wall time, put in the section")
    a = ap.parse_args(argv)
    try:
        sw = load_sweep(a.spec, a.set)
        out = Path(a.out) if a.out else default_out(a.spec)
        recs = finished_records(sw, out)
        if not recs:
            raise StoreError(f"{out}: no finished runs of {a.spec} in the store (run `leafnbv sweep {a.spec}` first)")
        r = write_model_source_report(recs, out / "report", a.label, a.wall, a.experiments)
    except LeafnbvError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print("\n".join(f"{k}: {v}" for k, v in r.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
