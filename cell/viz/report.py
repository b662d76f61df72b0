"""Run reports: the video, the figures and a self-contained `report.html` in a results folder.

Everything here reads what `cell.study.pipeline.write` put in the folder (`log.npz`, `path.npz`, `summary.json`,
`scenario.toml`), so a live `cell run` and a later `cell render DIR` make the same files from the same
data. Files are replaced atomically: each is written to a hidden temporary name in the folder, then
renamed.
"""

from __future__ import annotations

import base64
import contextlib
import dataclasses
import html
import json
import os
import zipfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import imageio.v2 as imageio
import mujoco
import numpy as np

from cell import __version__
from cell.errors import ConfigError, ModelError
from cell.layup.paths import ToolPath, quality
from cell.layup.quality import Sheet
from cell.output import MANIFEST, file_digest, read_manifest
from cell.sim.workcell import compile_cell
from cell.study import pipeline, scenario
from cell.study.scenario import Output, Scenario
from cell.viz import plots, replay
from cell.viz.render import PRESETS, Recording, Renderer, TowTimeline, laid_tows, write_video

if TYPE_CHECKING:
    from cell.study.pipeline import Outcome

#: File names inside a results folder.
VIDEO = "video.mp4"
REPORT = "report.html"
PLOTS = "plots"
#: Stills of the finished layup in every camera preset (the paper's simulation views).
VIEWS = "views.png"

#: Caption of each figure, by file name.
CAPTIONS = {
    VIEWS: "The cell when the last tow is laid: overview, roller close-up and the view along the platform "
    "normal. Placed tows are drawn on the mandrel, one colour per ply, every other course darker.",
    "arm_joints.png": "Arm joints J1-J6 as MuJoCo reached them (solid) and as commanded (dashed), and the "
    "commanded minus reached difference. Grey bands: the roller is laying tow.",
    "platform_joints.png": "Platform crank angles and the rotary stage angle, reached and commanded.",
    "errors.png": "Roller normal error, tracking error and contact distance error while laying tow, from the "
    "simulated sensors, with the scenario's tolerances.",
    "layup.png": "The layup as laid: the mandrel surface coloured by how many laid courses cover it (gap, one "
    "course, overlap), with the laid centre lines; and the centre lines coloured by the roller's "
    "normal error.",
}


