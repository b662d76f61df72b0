"""Shared fixtures. `cell` is imported before anything imports MuJoCo, so its MUJOCO_GL default (EGL, else
OSMesa) is the backend MuJoCo picks for the rendering tests."""

from __future__ import annotations

import numpy as np
import pytest

import cell  # noqa: F401  (sets MUJOCO_GL before mujoco is imported)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20161)
