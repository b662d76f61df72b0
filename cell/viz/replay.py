"""The 3-D replay of a run: the cell's geoms, the logged body poses, the laid tows and the failed checks.

`build` reads a results folder (`log.npz`, `path.npz`, `summary.json`, `scenario.toml`) and composes the model
from the folder's scenario as `cell render` does, with no re-simulation: each replay frame is the logged
`qpos` of one control step put through forward kinematics. `Replay.as_json` is what the browser pages
(`report.html`'s embedded viewer, `cell/viz/web/replay.js`) read; `cell view` (`cell.viz.view`) draws the
same data with viser. Inside everything is SI; the panel shows mm and degrees.
"""

from __future__ import annotations

import base64
import json
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import trimesh

from cell.errors import ConfigError
from cell.layup.paths import ToolPath
from cell.planning.program import JOINTS
from cell.sim.workcell import ARM_JOINTS, CRANK_JOINTS, STAGE_JOINT, compile_cell
from cell.study import pipeline
from cell.study.scenario import Scenario
from cell.viz.render import TOW_THICKNESS, Recording, laid_tows

#: Replay frames per second of simulated time (the log has one row per control step, ~200 per second).
FPS = 20.0
#: Geom groups drawn: MuJoCo Menagerie puts visual geoms in group 2 (0 and 1 also show), collision geoms in 3.
VISUAL_GROUPS = (0, 1, 2)
COLLISION_GROUP = 3
#: Side of the square drawn for an infinite plane geom [m].
PLANE_SIZE = 2.0
#: Sites drawn as frames when asked: the tool, the mandrel and the platform's top (suffixes of site names).
FRAME_SITES = ("tool", "mandrel", "top")
#: Most stretches beyond tolerance marked per check (besides its worst value), to bound the page.
MAX_STRETCHES = 50
#: The log field of the roller segments' forces on the part, (K, segments) [N], where the run logs them
#: (`cell.study.pipeline`): the compaction force shown is their sum.
FORCE = "segment_force_n"


@dataclass(frozen=True)
class GeomMesh:
    """One geom as a triangle mesh in its body's frame.

    Attributes:
        name: The geom's name ("" when unnamed).
        body: Index of its body in `Replay.bodies`.
        collision: True for a collision geom (group 3), False for a visual one.
        vertices: (V, 3) [m] in the body frame. faces: (F, 3) vertex indices.
        rgba: (4,) colour.
    """

    name: str
    body: int
    collision: bool
    vertices: np.ndarray
    faces: np.ndarray
    rgba: np.ndarray


@dataclass(frozen=True)
class Marker:
    """A failed check (or the worst value of one), to jump to.

    Attributes:
        label: What failed, in words with the value ("worst normal error 0.6 deg").
        kind: "normal", "tracking", "contact", "collision" or "near_miss".
        t: Time [s]. frame: Replay frame at `t`.
        failed: True when the check fails there (beyond its tolerance), False for a worst value within it.
        point: Tool position in the mandrel frame at `t`, (3,) [m].
    """

    label: str
    kind: str
    t: float
    frame: int
    failed: bool
    point: np.ndarray