@contextlib.contextmanager
def replacing(path: Path) -> Iterator[Path]:
    """Yield a temporary path next to `path`; on success it replaces `path`, on error it is removed.

    The temporary name keeps the suffix, which writers such as imageio's choose their format by.
    """
    tmp = path.with_name(f".{path.stem}.partial{path.suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


#: Files a render re-creates: they may change or be missing; every other file must match the manifest.
_REGENERATED = (VIDEO, REPORT)
#: Errors numpy, zipfile and json raise on a damaged file.
_DAMAGED = (OSError, ValueError, KeyError, EOFError, TypeError, zipfile.BadZipFile)


def _bad(folder: Path, name: str, what: str) -> ConfigError:
    return ConfigError(None, "DIR", str(folder), f"an untouched `cell run` results folder ({name} {what})")


def check_folder(folder: str | Path) -> dict:
    """Check that a results folder is whole and its files belong together; return its `summary.json`.

    Every file `manifest.json` lists (except the video and report, which a render re-creates) must be
    there with the SHA-256 the run recorded, so an edited, truncated, swapped or missing log, path, summary
    or scenario is refused.

    Raises:
        ConfigError: Not a results folder, a file missing or changed, or a summary that is not a JSON object.
    """
    folder = Path(folder)
    manifest = read_manifest(folder)
    if manifest is None:
        raise ConfigError(None, "DIR", str(folder), f"a results folder written by `cell run` (with a cell {MANIFEST})")
    files = manifest["files"]
    for name in ("summary.json", "scenario.toml", "path.npz"):
        if name not in files:
            raise _bad(folder, name, f"is not in {MANIFEST}")
    for name, digest in sorted(files.items()):
        if name in _REGENERATED or name.startswith(f"{PLOTS}/"):
            continue
        path = folder / name
        if not path.is_file():
            raise _bad(folder, name, "is missing")
        try:
            same = file_digest(path) == digest
        except OSError as exc:
            raise _bad(folder, name, f"cannot be read: {exc.strerror}") from None
        if not same:
            raise _bad(folder, name, f"was changed after the run: its SHA-256 differs from {MANIFEST}")
    try:
        summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    except (*_DAMAGED, UnicodeDecodeError):
        raise _bad(folder, "summary.json", "is not valid JSON") from None
    if not isinstance(summary, dict):
        raise _bad(folder, "summary.json", "is not a JSON object")
    return summary


def load(folder: str | Path) -> Scenario:
    """The scenario of a results folder, as it was run (the `--mode` override from `summary.json`).

    The folder is checked first (`check_folder`). Its `scenario.toml` is a copy; a mesh it names by a
    relative path is looked up next to the original file (`summary.json` "file") when the copy does not
    resolve it and that file is unchanged.

    Raises:
        ConfigError: The folder is not a whole `cell run` results folder, or its scenario cannot be loaded.
    """
    folder = Path(folder)
    summary = check_folder(folder)
    mode = summary.get("mode")
    mode = mode if isinstance(mode, str) else None
    copy = folder / "scenario.toml"
    try:
        return scenario.load(copy, mode=mode)
    except (ConfigError, ModelError):
        original = Path(str(summary.get("file", "")))
        if original.is_file() and original.read_bytes() == copy.read_bytes():
            return scenario.load(original, mode=mode)
        raise


def load_log(path: Path, nq: int) -> Recording:
    """Read a run's `log.npz` (no pickles) and check it fits a model of `nq` positions.

    Raises:
        ConfigError: The file is damaged, lacks an array, has no rows, rows of different lengths, the
            wrong number of positions or non-finite values.
    """
    folder, name = path.parent, path.name
    # Every field without a default is required; `tow_on` is absent from logs written before tows were logged.
    required = tuple(k for k, f in Recording.__dataclass_fields__.items() if f.default is dataclasses.MISSING)
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in required if k not in z.files]
            if missing:
                raise _bad(folder, name, f"lacks {', '.join(missing)}")
            present = [k for k in Recording.__dataclass_fields__ if k in z.files]
            arrays = {k: np.asarray(z[k]) for k in present}
    except _DAMAGED:
        raise _bad(folder, name, "is damaged or not a numpy archive without pickles") from None
    rows = {len(a) if a.ndim else -1 for a in arrays.values()}
    if len(rows) != 1 or rows in ({-1}, {0}):
        raise _bad(folder, name, "has no rows, or arrays of different lengths")
    qpos = arrays["qpos"]
    if qpos.ndim != 2 or qpos.shape[1] != nq:
        raise _bad(folder, name, f"has qpos of shape {qpos.shape}; the scenario's model has nq = {nq}")
    for k, a in arrays.items():
        if a.dtype.kind == "f" and not np.isfinite(a).all():
            raise _bad(folder, name, f"has NaN or inf in {k}")
    return Recording.of(arrays)


def load_path(path: Path) -> ToolPath:
    """Read a results folder's `path.npz`; a damaged file is a ConfigError."""
    try:
        return ToolPath.load(path)
    except _DAMAGED:
        raise _bad(path.parent, path.name, "is damaged") from None


def tow_timeline(rec: Recording, sc: Scenario, planned: ToolPath) -> TowTimeline:
    """The placed-tow overlay of a run: its courses, one strip per tow, coloured by ply."""
    ply_of = dict(zip(planned.course.tolist(), planned.ply.tolist(), strict=True))
    return laid_tows(rec, sc.layup.course_width, sc.layup.tows, sc.mandrel, ply_of)


