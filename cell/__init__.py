"""Simulation workcell for collaborative automated fibre placement (AFP)."""

from pathlib import Path

__version__ = "0.1.0"

#: Repository root when running from a checkout; the MJCF models live under it.
ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "models"
SCENARIOS = ROOT / "scenarios"
