"""`cell view`: a run's replay (or a composed cell) in the browser, served on localhost with viser.

viser (a Python-to-browser 3-D library) serves its own client page and streams the scene to it over a
websocket: the server never serves a file of the results folder, or any other file of the machine, so
there is nothing to traverse. The scene is the `Replay` of `cell.viz.replay` (the same data as the
report's embedded viewer); each scrub or play step sends the bodies' poses of one logged frame.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.spatial.transform import Rotation

from cell.viz.replay import Replay

if TYPE_CHECKING:
    import viser

#: Default address: only this machine can connect.
HOST = "127.0.0.1"
PORT = 8080
#: Initial camera eye and target in the world [m] (the cell's base sits at the origin, z up).
CAMERA_EYE = (0.85, -0.75, 0.65)
CAMERA_TARGET = (0.12, 0.0, 0.22)
#: Its vertical field of view [deg] (viser's default, 75, shows the cell small).
CAMERA_FOV_DEG = 40.0
#: Playback speeds offered (simulated seconds per second).
SPEEDS = ("0.25", "0.5", "1", "2", "5", "10")
#: Colours of markers on the part: failed checks red, worst values within tolerance amber (RGB 0-255).
FAILED_RGB = (211, 47, 47)
WORST_RGB = (249, 168, 37)


def _rgb(rgba: np.ndarray) -> tuple[int, int, int]:
    r, g, b = (int(round(255 * float(x))) for x in rgba[:3])
    return r, g, b


def _box(extent: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """A unit cube's vertices (8, 3) and faces (12, 3), centred."""
    v = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)]) * extent
    f = np.array(
        [[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4], [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6],
         [1, 3, 5], [3, 7, 5]]
    )  # fmt: skip
    return v, f


def _wxyz(rot: np.ndarray) -> np.ndarray:
    """Scalar-first quaternions (N, 4) of orthonormal frames (N, 3, 3); a left-handed frame has its third
    column flipped first (a box is symmetric about it)."""
    rot = np.array(rot, float)
    rot[np.linalg.det(rot) < 0, :, 2] *= -1
    return Rotation.from_matrix(rot).as_quat(scalar_first=True)


