"""The post-processor registry: `export` writes a results folder's program through a post, `load` reads an
export back through the same post's parser.

Every export holds, besides the post's own files, what the replay needs to judge the program on the same
cell (docs/program-format.md): `program.json` (frames, units, controllers, setpoints, the scenario's
digest, the software version, the files), `scenario.toml` and the files it names (the cell and the check
tolerances), `path.csv` (the laid tool path, for the process checks and the tow events), `reference.csv`
(the original run's tool-in-mandrel pose at every logged row) and `original_summary.json`.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cell.errors import ConfigError
from cell.export import denso, neutral, pvt, tables
from cell.export.program import FORMAT, Context, Exported, digest, header

REFERENCE_COLUMNS = ["t_s", "x_mm", "y_mm", "z_mm", "qw", "qx", "qy", "qz"]


@dataclass(frozen=True)
class Post:
    """A post-processor: its files' writer and their parser, and one line on what it targets."""

    write: Callable[[Exported, Path], dict[str, object]]
    read: Callable[[Path, dict], Exported]
    target: str


POSTS: dict[str, Post] = {
    "json": Post(neutral.write, neutral.read, "the neutral format: PVT tables per axis group and events.csv"),
    "denso": Post(denso.write, denso.read, "PacScript for the VP6242's RC8-class controller, platform.pvt"),
    "pvt": Post(pvt.write, pvt.read, "PVT tables for multi-axis controllers: platform.pvt and arm.pvt"),
}


def post(name: str) -> Post:
    """The post called `name`."""
    if name not in POSTS:
        raise ConfigError(None, "--post", name, "one of " + ", ".join(POSTS))
    return POSTS[name]


def export(exported: Exported, ctx: Context, name: str, out: Path) -> dict[str, object]:
    """Write `exported` through the post `name` into the folder `out` (already created); returns program.json."""
    files = post(name).write(exported, out)
    sc = ctx.scenario
    (out / "scenario.toml").write_text(sc.text)
    for source, rel in inputs_of(ctx):
        target = out / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(source, target)
    ctx.path.save(out / "path.csv")
    log = ctx.log
    ref = np.hstack([log["t"][:, None], 1e3 * log["rel_pos"], log["rel_quat"]])
    tables.write_csv(out / "reference.csv", REFERENCE_COLUMNS, ref, [6, 6, 6, 6, 12, 12, 12, 12])
    (out / "original_summary.json").write_text(json.dumps(ctx.summary, indent=2) + "\n")
    files.update(
        {
            "scenario": "scenario.toml",
            "path": "path.csv",
            "reference": "reference.csv",
            "original_summary": "original_summary.json",
        }
    )
    head = header(exported, ctx, name, files)
    (out / "program.json").write_text(json.dumps(head, indent=2) + "\n")
    return head


def inputs_of(ctx: Context) -> list[tuple[Path, Path]]:
    """The files the scenario copy names (a mesh, an external path) that lie in the results folder: each
    with its path relative to the folder, where the scenario copy finds it."""
    root = ctx.folder.resolve()
    files = (
        *ctx.scenario.mandrel.source_files(),
        *(() if ctx.scenario.path_file is None else (ctx.scenario.path_file,)),
    )
    out = []
    for f in files:
        p = Path(f).resolve()
        if root in p.parents and p.is_file():
            out.append((p, p.relative_to(root)))
    return out


def load(folder: Path) -> tuple[dict, Exported]:
    """Read an export: its `program.json` and its program, through the parser of the post that wrote it.

    Raises:
        ConfigError: No `program.json`, an unknown format or post, or a program file that does not parse.
    """
    folder = Path(folder)
    try:
        head = json.loads((folder / "program.json").read_text())
    except (OSError, ValueError) as exc:
        raise ConfigError(
            str(folder), "program.json", "unreadable", f"an export written by `cell export` ({exc})"
        ) from None
    if not isinstance(head, dict) or head.get("format") != FORMAT:
        raise ConfigError(
            str(folder / "program.json"), "format", head.get("format") if isinstance(head, dict) else head, FORMAT
        )
    sc_text = (folder / "scenario.toml").read_text(encoding="utf-8-sig")
    if digest(sc_text) != head["scenario"]["sha256"]:
        raise ConfigError(
            str(folder / "scenario.toml"),
            "sha256",
            digest(sc_text)[:12],
            f"{head['scenario']['sha256'][:12]} (program.json): the scenario the program was written for",
        )
    return head, post(str(head.get("post"))).read(folder, head)


def reference(folder: Path) -> dict[str, np.ndarray]:
    """The original run's logged tool-in-mandrel pose: t (N,) [s], pos (N, 3) [m], quat (N, 4)."""
    data, _ = tables.read_csv(folder / "reference.csv", REFERENCE_COLUMNS)
    return {"t": data[:, 0], "pos": 1e-3 * data[:, 1:4], "quat": data[:, 4:8]}
