"""Off-screen rendering: camera presets, the placed-tow overlay and video files.

`MUJOCO_GL` defaults to ``egl`` (set in `cell/__init__.py` before MuJoCo is imported) and to ``osmesa``
where only OSMesa is installed. When neither works, `Renderer` raises `RenderError` saying what to install.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

import imageio.v2 as imageio
import mujoco
import numpy as np

from cell.errors import RenderError

#: Camera presets: an overview of the cell, a close-up that follows the roller, the view along the
#: platform normal (looking down on the mandrel).
PRESETS = ("overview", "roller", "normal")

#: RGBA of the tows already placed on the mandrel.
TOW_RGBA = np.array([0.95, 0.55, 0.05, 1.0], dtype=np.float32)
#: Lift of the tow overlay off the surface, so it is not hidden in the mandrel [m].
TOW_LIFT = 4e-4
#: Tow thickness drawn [m] (real prepreg tows are ~0.13-0.2 mm; drawn thicker to be visible).
TOW_THICKNESS = 6e-4


@dataclass(frozen=True)
class Tows:
    """Placed-tow bands to draw, in the mandrel frame.

    Attributes:
        points: Centre line of each drawn band segment, (K, 3) [m].
        frames: Rotation of each segment, (K, 3, 3): columns tangent, normal, offset (SPEC §5 Eq. 28).
        length: Segment length along the tangent, (K,) [m].
        width: Band width across the course [m].
    """

    points: np.ndarray
    frames: np.ndarray
    length: np.ndarray
    width: float


def camera(preset: str, model: mujoco.MjModel, data: mujoco.MjData) -> mujoco.MjvCamera:
    """A free camera for one of `PRESETS`, aimed from the current state."""
    if preset not in PRESETS:
        raise RenderError(f"camera preset {preset!r} is unknown; allowed: {', '.join(PRESETS)}")
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    mandrel = _site_pos(model, data, "mandrel")
    tool = _site_pos(model, data, "tool")
    if preset == "overview":
        cam.lookat[:] = 0.5 * (mandrel + tool) if tool is not None and mandrel is not None else model.stat.center
        cam.distance = 1.6 * model.stat.extent
        cam.azimuth, cam.elevation = 135.0, -25.0
    elif preset == "roller":
        cam.lookat[:] = tool if tool is not None else model.stat.center
        cam.distance = 0.35
        cam.azimuth, cam.elevation = 60.0, -30.0
    else:
        cam.lookat[:] = mandrel if mandrel is not None else model.stat.center
        cam.distance = 0.9
        cam.azimuth, cam.elevation = 90.0, -89.9
    return cam


def _site_pos(model: mujoco.MjModel, data: mujoco.MjData, suffix: str) -> np.ndarray | None:
    """World position of the first site whose name ends with `suffix` (prefixes vary with composition)."""
    for i in range(model.nsite):
        if model.site(i).name.split("/")[-1] == suffix:
            return data.site_xpos[i].copy()
    return None


class Renderer:
    """`mujoco.Renderer` with presets and the tow overlay, as a context manager.

    Args:
        model: The model to render.
        width, height: Image size [px].
        max_geom: Scene capacity, including the overlay's segments.
        shadows: Draw shadows and reflections (slow on a CPU).
    """

    def __init__(self, model: mujoco.MjModel, width: int = 640, height: int = 480, max_geom: int = 20000,
                 shadows: bool = False) -> None:
        self.model = model
        # Shadows and reflections cost 4x on a CPU (Mesa llvmpipe); off unless asked for.
        self.shadows = shadows
        width = min(width, model.vis.global_.offwidth) if model.vis.global_.offwidth else width
        height = min(height, model.vis.global_.offheight) if model.vis.global_.offheight else height
        try:
            self._renderer = mujoco.Renderer(model, height=height, width=width, max_geom=max_geom)
        except Exception as exc:
            backend = os.environ.get("MUJOCO_GL", "")
            raise RenderError(
                f"off-screen rendering failed with MUJOCO_GL={backend!r} ({exc}); install Mesa's EGL "
                "(Debian: libegl1 libgl1) or OSMesa (libosmesa6) and set MUJOCO_GL=egl or osmesa") from None

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def close(self) -> None:
        self._renderer.close()

    @property
    def size(self) -> tuple[int, int]:
        return self._renderer.width, self._renderer.height

    def render(self, data: mujoco.MjData, preset: str = "overview", tows: Tows | None = None,
               mandrel_pose: np.ndarray | None = None) -> np.ndarray:
        """One RGB frame, (height, width, 3) uint8.

        Args:
            data: The state to draw (after `mj_forward` or a step).
            preset: One of `PRESETS`.
            tows: Placed tows to overlay, in the mandrel frame.
            mandrel_pose: World pose of the mandrel frame, (4, 4); needed with `tows`.
        """
        self._renderer.update_scene(data, camera=camera(preset, self.model, data))
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.shadows
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = self.shadows
        if tows is not None and len(tows.points):
            if mandrel_pose is None:
                raise RenderError("a tow overlay needs the mandrel pose")
            self._add_tows(tows, mandrel_pose)
        return self._renderer.render()

    def _add_tows(self, tows: Tows, mandrel_pose: np.ndarray) -> None:
        scene = self._renderer.scene
        room = scene.maxgeom - scene.ngeom
        if room <= 0:
            return
        step = max(1, int(np.ceil(len(tows.points) / room)))
        rot = mandrel_pose[:3, :3]
        pts = tows.points[::step] @ rot.T + mandrel_pose[:3, 3]
        frames = rot @ tows.frames[::step]
        pts = pts + TOW_LIFT * frames[:, :, 1]
        lengths = tows.length[::step] * step
        for p, f, length in zip(pts, frames, lengths, strict=True):
            g = scene.geoms[scene.ngeom]
            # Box axes: x along the tangent, y across the band (offset direction), z along the normal.
            mat = np.column_stack([f[:, 0], f[:, 2], f[:, 1]])
            mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_BOX,
                                np.array([0.5 * length, 0.5 * tows.width, 0.5 * TOW_THICKNESS]),
                                p, mat.reshape(-1), TOW_RGBA)
            scene.ngeom += 1


class VideoWriter:
    """An MP4 file written frame by frame with imageio-ffmpeg (H.264), as a context manager."""

    def __init__(self, path: str | Path, fps: float) -> None:
        self.path = Path(path)
        self.frames = 0
        self._writer = imageio.get_writer(self.path, fps=fps, codec="libx264", quality=7, macro_block_size=8,
                                          ffmpeg_log_level="error", pixelformat="yuv420p")

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self._writer.close()

    def write(self, frame: np.ndarray) -> None:
        self._writer.append_data(frame)
        self.frames += 1


def read_video(path: str | Path) -> np.ndarray:
    """All frames of a video file, (F, H, W, 3) uint8."""
    with imageio.get_reader(path) as reader:
        return np.stack(list(reader.iter_data()))