@dataclass(frozen=True)
class Replay:
    """Everything a viewer draws, F frames of B bodies.

    Attributes:
        name: The scenario's name.
        bodies: Body names (B,). geoms: The drawn geoms.
        t: (F,) frame times [s]. rows: (F,) the log rows they show.
        body_pos: (F, B, 3) [m]. body_quat: (F, B, 4) scalar first: world poses of the bodies.
        mandrel_pos, mandrel_quat: (F, 3) [m], (F, 4): world pose of the mandrel frame (tows and markers).
        frames: Site name -> ((F, 3) [m], (F, 4)) world poses of `FRAME_SITES`.
        course: (F,) course id (-1 in transits). layup: (F,) bool.
        joints: Names of the 13 driven joints; q: (F, 13) reached values [rad];
            q_range: (13, 2) their limits [rad].
        errors: Check name -> (F,) value (normal_error_deg, tracking_error_mm, contact_error_mm).
        tow_on: (F, T) bool per-tow states, or None when the log has none.
        tows: Laid tow boxes in the mandrel frame: times (K,) [s] each is complete, centre (K, 3) [m],
            frames (K, 3, 3) columns tangent, normal, offset, length (K,) [m], width (K,) [m], rgba (K, 4),
            course (K,); thickness [m].
        markers: Failed checks and worst values.
        summary: The run's `summary.json`.
        tolerances: The scenario's error bounds, in the units of `errors`' keys.
        force: (F,) roller compaction force [N], or None when the log has none.
    """

    name: str
    bodies: list[str]
    geoms: list[GeomMesh]
    t: np.ndarray
    rows: np.ndarray
    body_pos: np.ndarray
    body_quat: np.ndarray
    mandrel_pos: np.ndarray
    mandrel_quat: np.ndarray
    frames: dict[str, tuple[np.ndarray, np.ndarray]]
    course: np.ndarray
    layup: np.ndarray
    joints: list[str]
    q: np.ndarray
    q_range: np.ndarray
    errors: dict[str, np.ndarray]
    tow_on: np.ndarray | None
    tows: dict[str, Any]
    markers: list[Marker]
    summary: dict = field(default_factory=dict)
    tolerances: dict = field(default_factory=dict)
    force: np.ndarray | None = None

    def frame_at(self, t: float) -> int:
        """The last frame at or before time `t` [s]."""
        return int(np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.t) - 1))

    def tows_at(self, t: float) -> int:
        """Number of tow boxes laid by time `t` [s]."""
        return int(np.searchsorted(self.tows["times"], t, side="right"))

    def as_json(self) -> str:
        """The replay for `replay.js`: numbers as base64 little-endian float32 / int32 / uint8 arrays."""
        f32 = _b64(np.float32)
        doc = {
            "name": self.name,
            "bodies": self.bodies,
            "geoms": [
                {
                    "name": g.name,
                    "body": g.body,
                    "collision": g.collision,
                    "vertices": f32(g.vertices),
                    "faces": _b64(np.uint32)(g.faces),
                    "rgba": [float(x) for x in g.rgba],
                }
                for g in self.geoms
            ],
            "t": f32(self.t),
            "body_pos": f32(self.body_pos),
            "body_quat": f32(self.body_quat),
            "mandrel_pos": f32(self.mandrel_pos),
            "mandrel_quat": f32(self.mandrel_quat),
            "frames": {k: [f32(p), f32(q)] for k, (p, q) in self.frames.items()},
            "course": _b64(np.int32)(self.course),
            "layup": _b64(np.uint8)(self.layup),
            "joints": self.joints,
            "q": f32(self.q),
            "q_range": [[None, None] if np.isnan(a) else [float(a), float(b)] for a, b in self.q_range],
            "errors": {k: f32(v) for k, v in self.errors.items()},
            "tow_on": None if self.tow_on is None else _b64(np.uint8)(self.tow_on),
            "n_tows": 0 if self.tow_on is None else int(self.tow_on.shape[1]),
            "tows": {
                "times": f32(self.tows["times"]),
                "centre": f32(self.tows["centre"]),
                "frames": f32(self.tows["frames"]),
                "length": f32(self.tows["length"]),
                "width": f32(self.tows["width"]),
                "rgba": f32(self.tows["rgba"]),
                "course": _b64(np.int32)(self.tows["course"]),
                "thickness": float(self.tows["thickness"]),
                "normal_error_deg": f32(self.tows["normal_error_deg"]),
            },
            "tolerances": self.tolerances,
            "force": None if self.force is None else f32(self.force),
            "markers": [
                {
                    "label": m.label,
                    "kind": m.kind,
                    "t": m.t,
                    "frame": m.frame,
                    "failed": m.failed,
                    "point": [float(x) for x in m.point],
                }
                for m in self.markers
            ],
        }
        return json.dumps(doc, separators=(",", ":"))


def _b64(dtype: Any) -> Any:
    """A function that flattens an array to `dtype` little-endian and returns its base64 text."""

    def enc(a: np.ndarray) -> str:
        return base64.b64encode(np.ascontiguousarray(a, dtype=np.dtype(dtype).newbyteorder("<")).tobytes()).decode()

    return enc


