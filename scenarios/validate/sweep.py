"""HPR-versus-rendering over both cultivars and all stages: a table and a plot.

Each plant's validation lands in ``OUT/PLANT/validation.json`` as it
finishes; a rerun skips plants already done.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from leafnbv.scenarios.validate.visibility import validate_plant
from leafnbv.atomicio import atomic_path, write_text_atomic
from leafnbv.sim.plant.generator import generate_plant
from leafnbv.sim.plant.stages import stage_name


def run_sweep(out_dir, cultivars=("A", "B"), stages=tuple(range(1, 15)), seed: int = 0, voxel: float = 0.0015,
              progress: bool = True) -> list[dict]:
    """Validate every plant (resumable); returns the summaries in (cultivar, stage) order."""
    out = Path(out_dir)
    todo = [(c, k) for c in cultivars for k in stages]
    it = todo
    if progress:
        from tqdm import tqdm

        it = tqdm(todo, desc="visibility sweep", unit="plant")
    rows = []
    for c, k in it:
        d = out / stage_name(c, k)
        f = d / "validation.json"
        if not f.exists():
            cloud = generate_plant(c, k, seed).cloud.voxel_downsample(voxel)
            validate_plant(cloud, d, voxel=0, progress=False)
        s = json.loads(f.read_text())
        rows.append({"cultivar": c, "stage": k, **s})
    return rows


def sweep_table(rows) -> str:
    """Markdown: per plant mean IoU / precision / recall of HPR (r = 50) vs rendering, with frustum, best radius, planner effect."""
    lines = ["| plant | leaf pts | IoU | HPR precision | HPR recall | IoU, HPR culled to frustum | best radius (IoU) | same RH-CIG tour B1/B2/B3 | F1 planned with HPR / with render, B1 |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        same = "/".join("yes" if e["same_sequence"] else "no" for e in r["planner_effect"])
        b1 = next((e for e in r["planner_effect"] if e["budget"] == "B1"), None)
        f1 = f"{100 * b1['f1_hpr_planned']:.2f} / {100 * b1['f1_render_planned']:.2f}" if b1 else "–"
        lines.append(f"| {r['plant']} | {r['leaf_points']} | {r['mean_iou']:.3f} | {r['mean_precision']:.3f} | {r['mean_recall']:.3f} | "
                     f"{r['mean_iou_frustum']:.3f} | {r['best_radius']:g} ({r['best_radius_iou']:.3f}) | {same} | {f1} |")
    return "\n".join(lines) + "\n"


def sweep_figure(rows, path) -> Path:
    """PNG: IoU vs stage (r = 50, with and without frustum) and best radius vs stage, per cultivar."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.6))
    for c, colour in (("A", "tab:green"), ("B", "tab:purple")):
        sel = [r for r in rows if r["cultivar"] == c]
        if not sel:
            continue
        st = [r["stage"] for r in sel]
        a.plot(st, [r["mean_iou"] for r in sel], "-o", ms=3, color=colour, label=f"{c}: HPR r=50")
        a.plot(st, [r["mean_iou_frustum"] for r in sel], "--o", ms=3, color=colour, label=f"{c}: HPR r=50, frustum")
        b.semilogy(st, [r["best_radius"] for r in sel], "-o", ms=3, color=colour, label=c)
    a.set(xlabel="growth stage", ylabel="IoU with rendered visibility", title="HPR vs rendering (leaf points)")
    b.set(xlabel="growth stage", ylabel="HPR radius (m)", title="radius that agrees best")
    for ax in (a, b):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)
    return Path(path)


def write_sweep_report(rows, out_dir) -> dict:
    out = Path(out_dir)
    write_text_atomic(out / "visibility_sweep.md", sweep_table(rows))
    sweep_figure(rows, out / "visibility_sweep.png")
    return {"table": str(out / "visibility_sweep.md"), "figure": str(out / "visibility_sweep.png"),
            "mean_iou": float(np.mean([r["mean_iou"] for r in rows]))}
