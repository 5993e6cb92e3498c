"""Where the motion-capture pose error's cost at 2 mm comes from (issue 23): one flown mission's frames replayed
through the pipeline with the pose estimate changed and nothing else.

Run: ``nice -n 10 .venv/bin/python benchmarks/mocap_ceiling.py [--plant A] [--rows 3] [--seeds 0 1 2]
[--sigmas-mm 0 0.25 0.5 1] [--vio] [--ungated] [--method raw] [--icp]`` (EXPERIMENTS.md, issue 23's mocap study).
The demo scenario at budget B1 with ``--rows`` candidate rows, every realistic error on but the poses exact
(so the tour and every frame are fixed: a closed-loop sweep re-plans the tour in every row and mixes the tour's
change into the pose error's).  Its frames are then placed with a motion-capture estimate of each position sigma
(per axis; the attitude at the scenario's 0.1 deg), registered or not, and reconstructed (``fused``); each
line prints the fixed-density F1 (world and aligned, 2 and 5 mm), the mean and largest camera-position error
of the estimate and after registration, and the registration's ICP edges (tried / dropped for a poor fit /
dropped by the gate / kept).  Seeds are the estimator's draws.  ``--icp`` prints instead each ICP edge's
error when started at the exact relative pose; ``--ungated`` keeps every well-fitted edge.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from leafnbv import SCENARIOS_DIR
from leafnbv.scenarios.config.mission import load_scenario
from leafnbv.scenarios.config.plants import load_cloud
from leafnbv.scenarios.evaluation.fixed_density import fixed_density_f1
from leafnbv.scenarios.mission.session import run_mission
from leafnbv.scenarios.mission.setup import flown_reconstruction
from leafnbv.scenarios.mission.planning import REFERENCE_VOXEL
from leafnbv.sim.state_estimate import PoseEstimator, pose_error

PLANTS = {"A": [], "B": ['plant.file=""', 'plant.cultivar="B"', "plant.stage=9", "plant.seed=0"]}


def replay(s, rec, cloud, estimate: str, sigma: float, registration: bool, seed: int, method: str | None = None) -> dict:
    """The mission's frames placed with ``estimate`` (``sigma`` metres per axis for mocap), through the
    scenario's pipeline (its reconstruction ``method`` unless given); the fixed-density F1 and the pose errors."""
    st = dataclasses.replace(s.state, estimate=estimate, mocap_position_sigma=sigma)
    rc = dataclasses.replace(s.reconstruction, registration=registration, method=method or s.reconstruction.method)
    s2 = dataclasses.replace(s, state=st, reconstruction=rc)
    pipe = flown_reconstruction(s2, rec.model, cloud)
    pad = np.asarray(rec.flown_path[0], float)[0]  # where the take-off started: VIO's heading error turns about it
    est = PoseEstimator(st.model(), np.random.default_rng([seed, 2]), pad)
    for f in rec.pipeline.frames:
        pipe.add(f.view, f.frame, est.estimate(f.true, f.distance), f.distance)
    pts, _ = pipe.cloud()
    fd = fixed_density_f1(pts, rec.reference_points, REFERENCE_VOXEL)
    pe = pipe.pose_errors()
    return {"fd": fd, "est": [e["estimate_error_m"] for e in pe], "reg": [e["registered_error_m"] for e in pe],
            "edges": dict(pipe.icp_edges)}


def icp_accuracy(s, rec, cloud) -> list[str]:
    """Per ICP edge the registration would fit on the exact poses: the fit's error against the true relative
    pose (mm at the camera, deg, and the RMS displacement it gives the frame's own points, mm) and the standard
    deviation its information matrix claims (translation at the camera, mm, worst and best direction)."""
    import open3d as o3d

    from leafnbv.scenarios.mission import reconstruction as rc_mod

    reg = o3d.pipelines.registration
    st = dataclasses.replace(s.state, estimate="mocap", mocap_position_sigma=0.0, mocap_attitude_deg=0.0)
    s2 = dataclasses.replace(s, state=st)
    pipe = flown_reconstruction(s2, rec.model, cloud)
    out = []
    for f in rec.pipeline.frames:
        pipe.add(f.view, f.frame, f.true, f.distance)  # exact poses: every frame's down-sampled cloud is built
    fr = pipe.frames
    for k, f in enumerate(fr):
        prev = sorted(range(k), key=lambda j: np.linalg.norm(fr[j].true[:3, 3] - f.true[:3, 3]))[:rc_mod.ICP_NEIGHBOURS]
        for j in prev:
            q = fr[j]
            init = np.linalg.inv(q.true) @ f.true
            res = reg.registration_icp(f.down, q.down, rc_mod.ICP_DISTANCE, init,
                                       reg.TransformationEstimationPointToPlane(reg.TukeyLoss(k=rc_mod.ICP_DISTANCE / 2)),
                                       reg.ICPConvergenceCriteria(max_iteration=20))
            err = np.linalg.inv(init) @ np.asarray(res.transformation)
            info = np.asarray(reg.get_information_matrix_from_point_clouds(f.down, q.down, rc_mod.ICP_DISTANCE,
                                                                            res.transformation))
            info = info / max(res.inlier_rmse, rc_mod.FLOOR_T) ** 2
            cov_t = np.linalg.inv(info)[3:, 3:]
            p = np.asarray(f.down.points)  # the fit's error where the frame's points are (not at its camera)
            moved = np.linalg.norm(p @ err[:3, :3].T + err[:3, 3] - p, axis=1)
            ev = np.sqrt(np.linalg.eigvalsh(cov_t))
            out.append(f"| {k} -> {j} | {res.fitness:.2f} | {1e3 * res.inlier_rmse:.2f} | "
                       f"{1e3 * np.linalg.norm(err[:3, 3]):.2f} | {pose_error(err, np.eye(4))[1]:.3f} | "
                       f"{1e3 * np.sqrt(np.mean(moved ** 2)):.2f} | {1e3 * ev.max():.3f} / {1e3 * ev.min():.3f} |")
    return out