def geom_meshes(model: mujoco.MjModel) -> tuple[list[str], list[GeomMesh]]:
    """The visual and collision geoms of a model as triangle meshes in their bodies' frames.

    Returns:
        The names of the bodies that carry a drawn geom, and the geoms (`GeomMesh.body` indexes the names).
    """
    bodies: dict[int, int] = {}
    out = []
    for i in range(model.ngeom):
        group = int(model.geom_group[i])
        if group not in (*VISUAL_GROUPS, COLLISION_GROUP):
            continue
        mesh = _primitive(model, i)
        if mesh is None:
            continue
        pose = np.eye(4)
        pose[:3, :3] = _quat_matrix(model.geom_quat[i])
        pose[:3, 3] = model.geom_pos[i]
        mesh.apply_transform(pose)
        b = int(model.geom_bodyid[i])
        idx = bodies.setdefault(b, len(bodies))
        rgba = model.geom_rgba[i].copy()
        if model.geom_matid[i] >= 0:
            rgba = model.mat_rgba[model.geom_matid[i]].copy()
        out.append(
            GeomMesh(
                model.geom(i).name,
                idx,
                group == COLLISION_GROUP,
                np.asarray(mesh.vertices, np.float32),
                np.asarray(mesh.faces, np.uint32),
                rgba,
            )
        )
    names = [model.body(b).name for b in bodies]
    return names, out


def _quat_matrix(q: np.ndarray) -> np.ndarray:
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, np.asarray(q, float))
    return m.reshape(3, 3)


def _primitive(model: mujoco.MjModel, i: int) -> trimesh.Trimesh | None:
    """Geom `i` as a trimesh centred in the geom frame (MuJoCo's shapes: z is the cylinder axis)."""
    t = mujoco.mjtGeom
    kind, size = int(model.geom_type[i]), model.geom_size[i]
    if kind == t.mjGEOM_MESH:
        m = int(model.geom_dataid[i])
        v0, nv = model.mesh_vertadr[m], model.mesh_vertnum[m]
        f0, nf = model.mesh_faceadr[m], model.mesh_facenum[m]
        return trimesh.Trimesh(
            model.mesh_vert[v0 : v0 + nv].copy(), model.mesh_face[f0 : f0 + nf].copy(), process=False
        )
    if kind == t.mjGEOM_BOX:
        return trimesh.creation.box(extents=2 * size)
    if kind == t.mjGEOM_SPHERE:
        return trimesh.creation.icosphere(subdivisions=2, radius=size[0])
    if kind == t.mjGEOM_ELLIPSOID:
        s = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        s.apply_scale(size)
        return s
    if kind == t.mjGEOM_CYLINDER:
        return trimesh.creation.cylinder(radius=size[0], height=2 * size[1], sections=32)
    if kind == t.mjGEOM_CAPSULE:
        return trimesh.creation.capsule(radius=size[0], height=2 * size[1], count=[16, 16])
    if kind == t.mjGEOM_PLANE:
        sx, sy = size[:2] if size[0] > 0 and size[1] > 0 else (PLANE_SIZE / 2, PLANE_SIZE / 2)
        return trimesh.creation.box(
            extents=[2 * sx, 2 * sy, 1e-3], transform=trimesh.transformations.translation_matrix([0, 0, -5e-4])
        )
    return None


