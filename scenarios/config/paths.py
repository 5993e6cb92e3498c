"""Where the files a scenario names are looked for: scenario presets and plant files."""

from __future__ import annotations

from pathlib import Path

from leafnbv import PACKAGE_DIR, SCENARIOS_DIR
from leafnbv.scenarios.config.schema import ConfigError


def resolve_scenario_path(path) -> Path:
    """A scenario path as given, or a preset's name (``demo``, ``demo.toml``, ``sweeps/paper``) among the
    installed presets; unknown names are returned as given (reading them then says what is missing)."""
    p = Path(path)
    if p.exists() or p.is_absolute():
        return p
    for cand in (SCENARIOS_DIR / p, SCENARIOS_DIR / p.with_suffix(".toml"), SCENARIOS_DIR / "sweeps" / p.with_suffix(".toml")):
        if cand.is_file():
            return cand
    return p


def resolve_plant_file(file: str, where: str = "[plant] file") -> Path:
    """An absolute path for a plant file named in a scenario: as given (from the working directory), else
    from the package root (the repository root in a checkout), where the bundled ``assets/`` sit."""
    p = Path(file)
    for cand in ([p] if p.is_absolute() else [Path.cwd() / p, PACKAGE_DIR / p]):
        if cand.is_file():
            return cand.resolve()
        if cand.is_dir():
            raise ConfigError(f"{where}: {cand} is a folder, not a plant file (.xyz or .ply)")
    raise ConfigError(f"{where}: plant file {file!r} not found (relative paths are tried from the working "
                      f"directory and from {PACKAGE_DIR})")
