"""``mission.png``: a mission as a figure for a paper, a plan (x, y) above an elevation (x, z), same scale.

Both panels are drawn at equal aspect in metres and share the x axis, like
an engineering drawing.  The plant's leaf points are coloured by whether the
mission observed them; the pot and table are drawn beneath it; the paths are
the body centre's reference and flown paths over every flight of the mission
(take-off or settling, the tour, return and landing).  In the plan the
candidate views of one cylinder column stack, so each stack is labelled with
the views it holds; the elevation shows every candidate, numbered by visit
order where visited.  The legend sits outside the data.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from leafnbv.atomicio import atomic_path

OBSERVED = "#1a9850"
MISSED = "#b2182b"
NOT_LEAF = "#8c8c8c"
TABLE = "#bfa47a"
POT = "#c9825b"
FLOWN = "#1f3fbf"
REFERENCE = "#ff8c00"


def _sample(n: int, k: int = 25000) -> np.ndarray:
    """Indices of at most ``k`` of ``n`` points (seeded: the figure is the same every time)."""
    return np.sort(np.random.default_rng(0).permutation(n)[:k]) if n > k else np.arange(n)


def _plant_layers(rec):
    """(points, colour) layers of the plant and scenery, back to front; a colour is a name or (n, 4) RGBA rows."""
    model = rec.seen.planner_cloud
    leaf = model.leaf_index >= 0
    obs = np.zeros(len(model), bool)
    obs[rec.seen.planner_idx] = True
    layers = []
    if rec.scene.scenery is not None and len(rec.scene.scenery):
        from leafnbv.sim.plant.cloud import OTHER, TABLE as TABLE_CLASS

        for cls, col in ((TABLE_CLASS, TABLE), (OTHER, POT)):
            p = rec.scene.scenery.points[rec.scene.scenery.class_ids == cls]
            layers.append((p[_sample(len(p), 6000)], col))
    sub = _sample(len(model))
    layers.append((model.points[sub[~leaf[sub]]], NOT_LEAF))
    # one RGBA row per point, not a colour name: matplotlib would parse 25,000 strings at every draw
    from matplotlib.colors import to_rgba_array

    rgba = to_rgba_array([MISSED, OBSERVED])
    pts, cols = model.points[sub[leaf[sub]]], rgba[obs[sub[leaf[sub]]].astype(np.intp)]
    layers.append((pts, cols))
    return layers


def _stacks(cands) -> list[tuple[np.ndarray, list[int]]]:
    """Candidates grouped by (x, y) position (a cylinder column): (position (2,), view indices)."""
    keys = np.round(cands.positions[:, :2], 4)
    out = []
    for key in np.unique(keys, axis=0):
        idx = np.flatnonzero(np.all(keys == key, axis=1))
        out.append((cands.positions[idx[0], :2], idx.tolist()))
    return out


def _ranges(idx: list[int]) -> str:
    """``[0, 1, 2, 5]`` -> ``"0-2, 5"``."""
    parts, start = [], idx[0]
    for a, b in zip(idx, idx[1:] + [None]):
        if b != a + 1:
            parts.append(f"{start}" if start == a else f"{start}\u2013{a}")
            start = b
    return ", ".join(parts)


def figure(rec, path: Path) -> Path:
    """Write the PNG of :func:`build` (200 dpi)."""
    import matplotlib.pyplot as plt

    fig = build(rec)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=200, format="png")
    plt.close(fig)
    return path


def build(rec):
    """The matplotlib Figure: plan and elevation of plant (observed / missed leaf points), scene, candidates, paths.

    Its axes: ``plan`` (x, y), ``elevation`` (x, z), ``legend`` (no data), labelled by ``Axes.get_label()``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    cands = rec.setup.cands
    cams = cands.positions
    flown = np.concatenate(rec.flight.flown_path) if rec.flight.flown_path else np.zeros((0, 3))
    ref = np.concatenate(rec.flight.reference_path) if rec.flight.reference_path else np.zeros((0, 3))
    layers = _plant_layers(rec)
    everything = np.vstack([cams, flown, ref] + [p for p, _ in layers if len(p)])
    lo, hi = everything.min(axis=0) - 0.03, everything.max(axis=0) + 0.03
    ground = rec.scene.ground_z if np.isfinite(rec.scene.ground_z) else float(everything[:, 2].min())
    lo[2] = min(lo[2], ground - 0.02)
    yr, zr = hi[1] - lo[1], hi[2] - lo[2]
    fig = plt.figure(figsize=(6.2, 0.9 + 4.0 * (yr + zr) / (hi[0] - lo[0])))
    gs = fig.add_gridspec(2, 2, height_ratios=[yr, zr], width_ratios=[1.0, 0.45], hspace=0.1, wspace=0.04)
    top, side = fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[1, 0])
    top.sharex(side)
    for ax, (i, j) in ((top, (0, 1)), (side, (0, 2))):
        for pts, col in layers:
            if len(pts):
                # plan: low points first (the canopy on top); elevation: far points (large y) first
                order = np.argsort(pts[:, 2]) if j == 1 else np.argsort(-pts[:, 1])
                c = col[order] if isinstance(col, np.ndarray) else col
                ax.scatter(pts[order, i], pts[order, j], s=0.25, c=c, linewidths=0)
        if len(flown):
            ax.plot(flown[:, i], flown[:, j], lw=0.8, c=FLOWN)
        if len(ref):  # on top, dashed: the two lie within millimetres
            ax.plot(ref[:, i], ref[:, j], ls=(0, (3, 3)), lw=0.7, c=REFERENCE)
            ax.plot(*flown[0, [i, j]], marker="^", ms=6, c=FLOWN, mec="k", mew=0.5, ls="none")
            ax.plot(*flown[-1, [i, j]], marker="v", ms=6, c=FLOWN, mec="k", mew=0.5, ls="none")
        ax.set_aspect("equal", adjustable="box")
        ax.tick_params(labelsize=7)
        ax.grid(True, lw=0.3, c="0.85")
        ax.set_axisbelow(True)
    seq = [r.view for r in rec.seen.steps]
    # plan: one marker per stack of candidates, labelled with the views it holds
    for xy, idx in _stacks(cands):
        visited = [v for v in idx if v in seq]
        top.plot(*xy, marker="s", ms=5, mfc="white" if not visited else "0.25", mec="k", mew=0.6, ls="none")
        out = xy - cands.centre[:2]
        out = out / (np.linalg.norm(out) or 1.0)
        top.annotate(f"views {_ranges(idx)}\n({len(visited)} visited)", xy, xytext=(-20 * out[0], -20 * out[1]),
                     textcoords="offset points", fontsize=6, ha="center", va="center")
    # elevation: every candidate; visited ones numbered in visit order
    side.plot(cams[:, 0], cams[:, 2], marker="s", ms=4.5, mfc="white", mec="k", mew=0.5, ls="none")
    for n, v in enumerate(seq, start=1):
        side.plot(cams[v, 0], cams[v, 2], marker="o", ms=7.5, mfc="0.25", mec="k", mew=0.5, ls="none")
        side.annotate(str(n), (cams[v, 0], cams[v, 2]), fontsize=4.8, color="white", ha="center", va="center",
                      fontweight="bold")
    side.axhline(ground, c="0.3", lw=0.8)
    top.set_xlim(lo[0], hi[0])
    top.set_ylim(lo[1], hi[1])
    side.set_ylim(lo[2], hi[2])
    top.set_ylabel("y (m)", fontsize=8)
    side.set_ylabel("z (m)", fontsize=8)
    side.set_xlabel("x (m)", fontsize=8)
    top.tick_params(labelbottom=False)
    top.set_title("plan (looking down)", fontsize=8, loc="left")
    side.set_title("elevation (looking along +y)", fontsize=8, loc="left")
    handles = [
        Line2D([], [], marker="o", ls="none", ms=4, c=OBSERVED, label="leaf point, observed"),
        Line2D([], [], marker="o", ls="none", ms=4, c=MISSED, label="leaf point, missed"),
        Line2D([], [], marker="o", ls="none", ms=4, c=NOT_LEAF, label="stem, flower, fruit"),
        Line2D([], [], marker="o", ls="none", ms=4, c=POT, label="pot"),
        Line2D([], [], marker="o", ls="none", ms=4, c=TABLE, label="table"),
        Line2D([], [], c="0.3", lw=0.8, label="ground"),
        Line2D([], [], marker="s", ls="none", ms=4.5, mfc="white", mec="k", mew=0.5, label="candidate view (camera)"),
        Line2D([], [], marker="o", ls="none", ms=7, mfc="0.25", mec="k", mew=0.5, label="visited (visit order)"),
        Line2D([], [], ls=(0, (3, 3)), lw=0.7, c=REFERENCE, label="reference path\n(body centre)"),
        Line2D([], [], lw=0.8, c=FLOWN, label="flown path\n(body centre; the\ncamera is mounted\nahead of it)"),
        Line2D([], [], marker="^", ls="none", ms=6, c=FLOWN, mec="k", mew=0.5, label="take-off"),
        Line2D([], [], marker="v", ls="none", ms=6, c=FLOWN, mec="k", mew=0.5, label="landing"),
    ]
    leg_ax = fig.add_subplot(gs[:, 1])
    leg_ax.axis("off")
    leg_ax.legend(handles=handles, loc="center left", fontsize=7, frameon=False)
    budget = 100.0 * rec.charged / rec.setup.budget
    f1 = rec.seen.steps[-1].f1 if rec.seen.steps and rec.seen.steps[-1].f1 is not None else float("nan")
    name = rec.setup.plant_name.replace("$", r"\$")  # a file name is text, never mathtext (an odd '$' fails the save)
    leg_ax.text(0.0, 1.0, f"{name}\n{rec.outcome.status}: {len(rec.seen.steps)} views\nbudget used {budget:.1f} %\n"
                f"F1 {f1:.3f}", fontsize=7, va="top", ha="left", transform=leg_ax.transAxes)
    fig.subplots_adjust(left=0.1, right=0.99, top=0.96, bottom=0.07)
    top.set_label("plan")
    side.set_label("elevation")
    leg_ax.set_label("legend")
    return fig