def render_video(
    folder: str | Path, sc: Scenario, output: Output | None = None, progress: Callable[[float], None] | None = None
) -> int:
    """Render `video.mp4` and `plots/views.png` of a results folder from its `log.npz`.

    Args:
        folder: The results folder.
        sc: Its scenario (`load`).
        output: Size, frame rate, camera and speed-up; default the scenario's `[output]`.
        progress: Called with the fraction of frames done.

    Returns:
        The number of frames written.
    """
    folder = Path(folder)
    output = output or sc.output
    if not (folder / "log.npz").is_file():
        raise ConfigError(None, "DIR", str(folder), "a results folder with log.npz (a run that was simulated)")
    model = compile_cell(pipeline.cell_config(sc)).model
    rec = load_log(folder / "log.npz", model.nq)
    overlay = tow_timeline(rec, sc, load_path(folder / "path.npz"))
    with replacing(folder / VIDEO) as tmp:
        n = write_video(
            tmp,
            model,
            rec,
            overlay,
            width=output.width,
            height=output.height,
            fps=output.fps,
            preset=output.camera,
            speedup=output.speedup,
            progress=progress,
        )
    (folder / PLOTS).mkdir(exist_ok=True)
    with replacing(folder / PLOTS / VIEWS) as tmp:
        write_views(tmp, model, rec, overlay)
    return n


def write_views(
    path: Path, model: Any, rec: Recording, overlay: TowTimeline, width: int = 480, height: int = 360
) -> None:
    """A PNG of the state at the last layup row in every preset, side by side."""
    lay = np.flatnonzero(rec.layup)
    k = int(lay[-1]) if len(lay) else len(rec.t) - 1
    data = mujoco.MjData(model)
    data.qpos[:] = rec.qpos[k]
    mujoco.mj_forward(model, data)
    tows = overlay.at(float(rec.t[k]))
    with Renderer(model, width, height) as r:
        images = [r.render(data, p, tows=tows, mandrel_pose=rec.mandrel_pose(k)) for p in PRESETS]
    imageio.imwrite(path, np.concatenate(images, axis=1), format="PNG")


def write_plots(folder: str | Path, sc: Scenario, sheet: Sheet | None = None) -> list[Path]:
    """Write `plots/*.png` from the folder's log and path (nothing when the run was not simulated); the
    defect maps from ``sheet`` when given (the run's `TowQuality.sheet`), else measured again."""
    folder = Path(folder)
    if not (folder / "log.npz").is_file():
        return []
    tol = sc.tolerances
    bounds = {
        "normal_error_deg": tol.normal_error_deg,
        "tracking_error_mm": 1e3 * tol.tracking_error,
        "contact_error_mm": 1e3 * tol.contact_error,
    }
    with np.load(folder / "log.npz") as z:
        log = dict(z)
    planned = ToolPath.load(folder / "path.npz")
    out = folder / PLOTS
    tmp = out.with_name(f".{PLOTS}.partial")
    tmp.mkdir(exist_ok=True)
    try:
        written = plots.write_all(tmp, log, planned, sc.mandrel, bounds, sheet)
        out.mkdir(exist_ok=True)
        for p in written:
            os.replace(p, out / p.name)
    finally:
        for p in tmp.glob("*"):
            p.unlink()
        tmp.rmdir()
    return [out / p.name for p in written]


def laid_quality(folder: str | Path, sc: Scenario) -> dict | None:
    """`paths.quality` of the path the roller laid (`plots.as_laid`), as in `summary.json`; None unsimulated."""
    folder = Path(folder)
    if not (folder / "log.npz").is_file():
        return None
    with np.load(folder / "log.npz") as z:
        log = dict(z)
    laid = plots.as_laid(log, ToolPath.load(folder / "path.npz"))
    if not len(laid.points):
        return None
    return quality(laid, sc.mandrel).as_dict()


def write_report(folder: str | Path, sc: Scenario | None = None, sheet: Sheet | None = None) -> Path:
    """Write the figures and `report.html` of a results folder (the video is referenced if present);
    ``sheet`` as `write_plots`."""
    folder = Path(folder)
    sc = sc or load(folder)
    write_plots(folder, sc, sheet)
    # --- the interactive 3-D replay (cell.viz.replay) ---
    viewer = replay.section(replay.build(folder, sc)) if (folder / "log.npz").is_file() else None
    with replacing(folder / REPORT) as tmp:
        tmp.write_text(page(folder, laid_quality(folder, sc), viewer), encoding="utf-8")
    return folder / REPORT


