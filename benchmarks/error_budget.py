"""Error budget of a flown scan (issue 23): F1 with each realistic error alone, all together, and per pipeline;
then the closed loop at B1 under the full chain.  Prints markdown tables and the per-frame pipeline costs.

Run: ``nice -n 10 .venv/bin/python benchmarks/error_budget.py [--plants A B] [--rows 3] [--closed-loop]
[--seeds 0 1 2] [--chains ideal realistic]``.
Every mission is the demo scenario (``scenarios/demo.toml``) at budget B1 with ``--rows`` candidate rows (the
demo has 8; fewer keep the run short on 2 cores), one plant per cultivar: A is the bundled A2 scan, B a
generated cultivar-B plant.  "ideal" is noise off, exact poses, camera labels, raw points; each row then
switches on one error (or pipeline) over the ideal, or all of them.  The closed loop flies attention and RH-CIG
under each chain for every scenario seed of ``--seeds`` (the seed draws the sensor noise, the pose estimate's
error and the wind) and prints each run, then per plant and chain RH-CIG's lead over attention per seed, its
mean and its sample standard deviation.
"""

from __future__ import annotations

import argparse
import statistics
import time

from leafnbv import SCENARIOS_DIR
from leafnbv.scenarios.config.mission import load_scenario
from leafnbv.scenarios.config.plants import load_cloud
from leafnbv.scenarios.mission.session import run_mission
from leafnbv.scenarios.mission.outputs import summary

PLANTS = {"A": [], "B": ['plant.file=""', 'plant.cultivar="B"', "plant.stage=9", "plant.seed=0"]}
OFF = ["camera.noise=false", 'state.estimate="truth"', 'reconstruction.labels="camera"', 'reconstruction.method="raw"']
BARE_NOISE = ["camera.noise=true", "camera.noise_correlation_px=0.0", "camera.flying_pixels=0.0", "camera.holes=0.0"]
TINY = ["camera.sigma_per_m2=1e-9"]  # a switch alone, without the depth noise itself
STAGES = [
    ("ideal (noise off, exact poses, camera labels, raw)", OFF),
    ("depth noise, independent per pixel", OFF + BARE_NOISE),
    ("depth noise, correlated (9 px census window)", OFF + BARE_NOISE + ["camera.noise_correlation_px=2.598"]),
    ("flying pixels alone", OFF + BARE_NOISE + TINY + ["camera.flying_pixels=0.5"]),
    ("holes alone", OFF + BARE_NOISE + TINY + ["camera.holes=0.01"]),
    ("mocap poses alone", OFF + ['state.estimate="mocap"']),
    ("vio 0.5 % alone, registered", OFF + ['state.estimate="vio"']),
    ("vio 0.5 % alone, not registered", OFF + ['state.estimate="vio"', "reconstruction.registration=false"]),
    ("model labels alone", OFF + ['reconstruction.labels="model"']),
    ("all errors, raw", ['reconstruction.method="raw"']),
    ("all errors, fused (the default)", []),
    ("all errors, tsdf", ['reconstruction.method="tsdf"']),
    ("all errors but mocap poses, fused", ['state.estimate="mocap"']),
    ("all errors but exact poses, fused", ['state.estimate="truth"']),
]


def mission(plant: str, rows: int, sets: list[str], method: str = "rh-cig", seed: int = 0) -> dict:
    base = [f"views.n_rows={rows}", 'planner.budget="B1"', "output.meshes=false", f'planner.method="{method}"',
            f"seed={seed}"]
    _, s = load_scenario(SCENARIOS_DIR / "demo.toml", base + PLANTS[plant] + sets)
    t = time.perf_counter()
    rec = run_mission(s, load_cloud(s.plant), progress=False)
    out = summary(rec, False)
    out["wall_s"] = time.perf_counter() - t
    return out


