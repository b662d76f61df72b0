"""The package's data: the MJCF models and the bundled scenarios, found with `importlib.resources`.

The repository keeps them in its top-level `models/` and `scenarios/` folders; `cell/_data/models` and
`cell/_data/scenarios` link to them, and a wheel carries them there as package data. So the same lookup
works from a checkout, an editable install and an installed wheel, from any working folder.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from cell.config import load_toml
from cell.errors import ConfigError, ModelError

#: Suffix of a bundled scenario file.
SCENARIO_SUFFIX = ".toml"


def _data(name: str) -> Path:
    """A folder of the package's data as a file-system path (MuJoCo and trimesh read real files)."""
    folder = resources.files("cell") / "_data" / name
    if not isinstance(folder, Path) or not folder.is_dir():
        raise ModelError(f"the package data folder cell/_data/{name} is missing; reinstall cell (pip install .)")
    return folder


def models_path() -> Path:
    """The folder of the MJCF models, one sub-folder per machine (`models/<machine>/<machine>.xml`)."""
    return _data("models")


def convex_path() -> Path:
    """The folder of pre-built convex decompositions (`cell.mandrels.convex`) of the bundled and the test
    family's meshes: read-only cache entries, so a fresh install does not decompose them again."""
    return _data("convex")


def scenarios_path() -> Path:
    """The folder of the bundled scenario files and their meshes."""
    return _data("scenarios")


def scenario_names() -> tuple[str, ...]:
    """Names of the bundled scenarios (their file stems), sorted."""
    return tuple(sorted(p.stem for p in scenarios_path().glob(f"*{SCENARIO_SUFFIX}")))


def scenario(name: str) -> Path:
    """The bundled scenario file `name` (``bowl`` or ``bowl.toml``).

    Raises:
        ConfigError: No bundled scenario has that name; the message lists the names there are.
    """
    stem = name.removesuffix(SCENARIO_SUFFIX)
    if stem not in scenario_names():
        raise ConfigError(
            None, "scenario", name, f"an existing scenario file or a bundled name: {', '.join(scenario_names())}"
        )
    return scenarios_path() / f"{stem}{SCENARIO_SUFFIX}"


def find_scenario(name_or_path: str | Path) -> Path:
    """The scenario file a command line names: an existing path wins, otherwise a bundled name.

    Raises:
        ConfigError: Neither a file nor a bundled name.
    """
    path = Path(name_or_path)
    try:
        if path.is_file():
            return path
    except OSError:  # a name the filesystem cannot hold (too long, bad bytes) is not a file here
        pass
    return scenario(str(name_or_path))


def scenario_description(path: Path) -> str:
    """The top-level ``description`` of a scenario file ("-" when it has none).

    Raises:
        ConfigError: The file cannot be read or is not valid TOML.
    """
    return str(load_toml(path).get("description", "-"))
