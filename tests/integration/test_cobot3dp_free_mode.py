"""Free mode moves the handle along the push: the directions of tests/unit/cobot3dp/test_sim.py's
`_directions` that the fast tier does not push along (a 0.4 s simulated push each: the slow tier)."""

from __future__ import annotations

import numpy as np
import pytest

from cell.cobot3dp import sim
from tests.unit.cobot3dp.test_sim import FAST, _directions
from tests.unit.cobot3dp.test_sim import test_free_mode_moves_the_handle_along_the_push as _check

pytestmark = pytest.mark.slow

SLOW = [d for i, d in enumerate(_directions()) if i not in FAST]


@pytest.fixture(scope="module")
def cobot() -> sim.Cobot:
    return sim.load()


@pytest.mark.parametrize("direction", SLOW, ids=lambda d: np.array2string(d, precision=2))
def test_free_mode_moves_the_handle_along_the_push(cobot: sim.Cobot, direction: np.ndarray) -> None:
    _check(cobot, direction)  # the fast tier's test, along the other directions
