"""The defect maps of a run are drawn from the sheet its summary measured, without measuring it again."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cell.layup import tows
from cell.layup.paths import Layup
from cell.layup.quality import tow_quality
from cell.mandrels import Plate
from cell.viz import plots


def test_defect_maps_use_the_sheet_they_are_given(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    plate = Plate(length=0.1, width=0.1, thickness=0.01)
    path = tows.plan(plate, Layup(tow_width=6.35e-3, tows=4, plies=(np.pi / 2,)))
    q = tow_quality(plate, path)

    def measured_again(*_: object) -> None:
        raise AssertionError("the defect maps measured the sheet again")

    monkeypatch.setattr(plots, "quality_sheet", measured_again)
    written = plots.defect_maps(path, plate, tmp_path, q.sheet)
    assert [p.name for p in written] == [plots.DEFECT_MAP.format(k) for k in (0,)]
    assert all(p.stat().st_size > 0 for p in written)