@dataclass
class Viewer:
    """The viser scene and GUI of one replay; `show(frame)` moves everything to a frame.

    Attributes:
        rep: What is shown. server: The viser server.
    """

    rep: Replay
    server: viser.ViserServer

    def __post_init__(self) -> None:
        rep, server = self.rep, self.server
        self.frame = 0
        self.playing = False
        self._lock = threading.Lock()
        server.scene.set_up_direction("+z")
        # The view of the report's replay: both robots from the arm's side, slightly above.
        server.initial_camera.position = CAMERA_EYE
        server.initial_camera.look_at = CAMERA_TARGET
        server.initial_camera.up = (0.0, 0.0, 1.0)
        server.initial_camera.fov = np.radians(CAMERA_FOV_DEG)
        server.scene.add_light_hemisphere("/light", intensity=1.5)
        self.bodies = [server.scene.add_frame(f"/cell/{i}", show_axes=False) for i in range(len(rep.bodies))]
        self.collision = []
        for j, g in enumerate(rep.geoms):
            h = server.scene.add_mesh_simple(
                f"/cell/{g.body}/geom{j}",
                g.vertices,
                g.faces,
                color=_rgb(g.rgba),
                opacity=0.35 if g.collision else None,
                flat_shading=True,
                side="double",
                visible=not g.collision,
            )
            if g.collision:
                self.collision.append(h)
        self.mandrel = server.scene.add_frame("/mandrel", show_axes=False)
        for i, m in enumerate(rep.markers):
            server.scene.add_icosphere(
                f"/mandrel/marker{i}", radius=0.004, color=FAILED_RGB if m.failed else WORST_RGB, position=m.point
            )
        self.axes = {
            s: server.scene.add_frame(f"/frames/{s}", axes_length=0.08, axes_radius=0.003, visible=False)
            for s in rep.frames
        }
        tw = rep.tows
        self._tow_box = _box()
        self._tow_wxyz = _wxyz(tw["frames"]) if len(tw["times"]) else np.zeros((0, 4))
        self._tow_scale = np.stack([tw["length"], np.full(len(tw["length"]), tw["thickness"]), tw["width"]], axis=1)
        self._tow_count = -1
        self._build_gui()
        self.show(0)

    def _build_gui(self) -> None:
        rep, gui = self.rep, self.server.gui
        t = rep.t
        with gui.add_folder("Replay"):
            self.play = gui.add_button("play / pause")
            self.speed = gui.add_dropdown("speed", SPEEDS, initial_value="1")
            marks = tuple((float(m.t), "") for m in rep.markers) or None
            step = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
            self.slider = gui.add_slider(
                "time [s]", float(t[0]), float(max(t[-1], t[0] + step)), step, float(t[0]), marks=marks
            )
        with gui.add_folder("Show"):
            self.show_tows = gui.add_checkbox("laid tows", True)
            self.show_defects = gui.add_checkbox("defect map (normal error)", False)
            self.show_collision = gui.add_checkbox("collision geoms", False)
            self.show_frames = gui.add_checkbox("frames (tool, mandrel, platform top)", False)
        if rep.markers:
            with gui.add_folder("Checks"):
                for m in rep.markers:
                    b = gui.add_button(f"{m.label} ({m.t:.2f} s)", color="red" if m.failed else "yellow")
                    b.on_click(self._jumper(m.frame))
        self.panel = gui.add_markdown("")
        self.play.on_click(self._toggle_play)
        self.slider.on_update(self._scrubbed)
        self.show_tows.on_update(self._tows_toggled)
        self.show_defects.on_update(self._tows_toggled)
        self.show_collision.on_update(self._collision_toggled)
        self.show_frames.on_update(self._frames_toggled)

    def _jumper(self, frame: int) -> Callable[[Any], None]:
        return lambda _: self._jump(frame)

    def _toggle_play(self, _: Any) -> None:
        self.playing = not self.playing

    def _tows_toggled(self, _: Any) -> None:
        self._redraw_tows(force=True)

    def _collision_toggled(self, _: Any) -> None:
        for h in self.collision:
            h.visible = self.show_collision.value

    def _frames_toggled(self, _: Any) -> None:
        for h in self.axes.values():
            h.visible = self.show_frames.value

    def _jump(self, frame: int) -> None:
        self.playing = False
        self.show(frame)

    def _scrubbed(self, _: Any = None) -> None:
        k = self.rep.frame_at(float(self.slider.value) + 1e-9)
        if k != self.frame:
            self.show(k, move_slider=False)

    def show(self, frame: int, move_slider: bool = True) -> None:
        """Put the scene, the slider and the panel at replay frame `frame`."""
        rep = self.rep
        with self._lock:
            self.frame = k = int(np.clip(frame, 0, len(rep.t) - 1))
            with self.server.atomic():
                for b, h in enumerate(self.bodies):
                    h.position = rep.body_pos[k, b]
                    h.wxyz = rep.body_quat[k, b]
                self.mandrel.position = rep.mandrel_pos[k]
                self.mandrel.wxyz = rep.mandrel_quat[k]
                for s, h in self.axes.items():
                    h.position = rep.frames[s][0][k]
                    h.wxyz = rep.frames[s][1][k]
                self._redraw_tows()
                if move_slider:
                    self.slider.value = round(float(rep.t[k]), 3)  # type: ignore[misc]  # viser's setter
                self.panel.content = self.panel_text(k)

    def _redraw_tows(self, force: bool = False) -> None:
        n = self.rep.tows_at(float(self.rep.t[self.frame]) + 1e-9) if self.show_tows.value else 0
        if n == self._tow_count and not force:
            return
        self._tow_count = n
        tw = self.rep.tows
        if n == 0:
            self.server.scene.add_frame("/mandrel/tows", show_axes=False)
            return
        if self.show_defects.value:
            x = np.clip(tw["normal_error_deg"][:n] / self.rep.tolerances.get("normal_error_deg", 1.0), 0, 1)
            colours = (255 * np.stack([x, 0.75 * (1 - x) + 0.1, np.full(n, 0.1)], axis=1)).astype(np.uint8)
        else:
            colours = (255 * tw["rgba"][:n, :3]).astype(np.uint8)
        v, f = self._tow_box
        self.server.scene.add_batched_meshes_simple(
            "/mandrel/tows",
            v,
            f,
            batched_wxyzs=self._tow_wxyz[:n],
            batched_positions=tw["centre"][:n],
            batched_scales=self._tow_scale[:n],
            batched_colors=colours,
            lod="off",
            flat_shading=True,
        )

    def panel_text(self, k: int) -> str:
        """The side panel at frame `k`: time, course, tow states, errors, force and joints against limits."""
        rep = self.rep
        c = int(rep.course[k])
        lines = [
            f"**t = {rep.t[k]:.2f} s**",
            "",
            "| | |",
            "|---|---|",
            f"| course | {c if c >= 0 else '- (transit)'} |",
            f"| roller | {'laying' if rep.layup[k] else 'off the part'} |",
        ]
        tows = "not logged" if rep.tow_on is None else "".join("■" if on else "□" for on in rep.tow_on[k])
        lines.append(f"| tows on | {tows} |")
        for key, label, unit in (
            ("normal_error_deg", "normal error", "deg"),
            ("tracking_error_mm", "tracking error", "mm"),
            ("contact_error_mm", "contact error", "mm"),
        ):
            if key in rep.errors:
                lines.append(f"| {label} | {rep.errors[key][k]:.3f} {unit} |")
        force = "not logged" if rep.force is None else f"{rep.force[k]:.1f} N"
        lines += [f"| compaction force | {force} |", "", "| joint | deg | of range |", "|---|---|---|"]
        for j, name in enumerate(rep.joints):
            v = float(rep.q[k, j])
            lo, hi = rep.q_range[j]
            share = "unlimited" if np.isnan(lo) else f"{100 * (v - lo) / (hi - lo):.0f} %"
            lines.append(f"| {name} | {np.degrees(v):.1f} | {share} |")
        return "\n".join(lines)

    def step(self, dt: float) -> None:
        """Advance playback by `dt` seconds of wall time (at the chosen speed); stop at the end."""
        if not self.playing:
            return
        rep = self.rep
        target = float(rep.t[self.frame]) + dt * float(self.speed.value)
        if target >= rep.t[-1]:
            self.playing = False
            target = float(rep.t[-1])
        k = rep.frame_at(target)
        if k != self.frame:
            self.show(k)


def serve(rep: Replay, host: str = HOST, port: int = PORT, ready: threading.Event | None = None) -> None:
    """Serve the viewer until Ctrl-C (KeyboardInterrupt), then stop the server and return.

    Args:
        rep: The replay (`replay.build`) or a composed cell (`replay.still`).
        host: Address to bind; the default lets only this machine connect.
        port: TCP port (0: any free port).
        ready: Set once the server listens (for tests).
    """
    # viser is heavy (~0.14 s to import) and only `cell view` needs it: imported here, not with the module,
    # so that every other command starts without it.
    import viser  # noqa: PLC0415  (a heavy optional dependency, delayed)

    server = viser.ViserServer(host=host, port=port, label=f"cell view: {rep.name}", verbose=False)
    try:
        viewer = Viewer(rep, server)
        print(f"cell view: {rep.name} at http://{host}:{server.get_port()}/ (Ctrl-C stops)", flush=True)
        if ready is not None:
            ready.set()
        period = 1.0 / 30.0
        last = time.monotonic()
        while True:
            time.sleep(period)
            now = time.monotonic()
            viewer.step(now - last)
            last = now
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