def build(folder: str | Path, sc: Scenario, fps: float = FPS) -> Replay:
    """The replay of a results folder from its `log.npz`, at `fps` frames per simulated second.

    Args:
        folder: A `cell run` results folder with `log.npz`.
        sc: Its scenario (`report.load`).
        fps: Frames per second of simulated time.

    Raises:
        ConfigError: The folder has no `log.npz` (the run was not simulated).
    """
    folder = Path(folder)
    if not (folder / "log.npz").is_file():
        raise ConfigError(None, "DIR", str(folder), "a results folder with log.npz (a run that was simulated)")
    with np.load(folder / "log.npz") as z:
        log = dict(z)
    model = compile_cell(pipeline.cell_config(sc)).model
    rec = Recording.of(log)
    summary = json.loads((folder / "summary.json").read_text())
    bodies, geoms = geom_meshes(model)
    found = markers(log, rec, summary, sc)
    # Every marker's own log row is a frame too, so a jump shows exactly the failing step.
    rows = np.unique(np.r_[_rows(rec.t, fps), [m.frame for m in found]]).astype(int)
    found = [replace(m, frame=int(np.searchsorted(rows, m.frame))) for m in found]
    body_pos, body_quat, frames = _poses(model, bodies, rec.qpos[rows])
    joints = [str(j) for j in log.get("joints", [])]
    q_range = _ranges(model, (*ARM_JOINTS, *CRANK_JOINTS, STAGE_JOINT))
    errors = {
        k: np.asarray(log[k])[rows] for k in ("normal_error_deg", "tracking_error_mm", "contact_error_mm") if k in log
    }
    planned = ToolPath.load(folder / "path.npz")
    ply_of = dict(zip(planned.course.tolist(), planned.ply.tolist(), strict=True))
    overlay = laid_tows(rec, sc.layup.course_width, sc.layup.tows, sc.mandrel, ply_of)
    tw = overlay.tows
    tows = {
        "times": overlay.times,
        "centre": tw.points,
        "frames": tw.frames,
        "length": tw.length,
        "width": np.broadcast_to(tw.width, tw.length.shape),
        "rgba": tw.rgba if tw.rgba is not None else np.ones((len(tw), 4)),
        "course": overlay.course,
        "thickness": TOW_THICKNESS,
        "normal_error_deg": np.interp(
            overlay.times, rec.t, np.asarray(log.get("normal_error_deg", np.zeros(len(rec.t))))
        ),
    }
    tow_on = np.asarray(log["tow_on"], bool)[rows] if "tow_on" in log else None
    if tow_on is not None and tow_on.ndim == 1:
        tow_on = tow_on[:, None]
    return Replay(
        name=sc.name,
        bodies=bodies,
        geoms=geoms,
        t=rec.t[rows],
        rows=rows,
        body_pos=body_pos,
        body_quat=body_quat,
        mandrel_pos=rec.mandrel_pos[rows],
        mandrel_quat=rec.mandrel_quat[rows],
        frames=frames,
        course=rec.course[rows],
        layup=np.asarray(rec.layup, bool)[rows],
        joints=joints,
        q=np.asarray(log.get("q_actual", np.zeros((len(rec.t), 0))))[rows],
        q_range=q_range,
        errors=errors,
        tow_on=tow_on,
        tows=tows,
        markers=found,
        summary=summary,
        tolerances={
            "normal_error_deg": sc.tolerances.normal_error_deg,
            "tracking_error_mm": 1e3 * sc.tolerances.tracking_error,
            "contact_error_mm": 1e3 * sc.tolerances.contact_error,
        },
        force=np.asarray(log[FORCE], float)[rows].sum(axis=1) if FORCE in log else None,
    )


def _poses(
    model: mujoco.MjModel, bodies: list[str], qpos: np.ndarray
) -> tuple[np.ndarray, np.ndarray, dict[str, tuple[np.ndarray, np.ndarray]]]:
    """World poses of the named bodies, (F, B, 3) [m] and (F, B, 4), and of `FRAME_SITES`, at each qpos (F, nq)."""
    body_ids = np.array([model.body(n).id for n in bodies], int)
    data = mujoco.MjData(model)
    sites = {s: i for s in FRAME_SITES if (i := _site_id(model, s)) is not None}
    n = len(qpos)
    body_pos, body_quat = np.zeros((n, len(bodies), 3)), np.zeros((n, len(bodies), 4))
    site_pos = {s: np.zeros((n, 3)) for s in sites}
    site_quat = {s: np.zeros((n, 4)) for s in sites}
    for f in range(n):
        data.qpos[:] = qpos[f]
        mujoco.mj_kinematics(model, data)
        body_pos[f] = data.xpos[body_ids]
        body_quat[f] = data.xquat[body_ids]
        for s, i in sites.items():
            site_pos[s][f] = data.site_xpos[i]
            mujoco.mju_mat2Quat(site_quat[s][f], data.site_xmat[i])
    return body_pos, body_quat, {s: (site_pos[s], site_quat[s]) for s in sites}


def still(model: mujoco.MjModel, name: str) -> Replay:
    """A one-frame replay of a composed cell at its `home` keyframe (else qpos0): a layout, with no run.

    Args:
        model: The compiled cell (`workcell.compose`).
        name: What to call it (the scenario's name, or "cell").
    """
    key = next((i for i in range(model.nkey) if model.key(i).name == "home"), None)
    qpos = (model.key_qpos[key] if key is not None else model.qpos0).reshape(1, -1)
    bodies, geoms = geom_meshes(model)
    body_pos, body_quat, frames = _poses(model, bodies, qpos)
    driven = (*ARM_JOINTS, *CRANK_JOINTS, STAGE_JOINT)
    names = [j for j in driven if j in {model.joint(i).name for i in range(model.njnt)}]
    q = np.array([[qpos[0, model.jnt_qposadr[model.joint(j).id]] for j in names]]).reshape(1, len(names))
    mandrel = frames.get("mandrel", (np.zeros((1, 3)), np.array([[1.0, 0, 0, 0]])))
    empty = np.zeros(0)
    return Replay(
        name=name,
        bodies=bodies,
        geoms=geoms,
        t=np.zeros(1),
        rows=np.zeros(1, int),
        body_pos=body_pos,
        body_quat=body_quat,
        mandrel_pos=mandrel[0],
        mandrel_quat=mandrel[1],
        frames=frames,
        course=np.full(1, -1),
        layup=np.zeros(1, bool),
        joints=[JOINTS[driven.index(j)] for j in names],
        q=q,
        q_range=_ranges(model, names),
        errors={},
        tow_on=None,
        tows={
            "times": empty,
            "centre": np.zeros((0, 3)),
            "frames": np.zeros((0, 3, 3)),
            "length": empty,
            "width": empty,
            "rgba": np.zeros((0, 4)),
            "course": np.zeros(0, int),
            "thickness": TOW_THICKNESS,
            "normal_error_deg": empty,
        },
        markers=[],
    )