def row(label: str, sm: dict) -> str:
    fd = sm["f1_fixed_density"]
    w, a = fd["world"], fd["aligned"]
    pe = sm["pose_errors"]
    est = max((e["estimate_error_m"] for e in pe), default=0.0)
    regd = max((e["registered_error_m"] for e in pe), default=0.0)
    sec = sm["pipeline"]["seconds"]
    n = max(1, sm["pipeline"]["frames"])
    return (f"| {label} | {sm['n_views']} | {sm['f1_sensitivity']['2mm']['f1']:.3f} | {w['2mm']['f1']:.3f} | "
            f"{w['5mm']['f1']:.3f} | {a['2mm']['f1']:.3f} | {a['5mm']['f1']:.3f} | {1e3 * est:.1f} / {1e3 * regd:.1f} | "
            f"{1e3 * sec['registration'] / n:.0f} / {1e3 * sec['fusion'] / n:.0f} |")


HEADER = ["| stage | views | paper F1 2 mm | fixed 2 mm world | fixed 5 mm world | fixed 2 mm aligned "
          "| fixed 5 mm aligned (headline) | max pose error mm, estimate / registered | ms per frame, registration / fusion |",
          "|---|---|---|---|---|---|---|---|---|"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plants", nargs="+", default=["A", "B"])
    ap.add_argument("--rows", type=int, default=3)
    ap.add_argument("--stages", type=int, nargs="*",
                    help="indices of STAGES to run (default all; the flag alone: none, only the closed loop)")
    ap.add_argument("--closed-loop", action="store_true", help="also RH-CIG against attention at B1")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0], help="scenario seeds of the closed loop")
    ap.add_argument("--chains", nargs="+", default=["ideal", "realistic"], choices=["ideal", "realistic"],
                    help="the closed loop's chains: ideal (every error off) and realistic (the defaults)")
    a = ap.parse_args()
    if a.stages != []:  # --stages with no index: the closed loop only
        for plant in a.plants:
            print(f"\n### plant {plant}\n", flush=True)
            print("\n".join(HEADER), flush=True)
            for i, (label, sets) in enumerate(STAGES):
                if a.stages and i not in a.stages:
                    continue
                print(row(label, mission(plant, a.rows, sets)), flush=True)
    if a.closed_loop:
        chains = {"ideal": OFF, "realistic": []}
        print("\n| plant | chain | seed | method | views | headline F1 | paper F1 2 mm |\n|---|---|---|---|---|---|---|",
              flush=True)
        lead: dict = {}
        for plant in a.plants:
            for chain in a.chains:
                for seed in a.seeds:
                    f1 = {}
                    for method in ("attention", "rh-cig"):
                        sm = mission(plant, a.rows, chains[chain], method, seed)
                        f1[method] = (sm["f1_headline"], sm["f1_sensitivity"]["2mm"]["f1"])
                        print(f"| {plant} | {chain} | {seed} | {method} | {sm['n_views']} | {sm['f1_headline']:.3f} | "
                              f"{sm['f1_sensitivity']['2mm']['f1']:.3f} |", flush=True)
                    lead.setdefault((plant, chain), []).append(
                        tuple(100 * (f1["rh-cig"][i] - f1["attention"][i]) for i in range(2)))
        print("\n| plant | chain | RH-CIG lead per seed, headline (points) | mean | sd | paper F1 lead per seed "
              "| mean | sd |\n|---|---|---|---|---|---|---|---|", flush=True)
        for (plant, chain), ls in lead.items():
            h, p = [x[0] for x in ls], [x[1] for x in ls]
            sd = (lambda v: statistics.stdev(v) if len(v) > 1 else float("nan"))
            print(f"| {plant} | {chain} | {', '.join(f'{x:+.1f}' for x in h)} | {statistics.mean(h):+.2f} | {sd(h):.2f} "
                  f"| {', '.join(f'{x:+.1f}' for x in p)} | {statistics.mean(p):+.2f} | {sd(p):.2f} |", flush=True)


if __name__ == "__main__":
    main()
