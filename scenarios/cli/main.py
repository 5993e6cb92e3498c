"""The ``leafnbv`` command line.

Only argument parsing and printing live here; every job is a function in
another module.  Errors that a user can fix (a bad file, a bad value) are
printed as one ``error:`` line with exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from leafnbv.planner.hpr import VisibilityError
from leafnbv.scenarios.config.offline import ConfigError

try:  # MAVLink errors are user-facing too (a SITL that does not answer)
    from leafnbv.flight.mavlink.link import MavlinkConnectError, MavlinkRejected, MavlinkTimeout
except ImportError:  # pragma: no cover
    MavlinkConnectError = MavlinkRejected = MavlinkTimeout = ConfigError
from leafnbv.sim.plant.io import PlantFileError
from leafnbv.sim.plant.stages import N_STAGES

from leafnbv.scenarios.sweep.executors import ExecutorError  # noqa: E402
from leafnbv.scenarios.sweep.store import StoreError  # noqa: E402

USER_ERRORS = (ExecutorError, StoreError, PlantFileError, VisibilityError, ConfigError, ValueError, FileNotFoundError, MavlinkTimeout, MavlinkRejected,
               MavlinkConnectError)


def _print_table(d: dict, indent: int = 0) -> None:
    pad = " " * indent
    for k, v in d.items():
        if isinstance(v, dict):
            print(f"{pad}{k}:")
            _print_table(v, indent + 2)
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            print(f"{pad}{k}: {len(v)} rows")
        else:
            print(f"{pad}{k}: {v}")


def _cmd_plant_generate(a) -> dict:
    from leafnbv.scenarios.cli.plant_jobs import generate

    return generate(a.cultivar, a.stage, a.seed, Path(a.output), a.voxel, a.decimals)


def _cmd_plant_info(a) -> dict:
    from leafnbv.scenarios.cli.plant_jobs import info

    return info(Path(a.file), occlusion=not a.no_occlusion)


def _cmd_plant_mesh(a) -> dict:
    from leafnbv.scenarios.cli.plant_jobs import mesh
    from leafnbv.sim.plant.meshing import MeshParams

    params = MeshParams.paper() if a.paper else MeshParams(depth=a.depth)
    out = Path(a.out) if a.out else Path(a.file).with_suffix("").with_name(Path(a.file).stem + "_meshes")
    s = mesh(Path(a.file), out, params)
    print(f"wrote {s['leaves']} leaf meshes to {out}/ (meshes.csv, meshes.json, leaf_*.obj)")
    return {k: v for k, v in s.items() if k != "leaves_detail"}


def _cmd_offline(a) -> dict:
    from leafnbv.scenarios.config.offline import load_offline
    from leafnbv.scenarios.offline.runner import run_offline
    from leafnbv.scenarios.report.tables import write_reports

    overrides = list(a.set or [])
    if a.visibility:
        overrides.append(f'visibility.model="{a.visibility}"')
    scenario = load_offline(a.scenario, overrides)
    if a.plants_dir:
        import dataclasses

        scenario = dataclasses.replace(scenario, plants=dataclasses.replace(scenario.plants, plants_dir=a.plants_dir))
    rows = run_offline(scenario, Path(a.out), progress=not a.json)
    files = write_reports(rows, Path(a.out))
    print(f"{len(rows)} runs in {a.out}/runs/; tables and figure in {a.out}/")
    return {"runs": len(rows), **files}


def _cmd_validate(a) -> dict:
    from leafnbv.scenarios.validate.visibility import validate_plant
    from leafnbv.sim.plant.io import read_plant

    out = Path(a.out or f"runs/validate/{Path(a.plant).stem}")
    s = validate_plant(read_plant(a.plant), out, hpr_radius=a.radius, tolerance=a.tolerance,
                       rrd=Path(a.rrd) if a.rrd else None, planner_effect=not a.no_planner, progress=not a.json)
    if not a.json:
        print(f"{'view':>4} {'IoU':>6} {'prec':>6} {'recall':>6} {'IoU(frustum)':>12}")
        import csv

        with open(out / "views.csv") as fh:
            for r in csv.DictReader(fh):
                print(f"{r['view']:>4} {float(r['iou']):6.3f} {float(r['precision']):6.3f} {float(r['recall']):6.3f} "
                      f"{float(r['iou_frustum']):12.3f}")
    print(f"wrote {out}/views.csv, leaves.csv, validation.json" + (f"; recording {a.rrd} (open with: rerun {a.rrd})" if a.rrd else ""))
    return {k: v for k, v in s.items() if k not in ("radius_sweep", "planner_effect", "intrinsics")} | {
        "radius_sweep": {str(r["radius"]): round(r["mean_iou"], 4) for r in s["radius_sweep"]},
        "planner_effect": [{k: r[k] for k in ("budget", "same_sequence", "f1_hpr_planned", "f1_render_planned")}
                           for r in s["planner_effect"]]}


def _cmd_visibility_sweep(a) -> dict:
    from leafnbv.scenarios.validate.sweep import run_sweep, write_sweep_report

    rows = run_sweep(Path(a.out), tuple(a.cultivars), tuple(a.stages), a.seed, progress=not a.json)
    return {"plants": len(rows), **write_sweep_report(rows, Path(a.out))}


def _cmd_fly_route(a) -> dict:
    from leafnbv.scenarios.cli.fly_route import fly_route
    from leafnbv.sim.plant.io import read_plant

    try:
        views = [int(x) for x in a.views.split(",") if x.strip()]
    except ValueError:
        raise ValueError(f"--views must be comma-separated view indices, got {a.views!r}") from None
    summary, _ = fly_route(read_plant(a.plant), views, rrd=Path(a.rrd) if a.rrd else None)
    if not a.json:
        print(f"{'from':>4} {'to':>4} {'chord m':>8} {'planned m':>9} {'flown m':>8} {'max err mm':>10}")
        for r in summary["per_view"]:
            print(f"{r['from']:>4} {r['to']:>4} {r['chord_m']:8.3f} {r['planned_m']:9.3f} {r['flown_m']:8.3f} "
                  f"{1e3 * r['max_tracking_error_m']:10.1f}")
        if a.rrd:
            print(f"Rerun recording: {a.rrd} (open with: rerun {a.rrd})")
    return summary if a.json else {k: v for k, v in summary.items() if k != "per_view"}


def _cmd_run(a) -> dict:
    from leafnbv.scenarios.mission.run import run_scenario

    out = Path(a.out or f"runs/{Path(a.scenario).stem}")
    s = run_scenario(a.scenario, a.set or [], out, rrd=a.rrd, spawn=a.spawn, progress=not a.json)
    if "n_views" in s:  # a mission
        print(f"{s['status']}: {s['n_views']} views, flown {s['flown_tour_m']:.3f} m of {s['budget_m']:.3f} m "
              f"({s['budget_used_pct']:.1f} %), F1 {100 * (s['f1'] or 0):.2f} %")
        print(f"outputs in {out}/ (summary.json, steps.csv, reconstruction.ply, meshes/, mission.png"
              + (", mission.rrd)" if (out / "mission.rrd").exists() else ")"))
        if (out / "mission.rrd").exists():
            print(f"Rerun recording: {out}/mission.rrd  (open it with: rerun {out}/mission.rrd)")
        return {k: s[k] for k in ("status", "detail", "plant", "n_views", "views", "budget_m", "chord_total_m",
                                  "planned_total_m", "flown_tour_m", "budget_used_pct", "f1", "timings_s")}
    return s


def _cmd_compare(a) -> None:
    from leafnbv.scenarios.mission.run import compare

    print(compare(a.runs))


def _cmd_sweep(a) -> dict:
    from leafnbv.scenarios.sweep.driver import run_sweep, sweep_status

    if len(a.target) == 2 and a.target[0] == "status":
        return sweep_status(a.target[1], a.out, a.set or [])
    if len(a.target) != 1 or a.target[0] == "status":
        raise ValueError("use: leafnbv sweep SPEC [options]  or  leafnbv sweep status SPEC")
    r = run_sweep(a.target[0], a.out, a.executor, a.workers, a.scheduler, a.retry_failed, a.set or [],
                  progress=not a.json)
    if r["pending"] or r["failed"]:
        print(f"{r['done']} of {r['runs']} runs done, {r['failed']} failed, {r['pending']} pending"
              + (" (run again with --retry-failed to retry the failures)" if r["failed"] else ""), file=sys.stderr)
    return r


def _cmd_report(a) -> dict:
    from leafnbv.scenarios.sweep.driver import sweep_report

    return sweep_report(a.spec, a.out, a.set or [])


def _cmd_mavlink_export(a) -> dict:
    from leafnbv.scenarios.mavlink.dry_run import export

    return export(a.scenario, Path(a.output), a.frame, overrides=a.set or [])


def _cmd_mavlink_dry_run(a) -> dict:
    from leafnbv.flight.mavlink.faults import Faults
    from leafnbv.scenarios.mavlink.dry_run import dry_run

    out = Path(a.out or f"runs/dry_run_{Path(a.scenario).stem}")
    s = dry_run(a.scenario, out, a.connect, Faults(loss=a.loss, duplicate=a.duplicate, reorder=a.reorder),
                overrides=a.set or [])
    print(f"dry-run: {s['items_reached']}/{s['mission_items']} items reached, {s['captures_made'] or s['captures_reported']} "
          f"captures; planned {s['planned_path_m']:.3f} m, flown {s['flown_path_telemetry_m']:.3f} m (telemetry); "
          f"tlog {s['tlog']}")
    return s


def _cmd_demo(a) -> dict:
    from leafnbv.scenarios.cli.plant_jobs import demo

    s = demo(Path(a.out))
    print(f"outputs in {a.out}/ (summary.json, meshes/, validation/)")
    print(f"Rerun recording: {a.out}/validation.rrd  (open it with: rerun {a.out}/validation.rrd)")
    return s


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="leafnbv", description="Plan, fly and validate UAV next-best-view scans of plants.")
    p.add_argument("--json", action="store_true", help="print results as JSON instead of a table")
    sub = p.add_subparsers(dest="command", required=True)

    plant = sub.add_parser("plant", help="generate, inspect and mesh plant clouds").add_subparsers(dest="plant_cmd", required=True)
    g = plant.add_parser("generate", help="generate a labelled strawberry plant (LAST-Straw format)")
    g.add_argument("--cultivar", choices=["A", "B"], default="A", help="A: like A2 (fewer, larger leaves); B: like B1")
    g.add_argument("--stage", type=int, choices=range(1, N_STAGES + 1), metavar=f"1..{N_STAGES}", default=7)
    g.add_argument("--seed", type=int, default=0)
    g.add_argument("--voxel", type=float, default=None, help="downsample to this voxel size, metres")
    g.add_argument("--decimals", type=int, default=6, help="digits after the millimetre point in .xyz (default 6)")
    g.add_argument("-o", "--output", required=True, help="output file (.xyz millimetres, or .ply)")
    g.set_defaults(func=_cmd_plant_generate)

    i = plant.add_parser("info", help="points, classes, leaves, extent and an occlusion estimate")
    i.add_argument("file")
    i.add_argument("--no-occlusion", action="store_true", help="skip the (slower) HPR occlusion estimate")
    i.set_defaults(func=_cmd_plant_info)

    m = plant.add_parser("mesh", help="Poisson mesh per leaf: OBJ files and a summary")
    m.add_argument("file")
    m.add_argument("-o", "--out", default=None, help="output folder (default: FILE_meshes/)")
    m.add_argument("--depth", type=int, default=9, help="Poisson depth (default 9)")
    m.add_argument("--paper", action="store_true", help="the paper's metric setting: 5 %% density filter, no trim")
    m.set_defaults(func=_cmd_plant_mesh)

    o = sub.add_parser("offline", help="the paper's offline experiments: plants x budgets x methods")
    o.add_argument("scenario", help="scenario TOML, e.g. scenarios/paper.toml")
    o.add_argument("--out", default="runs/offline", help="output folder; a rerun resumes what is there")
    o.add_argument("--plants-dir", default=None, help="run the real LAST-Straw files in this folder")
    o.add_argument("--visibility", choices=["hpr", "render"], default=None,
                   help="visibility model the planner predicts with (default: the scenario's, hpr)")
    o.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE", help="override a scenario value")
    o.set_defaults(func=_cmd_offline)

    v = sub.add_parser("validate-visibility", help="HPR against the rendered depth camera, per view and leaf")
    v.add_argument("plant", help="plant file (.xyz or .ply)")
    v.add_argument("--out", default=None, help="output folder (default runs/validate/PLANT)")
    v.add_argument("--rrd", default=None, help="write a Rerun recording here")
    v.add_argument("--radius", type=float, default=50.0, help="HPR radius, metres (the paper's 50)")
    v.add_argument("--tolerance", type=float, default=0.004, help="depth agreement tolerance, metres")
    v.add_argument("--no-planner", action="store_true", help="skip the planner-effect comparison")
    v.set_defaults(func=_cmd_validate)

    vs = sub.add_parser("visibility-sweep", help="validate-visibility over cultivars and stages: table and plot")
    vs.add_argument("--out", default="runs/visibility_sweep")
    vs.add_argument("--cultivars", nargs="+", default=["A", "B"], choices=["A", "B"])
    vs.add_argument("--stages", nargs="+", type=int, default=list(range(1, 15)))
    vs.add_argument("--seed", type=int, default=0)
    vs.set_defaults(func=_cmd_visibility_sweep)

    f = sub.add_parser("fly-route", help="fly a route of candidate views in pybullet: planned vs flown length")
    f.add_argument("plant", help="plant file (.xyz or .ply)")
    f.add_argument("--views", required=True, help="comma-separated candidate view indices, e.g. 0,5,9")
    f.add_argument("--rrd", default=None, help="write a Rerun recording of the flight here")
    f.set_defaults(func=_cmd_fly_route)

    r = sub.add_parser("run", help="run a scenario: a closed-loop mission, a closed-loop grid or the offline grid")
    r.add_argument("scenario", help="scenario TOML, e.g. scenarios/demo.toml")
    r.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE", help="override a scenario value")
    r.add_argument("--out", default=None, help="output folder (default runs/SCENARIO)")
    r.add_argument("--rrd", action=argparse.BooleanOptionalAction, default=None, help="write mission.rrd (default: the scenario's)")
    r.add_argument("--spawn", action="store_true", help="open the Rerun viewer instead of writing a file")
    r.set_defaults(func=_cmd_run)

    cmp_ = sub.add_parser("compare", help="side-by-side table of run folders")
    cmp_.add_argument("runs", nargs="+", help="run folders holding summary.json")
    cmp_.set_defaults(func=_cmd_compare)

    sw = sub.add_parser("sweep", help="run a sweep (scenario + axes) on processes or a Dask cluster; resumable",
                        description="leafnbv sweep SPEC runs (or resumes) a sweep; leafnbv sweep status SPEC counts "
                                    "done / failed / pending runs in its store.")
    sw.add_argument("target", nargs="+", metavar="[status] SPEC", help="a sweep TOML (or any scenario TOML)")
    sw.add_argument("--out", default=None, help="sweep folder: sweep.sqlite and runs/<id>/ (default runs/SPEC)")
    sw.add_argument("--executor", choices=["auto", "inprocess", "process", "dask"], default="auto",
                    help="auto: dask with --scheduler, else a process pool (in-process with --workers 1)")
    sw.add_argument("--workers", type=int, default=2, help="processes, or LocalCluster workers (default 2)")
    sw.add_argument("--scheduler", default=None, help="a Dask scheduler, e.g. tcp://host:8786 (needs leafnbv[dask])")
    sw.add_argument("--retry-failed", action="store_true", help="run the runs that failed before again")
    sw.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE", help="override a base scenario value")
    sw.set_defaults(func=_cmd_sweep)

    rp = sub.add_parser("report", help="paper-style tables, F1 figure and a CSV of a sweep, from its store")
    rp.add_argument("spec", help="the sweep TOML")
    rp.add_argument("--out", default=None, help="sweep folder (default runs/SPEC)")
    rp.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE")
    rp.set_defaults(func=_cmd_report)

    mv = sub.add_parser("mavlink", help="MAVLink: export a planned scan, dry-run it against a (simulated) vehicle")
    mvs = mv.add_subparsers(dest="mavlink_cmd", required=True)
    ex = mvs.add_parser("export", help="write the scenario's planned scan as a QGC WPL 110 mission")
    ex.add_argument("scenario")
    ex.add_argument("-o", "--output", required=True, help="mission file (.waypoints)")
    ex.add_argument("--frame", choices=["global", "local"], default="global")
    ex.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE")
    ex.set_defaults(func=_cmd_mavlink_export)
    dr = mvs.add_parser("dry-run", help="upload, verify, arm and fly the scan over MAVLink")
    dr.add_argument("scenario")
    dr.add_argument("--connect", default=None, help="an external SITL, e.g. udpin:127.0.0.1:14550 (default: start "
                    "the simulated vehicle)")
    dr.add_argument("--loss", type=float, default=0.0, help="drop this fraction of packets each way")
    dr.add_argument("--duplicate", type=float, default=0.0)
    dr.add_argument("--reorder", type=float, default=0.0)
    dr.add_argument("--out", default=None)
    dr.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE")
    dr.set_defaults(func=_cmd_mavlink_dry_run)

    d = sub.add_parser("demo", help="plant-layer demo: describe, mesh and validate the bundled plant")
    d.add_argument("--out", default="runs/demo")
    d.set_defaults(func=_cmd_demo)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        result = args.func(args)
    except USER_ERRORS as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted: results written so far are kept", file=sys.stderr)
        return 130
    if result is not None:
        if args.json:
            print(json.dumps(result, indent=2))
        else:
            _print_table(result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