def write_media(
    outcome: Outcome, folder: str | Path, progress: Callable[[float], None] | None = None, video: bool = True
) -> None:
    """The media of a run that `pipeline.write` has written into `folder`: the video (when `video` and the run
    was simulated), the figures and the report.

    Args:
        outcome: The `pipeline.Outcome`.
        folder: Its results folder (or the temporary folder `cell run` writes into).
        progress: Called with the fraction of video frames done.
        video: Render `video.mp4`.
    """
    folder = Path(folder)
    if video and outcome.log is not None:
        render_video(folder, outcome.scenario, progress=progress)
    # The defect maps are the maps the summary's tow quality measured: computed once, handed on.
    write_report(folder, outcome.scenario, outcome.summary.tow_quality.sheet)


# ---------------------------------------------------------------------------------------------------------
# The page
# ---------------------------------------------------------------------------------------------------------
CSS = """
body { font: 15px/1.45 system-ui, sans-serif; margin: 2em auto; max-width: 1100px; padding: 0 1em;
       color: #222; }
h1 { margin-bottom: 0.2em; } .sub { color: #666; margin-top: 0; }
.ok { color: #1a7f37; } .bad { color: #c62828; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; }
td, th { border-bottom: 1px solid #ddd; padding: 0.25em 0.9em 0.25em 0; text-align: left;
         vertical-align: top; }
td.num { font-variant-numeric: tabular-nums; }
figure { margin: 1em 0 2em; } figure img, video { max-width: 100%; height: auto; border: 1px solid #ccc; }
figcaption { color: #555; font-size: 0.92em; }
pre { background: #f6f6f6; padding: 0.8em; overflow-x: auto; font-size: 0.88em; }
"""


def _fmt(v: Any, unit: str = "") -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g} {unit}".strip()
    return f"{v} {unit}".strip()


def _rows(summary: dict) -> list[tuple[str, str]]:
    """The summary table: the same figures as `pipeline.table`, in the report's words."""
    s = summary
    given = [
        ("scenario", s.get("scenario")),
        ("mode", s.get("mode")),
        ("waypoints", s.get("waypoints")),
        ("courses", s.get("courses")),
        ("reachable", s.get("reachable")),
        ("unreachable waypoints", len(s.get("unreachable", []))),
    ]
    rows = [(k, _fmt(v)) for k, v in given]
    for key, label, unit in (
        ("max_normal_error_deg", "max roller normal error", "deg"),
        ("max_axis_error_deg", "max roller axis error", "deg"),
        ("max_tracking_error_mm", "max tracking error", "mm"),
        ("max_contact_error_mm", "max contact error", "mm"),
        ("max_chain_residual_mm", "max chain residual", "mm"),
        ("cycle_time_s", "cycle time", "s"),
        ("sim_time_s", "simulated time", "s"),
        ("realtime_factor", "real-time factor", "x"),
    ):
        if key in s:
            rows.append((label, _fmt(s[key], unit)))
    if s.get("surface_normal"):
        rows.append(("surface normal (planning and normal check)", str(s["surface_normal"])))
    rows.append(("collisions", _fmt(len(s.get("collisions", [])))))
    rows.append(("MuJoCo warnings", _fmt(sum(s.get("warnings", {}).values()))))
    if s.get("unreachable"):
        first = s["unreachable"][0]
        rows.append(
            ("first failure", f"course {first.get('course')} waypoint {first.get('waypoint')}: {first.get('reason')}")
        )
    return rows


def _table(rows: list[tuple[str, str]]) -> str:
    body = "".join(f"<tr><th>{html.escape(k)}</th><td class=num>{html.escape(v)}</td></tr>" for k, v in rows)
    return f"<table>{body}</table>"