def _ranges(model: mujoco.MjModel, joints: tuple[str, ...] | list[str]) -> np.ndarray:
    """Limits (J, 2) [rad] of the named joints; NaN for an unlimited one (the stage)."""
    return np.array(
        [model.joint(j).range if model.jnt_limited[model.joint(j).id] else (np.nan, np.nan) for j in joints]
    ).reshape(-1, 2)


def _rows(t: np.ndarray, fps: float) -> np.ndarray:
    """Log rows one frame period apart, always with the first and the last."""
    if len(t) == 0:
        return np.zeros(0, int)
    want = np.arange(t[0], t[-1], 1.0 / fps)
    rows = np.searchsorted(t, want, side="left")
    return np.unique(np.r_[rows, len(t) - 1]).astype(int)


def _site_id(model: mujoco.MjModel, suffix: str) -> int | None:
    for i in range(model.nsite):
        if model.site(i).name.split("/")[-1] == suffix:
            return i
    return None


def markers(log: dict, rec: Recording, summary: dict, sc: Scenario) -> list[Marker]:
    """The failed checks and worst values of a run, in time order; `Marker.frame` is the log row here.

    For each of the normal, tracking and contact errors while laying: its worst value (failed when beyond
    tolerance) and, where it fails, every other stretch of rows beyond tolerance at its worst row (the first
    `MAX_STRETCHES`). Every collision at its first time, and every near miss (a pair closer than
    `tolerances.min_clearance_mm` without touching) where it first came that close.
    """
    tol = sc.tolerances
    lay = np.flatnonzero(np.asarray(rec.layup, bool))
    out = []

    def at(k: int, label: str, kind: str, failed: bool) -> None:
        out.append(Marker(label, kind, float(rec.t[k]), k, failed, np.asarray(rec.rel_pos[k], float)))

    for key, kind, bound, unit in (
        ("normal_error_deg", "normal", tol.normal_error_deg, "deg"),
        ("tracking_error_mm", "tracking", 1e3 * tol.tracking_error, "mm"),
        ("contact_error_mm", "contact", 1e3 * tol.contact_error, "mm"),
    ):
        if key not in log or not len(lay):
            continue
        v = np.abs(np.asarray(log[key])[lay])
        worst_k = int(lay[np.argmax(v)])
        worst = float(v.max())
        failed = worst >= bound
        at(worst_k, f"worst {kind} error {worst:.3g} {unit}" + (f" (limit {bound:g})" if failed else ""), kind, failed)
        bad = lay[v >= bound]
        stretches = np.split(bad, np.flatnonzero(np.diff(bad) != 1) + 1) if len(bad) else []
        for rows in stretches[:MAX_STRETCHES]:
            e = np.abs(np.asarray(log[key])[rows])
            k = int(rows[np.argmax(e)])
            if k != worst_k:
                at(k, f"{kind} error {e.max():.3g} {unit} (limit {bound:g})", kind, True)
    for c in summary.get("collisions", []):
        k = int(np.clip(np.searchsorted(rec.t, c["first_time_s"]), 0, len(rec.t) - 1))
        at(k, f"collision {c['geom1']} / {c['geom2']}", "collision", True)
    for c in summary.get("near_misses", []):
        k = int(np.clip(np.searchsorted(rec.t, c["first_time_s"]), 0, len(rec.t) - 1))
        label = f"near miss {c['geom1']} / {c['geom2']}: {c['min_distance_mm']:.3g} mm"
        at(k, f"{label} (clearance {1e3 * tol.min_clearance:g} mm)", "near_miss", True)
    return sorted(out, key=lambda m: m.t)


