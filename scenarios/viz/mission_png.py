"""``mission.png``: a mission seen from above and from the side."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from leafnbv.atomicio import atomic_path


def figure(rec, path: Path) -> Path:
    """PNG: top-down and side view of the plant (observed vs not), candidates and the flown path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    model = rec.model
    leaf = model.leaf_index >= 0
    obs = np.zeros(len(model), bool)
    obs[rec.model_observed] = True
    flown = np.concatenate(rec.flown_path) if rec.flown_path else np.zeros((0, 3))
    cams = rec.cands.positions
    fig, axes = plt.subplots(1, 2, figsize=(11, 5))
    for ax, (i, j, name) in zip(axes, ((0, 1, "top view (x, y)"), (0, 2, "side view (x, z)"))):
        sub = np.random.default_rng(0).permutation(len(model))[:20000]
        m = sub[leaf[sub]]
        ax.scatter(model.points[sub[~leaf[sub]], i], model.points[sub[~leaf[sub]], j], s=0.3, c="0.6")
        ax.scatter(model.points[m, i], model.points[m, j], s=0.3, c=np.where(obs[m], "tab:green", "tab:red"))
        ax.scatter(cams[:, i], cams[:, j], marker="^", s=25, c="k", label="candidate views")
        seq = [r.view for r in rec.steps]
        ax.scatter(cams[seq, i], cams[seq, j], marker="^", s=60, facecolors="none", edgecolors="tab:orange",
                   label="visited")
        if len(flown):
            ax.plot(flown[:, i], flown[:, j], lw=0.8, c="tab:blue", label="flown path")
        ax.set_aspect("equal")
        ax.set_title(name)
    axes[0].legend(fontsize=7, loc="lower left")
    fig.suptitle(f"{rec.plant_name}: {rec.status}, {len(rec.steps)} views; leaf points observed (green) / missed (red)")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path