#: Quality figures compared between the plan and the path laid (the laid path has no nominal directions).
_QUALITY_KEYS = (
    "coverage_pct",
    "gap_area_mm2",
    "overlap_area_mm2",
    "max_gap_mm",
    "max_overlap_mm",
    "min_steering_radius_mm",
    "steering_violations",
    "cut_restarts",
    "courses",
)


def _label(key: str) -> str:
    """A summary key in words, its unit suffix in brackets: ``gap_area_mm2`` -> ``gap area [mm²]``."""
    for suffix, unit in (("_pct", "%"), ("_mm2", "mm²"), ("_mm", "mm"), ("_deg", "deg"), ("_s", "s")):
        if key.endswith(suffix):
            return f"{key[: -len(suffix)].replace('_', ' ')} [{unit}]"
    return key.replace("_", " ")


def _value(v: float | None) -> str:
    return "-" if v is None else f"{v:.4g}"


def _place(at: dict | None) -> str:
    return "-" if at is None else f"course {at['course']}, tow {at['tow']}, s = {at['arc_mm']:.1f} mm"


def _quality_table(planned: dict, laid: dict | None) -> str:
    """Planned against as-laid quality, one row per figure and per ply's coverage."""

    def row(name: str, a: Any, b: Any) -> str:
        return (
            f"<tr><th>{html.escape(name)}</th><td class=num>{html.escape(_fmt(a))}</td>"
            f"<td class=num>{html.escape(_fmt(b))}</td></tr>"
        )

    laid = laid or {}
    body = [row(_label(k), planned.get(k), laid.get(k)) for k in _QUALITY_KEYS]
    laid_plies = {p["ply"]: p for p in laid.get("plies", [])}
    for p in planned.get("plies", []):
        lp = laid_plies.get(p["ply"], {})
        for k in ("coverage_pct", "overlap_area_mm2"):
            body.append(row(f"ply {p['ply']} {_label(k)}", p.get(k), lp.get(k)))
    return "<table><tr><th></th><th>planned</th><th>as laid</th></tr>" + "".join(body) + "</table>"


def _perturbed(p: dict) -> list[str]:
    """`cell run --perturb N`'s section: each check, nominal against the worst perturbed model."""
    robust = '<span class="ok">robust</span>' if p["robust"] else '<span class="bad">not robust</span>'
    b = p["bounds"]
    head = (
        f"<p>{robust} over {p['models']} perturbed models (seed {p['seed']}, {html.escape(b['sampling'])} within "
        f"masses ±{b['mass_pct']:g} %, servo gains ±{b['gain_pct']:g} %, joint friction up to "
        f"×{b['friction_factor']:g}, tool offset {b['tool_offset_mm']:g} mm; each model in perturbed/)</p>"
    )
    if p.get("skipped"):
        return ["<h2>Perturbed models</h2>", head, f"<p>{html.escape(p['skipped'])}</p>"]

    def verdict(ok: bool) -> str:
        return f'<td class="{"ok" if ok else "bad"}">{"pass" if ok else "fail"}</td>'

    rows = "".join(
        f"<tr><th>{html.escape(r['check'].replace('_', ' '))}</th><td class=num>{_value(r['limit'])}</td>"
        f"<td class=num>{_value(r['nominal'])}</td>{verdict(r['nominal_ok'])}"
        f"<td class=num>{_value(r['worst'])}</td><td class=num>{_fmt(r['worst_model'])}</td>{verdict(r['worst_ok'])}"
        f"<td>{html.escape(r['unit'])}</td></tr>"
        for r in p["checks"]
    )
    table = (
        "<table><tr><th>check</th><th>limit</th><th>nominal</th><th></th><th>worst perturbed</th><th>model</th>"
        f"<th></th><th>unit</th></tr>{rows}</table>"
    )
    return ["<h2>Perturbed models</h2>", head, table]


def image(path: Path) -> str:
    """An <img> with the PNG embedded as a data URI, so the page needs no other file."""
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    alt = html.escape(path.stem.replace("_", " "))
    return f'<img src="data:image/png;base64,{data}" alt="{alt}">'


