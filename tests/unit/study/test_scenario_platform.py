"""The `[platform]` table: the 6-RSS geometry as scenario keys, bounded, and refused when it cannot stand."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cell.cli import main
from cell.errors import ConfigError
from cell.robots import rss6
from cell.study import pipeline, scenario

#: The bundled scenarios of this checkout.
SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"


def _write(tmp_path: Path, extra: str) -> Path:
    f = tmp_path / "s.toml"
    f.write_text((SCENARIOS / "plane.toml").read_text() + "\n[platform]\n" + extra)
    return f


def _same(g: rss6.Geometry, h: rss6.Geometry) -> None:
    for key in ("a", "b", "c", "d", "r", "L", "cone_bottom", "cone_top", "home_height"):
        assert getattr(g, key) == pytest.approx(getattr(h, key), rel=1e-15), key
    np.testing.assert_allclose(g.crank_limits, h.crank_limits, rtol=1e-15)
    np.testing.assert_allclose(g.crank_zeros, h.crank_zeros, atol=1e-15)


def test_the_defaults_are_the_reference_layout(tmp_path):
    sc = scenario.load(_write(tmp_path, ""))
    _same(sc.decomposition.geometry, rss6.REFERENCE)
    assert pipeline.cell_config(sc).geometry is sc.decomposition.geometry  # one geometry: planner, cell, checks


def test_each_key_sets_its_dimension_in_si(tmp_path):
    text = "b_mm = 220\nd_mm = 30\na_mm = 150\nc_mm = 50\nr_mm = 38\nL_mm = 170\n"
    text += "crank_limit_deg = 80\nrod_end_cone_deg = 45\ntop_cone_deg = 35\n"
    g = scenario.load(_write(tmp_path, text)).decomposition.geometry
    expected = rss6.Geometry(
        b=0.22,
        d=0.03,
        a=0.15,
        c=0.05,
        r=0.038,
        L=0.17,
        crank_limits=(-np.deg2rad(80), np.deg2rad(80)),
        cone_bottom=np.deg2rad(45),
        cone_top=np.deg2rad(35),
    )
    _same(g, expected)


@pytest.mark.parametrize(
    ("extra", "key", "allowed"),
    [
        ("r_mm = 50\n", "platform.r_mm", "<= 43"),
        ("L_mm = 0\n", "platform.L_mm", ">= 60"),
        ("c_mm = 10\n", "platform.c_mm", ">= 18"),
        ("b_mm = 80\nd_mm = 90\n", "platform.d_mm", "less than b_mm = 80"),
        ("d_mm = 120\n", "platform.d_mm", "<= 100"),
        ("crank_limit_deg = 120\n", "platform.crank_limit_deg", "<= 90"),
        ("b = 200\n", "platform.b", "a known key"),
    ],
)
def test_bad_values_name_the_key(tmp_path, extra, key, allowed):
    with pytest.raises(ConfigError) as info:
        scenario.load(_write(tmp_path, extra))
    assert info.value.key == key and allowed in info.value.allowed
    assert info.value.file == str(tmp_path / "s.toml")


@pytest.mark.parametrize(
    ("extra", "why"),
    [
        ("b_mm = 399\nd_mm = 24\n", "chains close: a layout whose level home closes (it needs rods of 0.1683 m)"),
        ("rod_end_cone_deg = 10\n", "leg 1 is past a ball joint's cone"),
        ("L_mm = 61\n", "at home"),
    ],
)
def test_a_platform_that_cannot_stand_at_home_is_named(tmp_path, extra, why):
    with pytest.raises(ConfigError) as info:
        scenario.load(_write(tmp_path, extra))
    assert info.value.key == "platform" and why in info.value.allowed
    assert "b = " in str(info.value.value) and "L = " in str(info.value.value)


def test_the_level_home_closes_at_the_rod_length(tmp_path):
    """A geometry's home: every rod of length L from its crank tip (θ = 0) to its top anchor."""
    g = scenario.load(_write(tmp_path, "L_mm = 175\nb_mm = 230\n")).decomposition.geometry
    tips = rss6.crank_tips(np.zeros(6), g)[0]
    np.testing.assert_allclose(np.linalg.norm(rss6.top_points(g.home, g)[0] - tips, axis=1), 0.175, atol=1e-12)
    np.testing.assert_allclose(g.home_theta, 0.0, atol=1e-12)


def test_cli_refuses_it_in_one_line_with_exit_2(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", str(_write(tmp_path, "b_mm = 399\nd_mm = 24\n")), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("cell: error:") and "\n" not in err and "platform" in err
    assert not out.exists()
