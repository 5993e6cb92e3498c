"""The installed shape of the project: one ``leafnbv`` namespace, imports that point one way, a wheel that runs."""

import ast
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import leafnbv

ROOT = leafnbv.PACKAGE_DIR
LAYERS = ("sim", "planner", "flight", "scenarios")
# what each layer may import of the project (besides itself and the package root's errors / atomicio)
ALLOWED = {"sim": set(), "planner": set(), "flight": {"sim"}, "scenarios": {"sim", "planner", "flight"}}


def _modules():
    for layer in LAYERS:
        for f in sorted((ROOT / layer).rglob("*.py")):
            yield layer, f


def _project_imports(f: Path):
    """(line, dotted name) of every import in ``f`` that names a project module (absolute, or bare)."""
    for node in ast.walk(ast.parse(f.read_text(), str(f))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        else:
            continue
        for n in names:
            if n == "leafnbv" or n.startswith("leafnbv.") or n.split(".")[0] in LAYERS:
                yield node.lineno, n


def test_every_import_names_the_leafnbv_namespace():
    bare = [f"{f.relative_to(ROOT)}:{line} imports {n}" for _, f in _modules() for line, n in _project_imports(f)
            if not n.startswith("leafnbv")]
    assert not bare, "\n".join(bare)


def test_imports_point_one_way():
    wrong = []
    for layer, f in _modules():
        for line, n in _project_imports(f):
            parts = n.split(".")
            if len(parts) > 1 and parts[1] in LAYERS and parts[1] != layer and parts[1] not in ALLOWED[layer]:
                wrong.append(f"{f.relative_to(ROOT)}:{line} ({layer}) imports {n}")
    assert not wrong, "\n".join(wrong)


def _module_name(f: Path) -> str:
    parts = list(f.relative_to(ROOT).with_suffix("").parts)
    return ".".join(["leafnbv", *(parts[:-1] if parts[-1] == "__init__" else parts)])


def _import_graph() -> dict[str, set[str]]:
    """Module -> the project modules it imports, at module or function level (``from a import b`` counts
    ``a.b`` when that is a module, else ``a``)."""
    files = {_module_name(f): f for _, f in _modules()}
    graph = {}
    for name, f in files.items():
        out = set()
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                subs = [f"{node.module}.{a.name}" for a in node.names if f"{node.module}.{a.name}" in files]
                targets = subs or [node.module]
            else:
                continue
            out |= {t for t in targets if t in files and t != name}
        graph[name] = out
    return graph


def test_no_import_circles():
    """Regression (issue 21): config.mission <-> config.offline <-> offline.runner and mission.run -> sweep ->
    mission.run were circles, dodged by imports inside functions; a function-level import counts here too."""
    graph = _import_graph()
    circles = []

    def visit(node, path, on_path, done):
        on_path.add(node)
        path.append(node)
        for nxt in sorted(graph[node]):
            if nxt in on_path:
                circles.append(" -> ".join(path[path.index(nxt):] + [nxt]))
            elif nxt not in done:
                visit(nxt, path, on_path, done)
        path.pop()
        on_path.discard(node)
        done.add(node)

    done: set = set()
    for start in sorted(graph):
        if start not in done:
            visit(start, [], set(), done)
    assert not circles, "\n".join(circles)


def test_planner_needs_only_numpy_scipy_open3d():
    stdlib = set(sys.stdlib_module_names)
    outside = []
    for f in sorted((ROOT / "planner").rglob("*.py")):
        for node in ast.walk(ast.parse(f.read_text())):
            mods = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                [node.module] if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module else [])
            for m in mods:
                top = m.split(".")[0]
                if top not in stdlib and top not in ("numpy", "scipy", "open3d", "leafnbv"):
                    outside.append(f"{f.name}: {m}")
    assert not outside, outside


