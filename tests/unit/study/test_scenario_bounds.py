"""Scenario keys outside [motion], [simulation] and [tolerances] bounds are input errors, and the
control period cannot be shorter than the physics step."""

from __future__ import annotations

from pathlib import Path

import pytest

from cell.errors import ConfigError
from cell.study import scenario

#: The bundled scenarios of this checkout.
SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"


def _write(tmp_path, extra: str):
    base = (SCENARIOS / "plane.toml").read_text()
    f = tmp_path / "s.toml"
    f.write_text(base + "\n" + extra)
    return f


@pytest.mark.parametrize(
    ("extra", "key"),
    [
        ("[simulation]\ntimestep_ms = 2\n[motion2]\n", "motion2"),
        ("[simulation]\nfault_chain_residual_mm = 1e-9\n", "simulation.fault_chain_residual_mm"),
        ("[tolerances]\ntracking_error_mm = 0\n", "tolerances.tracking_error_mm"),
    ],
)
def test_out_of_bounds_keys_are_config_errors(tmp_path, extra, key):
    with pytest.raises(ConfigError) as info:
        scenario.load(_write(tmp_path, extra))
    assert info.value.key == key


def test_control_period_below_the_time_step_is_refused(tmp_path):
    text = (
        (SCENARIOS / "plane.toml").read_text().replace("speed_mm_s = 100", "speed_mm_s = 100\ncontrol_period_ms = 0.5")
    )
    f = tmp_path / "s.toml"
    f.write_text(text)
    with pytest.raises(ConfigError) as info:
        scenario.load(f)
    assert info.value.key == "motion.control_period_ms" and "timestep_ms = 1" in info.value.allowed
    f.write_text(text + "\n[simulation]\ntimestep_ms = 0.5\n")
    assert scenario.load(f).program.control_dt == pytest.approx(scenario.load(f).timestep)


def test_speed_has_a_floor(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text((SCENARIOS / "plane.toml").read_text().replace("speed_mm_s = 100", "speed_mm_s = 0.001"))
    with pytest.raises(ConfigError, match="motion.speed_mm_s"):
        scenario.load(f)


def test_a_mesh_mandrel_steps_at_half_a_millisecond_unless_told(tmp_path):
    # The convex pieces a mesh collides as want the finer step (`scenario.MESH_TIMESTEP_MS`); an analytic
    # mandrel keeps 1 ms, and a scenario's own timestep_ms wins on either.
    mesh = SCENARIOS / "family_cap_r300.toml"
    assert scenario.load(mesh, simulate=False).timestep == pytest.approx(1e-3 * scenario.MESH_TIMESTEP_MS)
    assert scenario.load(SCENARIOS / "plane.toml", simulate=False).timestep == pytest.approx(1e-3)
    own = tmp_path / "meshes"
    own.mkdir()
    (own / "cap_r300.stl").write_bytes((SCENARIOS / "meshes" / "cap_r300.stl").read_bytes())
    told = tmp_path / "told.toml"
    told.write_text(mesh.read_text() + "\n[simulation]\ntimestep_ms = 1\n")
    assert scenario.load(told, simulate=False).timestep == pytest.approx(1e-3)
