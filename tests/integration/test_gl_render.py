"""The off-screen GL backends render the same frame, and an unusable one is a clear error.

Each render runs in a fresh interpreter (MuJoCo picks its GL backend once, at import), a few seconds each
with `cell`'s imports: the slow tier (moved from tests/unit/viz/test_render.py)."""

from __future__ import annotations

import ctypes.util
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import cell

pytestmark = pytest.mark.slow

_GL_SCRIPT = """
import sys
import numpy as np
import cell, mujoco
from cell.viz.render import Renderer
m = mujoco.MjModel.from_xml_string(
    '<mujoco><worldbody><light pos="0 0 1"/><geom size=".1" rgba="1 0 0 1"/>'
    '<geom type="plane" size="1 1 .1" pos="0 0 -.1"/></worldbody></mujoco>')
d = mujoco.MjData(m)
mujoco.mj_forward(m, d)
with Renderer(m, 64, 48) as r:
    np.save(sys.argv[1], r.render(d))
"""


def _render_with(backend: str, out: Path, **env: str) -> subprocess.CompletedProcess:
    """Render a tiny scene in a fresh interpreter (MuJoCo picks its GL backend once, at import)."""
    env = {
        **os.environ,
        "MUJOCO_GL": backend,
        "PYOPENGL_PLATFORM": backend,
        **env,
        "PYTHONPATH": str(Path(cell.__file__).resolve().parents[1]),  # where `import cell` finds this cell
    }
    return subprocess.run(
        [sys.executable, "-c", _GL_SCRIPT, str(out)], env=env, capture_output=True, text=True, timeout=120, check=False
    )


@pytest.mark.skipif(ctypes.util.find_library("OSMesa") is None, reason="OSMesa (libosmesa6) is not installed")
def test_egl_and_osmesa_render_the_same_frame(tmp_path: Path) -> None:
    frames = []
    for backend in ("egl", "osmesa"):
        proc = _render_with(backend, tmp_path / f"{backend}.npy")
        assert proc.returncode == 0, proc.stderr
        frames.append(np.load(tmp_path / f"{backend}.npy"))
    assert frames[0].std() > 10 and np.array_equal(frames[0], frames[1])


def test_unusable_gl_is_a_clear_error(tmp_path: Path) -> None:
    proc = _render_with("egl", tmp_path / "x.npy", MUJOCO_EGL_DEVICE_ID="99")
    assert proc.returncode != 0
    assert "RenderError: off-screen rendering failed with MUJOCO_GL='egl'" in proc.stderr
    assert "libosmesa6" in proc.stderr and "MUJOCO_GL=egl or osmesa" in proc.stderr