def page(folder: str | Path, laid: dict | None = None, viewer: str | None = None) -> str:
    """The HTML of `report.html` for a results folder: summary, checks, video, figures, quality, scenario.

    Args:
        folder: The results folder.
        laid: Quality of the path laid (`laid_quality`), shown next to the plan's.
        viewer: The interactive replay's HTML (`replay.section`), shown before the video.
    """
    folder = Path(folder)
    summary = json.loads((folder / "summary.json").read_text())
    valid = bool(summary.get("valid"))
    verdict = '<span class="ok">valid layup</span>' if valid else '<span class="bad">not a valid layup</span>'
    parts = [
        "<!doctype html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>cell run: {html.escape(str(summary.get('scenario')))}</title>",
        f"<style>{CSS}</style></head><body>",
        f"<h1>{html.escape(str(summary.get('scenario')))}: {verdict}</h1>",
        f'<p class="sub">scenario file {html.escape(str(summary.get("file")))} &middot; mode '
        f"{html.escape(str(summary.get('mode')))} &middot; written by cell {__version__}</p>",
        "<h2>Summary</h2>",
        _table(_rows(summary)),
    ]
    if "checks" in summary:
        checks = "".join(
            f'<tr><th>{html.escape(k.replace("_", " "))}</th><td class="{"ok" if v else "bad"}">'
            f"{'pass' if v else 'fail'}</td></tr>"
            for k, v in summary["checks"].items()
        )
        parts += ["<h2>Checks</h2>", f"<table>{checks}</table>"]
    if "perturbed" in summary:
        parts += _perturbed(summary["perturbed"])
    if viewer is not None:
        parts += ["<h2>Replay</h2>", viewer]
    parts.append("<h2>Video</h2>")
    if (folder / VIDEO).is_file():
        parts.append(
            f'<video controls muted loop playsinline preload="auto">'
            f'<source src="{VIDEO}" type="video/mp4">Your browser cannot play H.264 MP4: open '
            f'<a href="{VIDEO}">{VIDEO}</a>.</video>'
        )
    else:
        hint = (
            "run <code>cell run SCENARIO --video</code> or <code>cell render DIR</code>"
            if (folder / "log.npz").is_file()
            else "the run was not simulated (its program is not executable)"
        )
        parts.append(f"<p>No video: {hint}.</p>")
    figures = [folder / PLOTS / name for name in (VIEWS, *plots.FIGURES)]
    figures = [p for p in figures if p.is_file()]
    if figures:
        parts.append("<h2>Figures</h2>")
        parts += [
            f"<figure>{image(p)}<figcaption>{html.escape(CAPTIONS.get(p.name, p.stem))}</figcaption></figure>"
            for p in figures
        ]
    failed = summary.get("failed_checks", [])
    if failed:
        rows = "".join(
            f"<tr><td>{html.escape(f['check'])}</td><td>{_value(f['value'])}</td>"
            f"<td>{html.escape(f['limit'])}</td><td>{html.escape(_place(f['at']))}</td></tr>"
            for f in failed
        )
        parts += [
            "<h2>Process checks that fail</h2>",
            f"<table><tr><th>check</th><th>value</th><th>limit</th><th>worst place</th></tr>{rows}</table>",
        ]
    maps = sorted((folder / PLOTS).glob(plots.DEFECT_MAP.format("*")))
    if maps:
        parts.append("<h2>Defect maps (per ply, as planned)</h2>")
        parts += [f"<figure>{image(p)}<figcaption>{html.escape(p.stem)}</figcaption></figure>" for p in maps]
    if "quality" in summary:
        parts += ["<h2>Layup quality</h2>", _quality_table(summary["quality"], laid)]
    text = (folder / "scenario.toml").read_text() if (folder / "scenario.toml").is_file() else ""
    parts += [
        "<h2>Scenario</h2>",
        f"<pre>{html.escape(text)}</pre>",
        "<h2>summary.json</h2>",
        f"<details><summary>show</summary><pre>{html.escape(json.dumps(summary, indent=2))}</pre></details>",
        "</body></html>",
    ]
    return "\n".join(parts) + "\n"