def test_pyproject_lists_every_package():
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {"leafnbv", "leafnbv.assets"} | {
        "leafnbv." + ".".join(d.relative_to(ROOT).parts) for layer in LAYERS for d in [ROOT / layer, *(ROOT / layer).rglob("*")]
        if d.is_dir() and (d / "__init__.py").exists()}
    assert found == listed, f"not listed: {sorted(found - listed)}; listed but not a package: {sorted(listed - found)}"


def test_import_leafnbv_is_cheap_and_names_the_entry_points():
    code = ("import sys, leafnbv; assert leafnbv.__version__; "
            "assert 'open3d' not in sys.modules and 'pybullet' not in sys.modules, 'heavy import'; "
            "assert leafnbv.PlantCloud.__name__ == 'PlantCloud' and callable(leafnbv.read_plant); "
            "assert callable(leafnbv.load_scenario) and callable(leafnbv.run_mission)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=Path("/"))
    assert done.returncode == 0, done.stderr


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """A wheel built from a copy of the tree and installed (not editable) into a folder of its own."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    skip = shutil.ignore_patterns(".git", ".venv", "runs", "build", "dist", "*.egg-info", "__pycache__", "tests",
                                  "benchmarks", ".pytest_cache", ".hypothesis")
    shutil.copytree(ROOT, src, ignore=skip, symlinks=True)
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    subprocess.run([*pip, "wheel", "--no-deps", "--no-build-isolation", "-w", str(tmp / "dist"), str(src)], check=True,
                   capture_output=True)
    (wheel,) = (tmp / "dist").glob("leafnbv-*.whl")
    target = tmp / "site"
    subprocess.run([*pip, "install", "--no-deps", "--target", str(target), str(wheel)], check=True, capture_output=True)
    return target


def _run_installed(target, args, cwd):
    env = {**os.environ, "PYTHONPATH": str(target)}
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=cwd, env=env, timeout=600)


def test_the_wheel_installs_one_namespace(installed, tmp_path):
    top = sorted(p.name for p in installed.iterdir() if not p.name.endswith((".dist-info", ".data")) and p.name != "bin")  # bin: the console script
    assert top == ["leafnbv"], top
    where = _run_installed(installed, ["-c", "import leafnbv.planner, leafnbv; print(leafnbv.__file__)"], tmp_path)
    assert where.returncode == 0 and where.stdout.startswith(str(installed)), where.stderr
    for generic in ("planner", "sim", "flight", "scenarios"):
        r = _run_installed(installed, ["-c", f"import {generic}"], tmp_path)
        assert r.returncode != 0 and "ModuleNotFoundError" in r.stderr, generic


@pytest.mark.slow
def test_the_installed_package_runs_the_demo(installed, tmp_path):
    """Presets and the bundled plant are package data: a non-editable install flies the demo from anywhere."""
    out = tmp_path / "demo"
    # no figure: the presets and the plant found as package data are the case (the figure cost ~1.5 CPU-s)
    r = _run_installed(installed, ["-m", "leafnbv.scenarios.cli", "--json", "run", "demo", "--out", str(out),
                                   "--set", "views.n_rows=3", "--set", "camera.width=160", "--set", "camera.height=90",
                                   "--set", 'planner.budget="B1"', "--set", "output.meshes=false",
                                   "--set", "output.rrd=false", "--set", "output.figure=false"], tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert '"status": "COMPLETED"' in r.stdout and (out / "summary.json").exists()


def test_the_installed_package_makes_the_nbv_environment(installed, tmp_path):
    """issue 27: after a (non-editable) install, Gymnasium makes leafnbv/PlantNBV-v0 by its id."""
    code = ("import gymnasium, leafnbv.scenarios.gym; "
            "env = gymnasium.make('leafnbv/PlantNBV-v0', budget='B1'); "
            "env2 = gymnasium.make('leafnbv.scenarios.gym:leafnbv/PlantNBV-v0'); "
            "print(type(env.unwrapped).__module__, env.action_space.n, env2.observation_space.shape)")
    r = _run_installed(installed, ["-c", code], tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.split() == ["leafnbv.scenarios.gym.env", "24", "(147,)"], r.stdout
