"""Simulation workcell for collaborative automated fibre placement (AFP)."""

import ctypes.util
import os
from pathlib import Path

__version__ = "0.1.0"

#: Repository root when running from a checkout; the MJCF models live under it.
ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "models"
SCENARIOS = ROOT / "scenarios"

# MuJoCo picks its off-screen GL backend when it is first imported, so the default is set here, before
# any module imports mujoco: EGL (Mesa runs it on the CPU), else OSMesa where only that is installed.
# A user's own MUJOCO_GL always wins.
if "MUJOCO_GL" not in os.environ:
    _has_egl = ctypes.util.find_library("EGL") is not None
    os.environ["MUJOCO_GL"] = "egl" if _has_egl or not ctypes.util.find_library("OSMesa") else "osmesa"