def line(label: str, r: dict) -> str:
    w, a = r["fd"]["world"], r["fd"]["aligned"]
    e, g, k = 1e3 * np.array(r["est"]), 1e3 * np.array(r["reg"]), r["edges"]
    return (f"| {label} | {w['2mm']['f1']:.3f} | {w['5mm']['f1']:.3f} | {a['2mm']['f1']:.3f} | {a['5mm']['f1']:.3f} | "
            f"{e.mean():.2f} / {e.max():.2f} | {g.mean():.2f} / {g.max():.2f} | "
            f"{k['tried']} / {k['low_fitness']} / {k['outside_prior']} / {k['kept']} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plant", default="A", choices=sorted(PLANTS))
    ap.add_argument("--rows", type=int, default=3)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--sigmas-mm", type=float, nargs="*", default=[0.0, 0.25, 0.5, 1.0])
    ap.add_argument("--icp", action="store_true", help="only the ICP edges' accuracy on the exact poses")
    ap.add_argument("--vio", action="store_true", help="also the scenario's VIO estimate, registered and not")
    ap.add_argument("--ungated", action="store_true", help="keep every well-fitted ICP edge (no gate on the prior)")
    ap.add_argument("--method", choices=["raw", "fused", "tsdf"], help="replay through this reconstruction method")
    a = ap.parse_args()
    if a.ungated:
        from leafnbv.scenarios.mission import reconstruction

        reconstruction.GATE_SIGMAS = float("inf")
    base = [f"views.n_rows={a.rows}", 'planner.budget="B1"', "output.meshes=false", 'state.estimate="truth"']
    _, s = load_scenario(SCENARIOS_DIR / "demo.toml", base + PLANTS[a.plant])
    cloud = load_cloud(s.plant)
    rec = run_mission(s, cloud, progress=False)
    print(f"plant {a.plant}: {len(rec.pipeline.frames)} frames, views {rec.sequence}\n", flush=True)
    if a.icp:
        print("| edge (frame -> earlier frame) | fitness | inlier RMSE mm | fit's error at the camera mm | fit's error deg "
              "| fit's error at the points, RMS mm | claimed sigma mm at the camera, worst / best direction |"
              "\n|---|---|---|---|---|---|---|")
        print("\n".join(icp_accuracy(s, rec, cloud)), flush=True)
        return
    print("| poses | fixed 2 mm world | fixed 5 mm world | fixed 2 mm aligned | fixed 5 mm aligned | estimate error "
          "mm, mean / max | registered error mm, mean / max | ICP edges tried / poor fit / gated / kept |", flush=True)
    print("|---|---|---|---|---|---|---|---|", flush=True)
    print(line("exact", replay(s, rec, cloud, "truth", 0.0, False, 0, a.method)), flush=True)
    for sigma in a.sigmas_mm:
        for reg in (True, False):
            for seed in a.seeds:
                r = replay(s, rec, cloud, "mocap", 1e-3 * sigma, reg, seed, a.method)
                label = f"mocap {sigma:g} mm, {'registered' if reg else 'not registered'}, seed {seed}"
                print(line(label, r), flush=True)
    if a.vio:
        for reg in (True, False):
            for seed in a.seeds:
                r = replay(s, rec, cloud, "vio", s.state.mocap_position_sigma, reg, seed, a.method)
                label = f"vio {100 * s.state.vio_drift:g} %, {'registered' if reg else 'not registered'}, seed {seed}"
                print(line(label, r), flush=True)


if __name__ == "__main__":
    main()
