"""`cell plan` of the bundled Y-shape and mesh scenarios (seconds each: the Y's node walk, the mesh's
queries); the plane and bowl are in the unit tier (`tests/unit/cli/test_plan.py`)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.unit.cli.test_plan import check_cell_plan

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("name", ["y_shape", "mesh", "bowl"])
def test_cell_plan_writes_the_program_and_its_quality(tmp_path: Path, name: str, capsys) -> None:
    check_cell_plan(name, tmp_path, capsys)