# ---------------------------------------------------------------------------------------------------------
# The self-contained viewer of report.html
# ---------------------------------------------------------------------------------------------------------
#: Largest replay embedded in report.html [bytes]: beyond it the report keeps the video and says why.
BUDGET = 20_000_000
#: The page's script and the vendored three.js (MIT; `web/vendor/README.md`), shipped as package data.
WEB = resources.files("cell.viz") / "web"

_CSS = """
#replay { display: flex; gap: 1em; align-items: flex-start; flex-wrap: wrap; }
#replay .replay-main { flex: 1 1 640px; min-width: 320px; }
#replay canvas { width: 100%; height: 480px; display: block; border: 1px solid #ccc; background: #f2f2f2; }
#replay .replay-bar { display: flex; gap: 0.6em; align-items: center; margin: 0.4em 0; flex-wrap: wrap; }
#replay .replay-timeline { position: relative; padding-bottom: 14px; }
#replay #replay-scrub { width: 100%; margin: 0; }
#replay #replay-ticks { position: absolute; left: 8px; right: 8px; bottom: 0; height: 12px; }
#replay #replay-ticks .replay-marker { position: absolute; width: 6px; height: 12px; padding: 0; margin-left: -3px;
  border: none; cursor: pointer; }
#replay .replay-marker.bad { background: #d32f2f; color: #fff; } #replay .replay-marker.warn { background: #f9a825; }
#replay #replay-markers .replay-marker { margin: 0.2em 0.4em 0.2em 0; border: none; padding: 0.2em 0.5em;
  cursor: pointer; border-radius: 3px; }
#replay aside { flex: 0 0 300px; font-size: 0.9em; }
#replay aside table { margin: 0 0 0.8em; } #replay aside td, #replay aside th { padding: 0.1em 0.6em 0.1em 0; }
#replay .bar { display: inline-block; position: relative; width: 90px; height: 8px; background: #ddd; }
#replay .bar span { position: absolute; top: -2px; width: 3px; height: 12px; background: #1565c0; }
#replay .bar span.bad { background: #d32f2f; }
"""


def _data_uri(name: str) -> str:
    return "data:text/javascript;base64," + base64.b64encode((WEB / name).read_bytes()).decode("ascii")


def section(rep: Replay) -> str:
    """The HTML of the replay for report.html: markup, the embedded data, three.js and `replay.js` inline.

    Returns the video-only note instead when the replay would exceed `BUDGET`.
    """
    data = rep.as_json().replace("</", "<\\/")
    imports = {
        "imports": {
            "three": _data_uri("vendor/three.module.min.js"),
            "three/addons/controls/OrbitControls.js": _data_uri("vendor/OrbitControls.js"),
        }
    }
    script = (WEB / "replay.js").read_text(encoding="utf-8")
    if len(data) + len(json.dumps(imports)) + len(script) > BUDGET:
        return (
            f"<p>No interactive replay: it would take more than {BUDGET / 1e6:g} MB (the size budget of a "
            "report); see the video, or run <code>cell view DIR</code>.</p>"
        )
    speeds = "".join(
        f'<option value="{s:g}"{" selected" if s == 1 else ""}>{s:g}x</option>' for s in (0.25, 0.5, 1, 2, 5, 10)
    )
    toggles = "".join(
        f'<label><input type="checkbox" id="replay-{k}"{" checked" if on else ""}> {label}</label>'
        for k, label, on in (
            ("tows", "laid tows", True),
            ("defects", "defect map (normal error)", False),
            ("collision", "collision geoms", False),
            ("frames", "frames (tool, mandrel, platform top)", False),
        )
    )
    return "\n".join(
        [
            f"<style>{_CSS}</style>",
            '<section id="replay"><div class="replay-main"><canvas></canvas>',
            '<div class="replay-bar"><button type="button" id="replay-play">play</button>'
            f'<label>speed <select id="replay-speed">{speeds}</select></label><span id="replay-time"></span></div>',
            '<div class="replay-timeline"><input type="range" id="replay-scrub" min="0" max="0" step="1" value="0">'
            '<div id="replay-ticks"></div></div>',
            f'<div class="replay-bar">{toggles}</div>',
            '<div id="replay-markers"></div>',
            '</div><aside id="replay-panel"></aside></section>',
            f'<script type="importmap">{json.dumps(imports)}</script>',
            f'<script type="application/json" id="replay-data">{data}</script>',
            f'<script type="module">\n{script}</script>',
        ]
    )
