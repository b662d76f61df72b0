"""The replay's data: geoms as meshes in their bodies' frames, poses by forward kinematics, the JSON the
browser decodes, the report section and its size budget, and the vendored three.js licence."""

from __future__ import annotations

import base64
import json
import re
import types

import mujoco
import numpy as np
import pytest

from cell.study.scenario import Tolerances
from cell.viz import replay

#: A hinge carrying a box 0.5 m up its arm (visual), a sphere (collision) and a site that is not drawn.
MJCF = """
<mujoco>
  <worldbody>
    <body name="arm" pos="0.1 0.2 0.3">
      <joint name="hinge" axis="0 0 1"/>
      <geom name="box" type="box" size="0.1 0.2 0.3" pos="0.5 0 0" group="2" rgba="1 0 0 1"/>
      <geom name="ball" type="sphere" size="0.05" group="3"/>
      <geom name="hidden" type="sphere" size="0.05" group="5"/>
      <site name="tool" pos="0.5 0 0"/>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.fixture
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(MJCF)


def test_geoms_are_meshes_in_their_body_frame(model: mujoco.MjModel) -> None:
    bodies, geoms = replay.geom_meshes(model)
    assert bodies == ["arm"]
    assert [(g.name, g.collision) for g in geoms] == [("box", False), ("ball", True)]
    box = geoms[0]
    assert np.allclose(box.vertices.min(axis=0), [0.4, -0.2, -0.3]) and np.allclose(
        box.vertices.max(axis=0), [0.6, 0.2, 0.3]
    )
    assert np.allclose(np.linalg.norm(geoms[1].vertices, axis=1), 0.05, atol=1e-6)


def test_poses_follow_forward_kinematics(model: mujoco.MjModel) -> None:
    bodies, geoms = replay.geom_meshes(model)
    angles = np.array([0.0, 0.5 * np.pi, 1.0])
    pos, quat, frames = replay._poses(model, bodies, angles[:, None])
    # The box's far corner (0.6, 0.2, 0.3) in the body, turned about z by the hinge and moved to the body.
    corner = np.array([0.6, 0.2, 0.3])
    for f, a in enumerate(angles):
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, quat[f, 0])
        c, s = np.cos(a), np.sin(a)
        want = np.array([0.1, 0.2, 0.3]) + np.array([c * 0.6 - s * 0.2, s * 0.6 + c * 0.2, 0.3])
        assert np.allclose(rot.reshape(3, 3) @ corner + pos[f, 0], want)
        assert np.allclose(frames["tool"][0][f], [0.1 + 0.5 * c, 0.2 + 0.5 * s, 0.3])


def test_rows_span_the_log_at_the_frame_rate() -> None:
    t = np.arange(0, 10.0005, 0.005)
    rows = replay._rows(t, 20.0)
    assert rows[0] == 0 and rows[-1] == len(t) - 1
    assert np.allclose(np.diff(t[rows])[:-1], 0.05, atol=0.005)


def _decode(b64: str, dtype: type) -> np.ndarray:
    return np.frombuffer(base64.b64decode(b64), dtype=np.dtype(dtype).newbyteorder("<"))


def test_json_round_trips_the_arrays(model: mujoco.MjModel) -> None:
    rep = replay.still(model, "test")
    doc = json.loads(rep.as_json())
    assert doc["bodies"] == rep.bodies and len(doc["geoms"]) == len(rep.geoms)
    g = doc["geoms"][0]
    assert np.array_equal(_decode(g["vertices"], np.float32).reshape(-1, 3), rep.geoms[0].vertices)
    assert np.array_equal(_decode(g["faces"], np.uint32).reshape(-1, 3), rep.geoms[0].faces)
    assert np.allclose(_decode(doc["body_quat"], np.float32).reshape(rep.body_quat.shape), rep.body_quat)
    assert doc["markers"] == [] and doc["tow_on"] is None


def test_section_embeds_everything_and_keeps_to_the_budget(
    model: mujoco.MjModel, monkeypatch: pytest.MonkeyPatch
) -> None:
    html = replay.section(replay.still(model, "test"))
    imports = json.loads(re.search(r'<script type="importmap">(.*?)</script>', html, re.S).group(1))["imports"]
    assert all(u.startswith("data:text/javascript;base64,") for u in imports.values())
    three = base64.b64decode(imports["three"].split(",", 1)[1]).decode()
    assert three.startswith("/**\n * @license") and "SPDX-License-Identifier: MIT" in three[:200]
    assert not re.search(r'(src|href)="(https?:)?//', html)
    data = re.search(r'<script type="application/json" id="replay-data">(.*?)</script>', html, re.S).group(1)
    assert json.loads(data)["name"] == "test"
    monkeypatch.setattr(replay, "BUDGET", 1000)
    note = replay.section(replay.still(model, "test"))
    assert "<script" not in note and "No interactive replay" in note


def test_vendored_three_is_mit() -> None:
    text = (replay.WEB / "vendor" / "LICENSE-three").read_text()
    assert text.startswith("The MIT License")


def test_markers_are_the_worst_errors_every_collision_and_every_near_miss() -> None:
    t = np.arange(0.0, 10.0, 0.01)
    n = len(t)
    layup = (t > 1.0) & (t < 9.0)
    normal = np.where(layup, 0.1, 5.0)  # a large error off the part does not count
    normal[500] = 0.8  # beyond the 0.5 deg tolerance, at t = 5 s
    normal[600:603] = [0.6, 0.7, 0.6]  # a second stretch beyond it, worst at t = 6.01 s
    tracking = np.where(layup, 0.02, 1.0)
    tracking[300] = 0.05  # within the 0.1 mm tolerance
    log = {"normal_error_deg": normal, "tracking_error_mm": tracking}
    rec = types.SimpleNamespace(t=t, layup=layup, rel_pos=np.arange(3 * n, dtype=float).reshape(n, 3))
    summary = {
        "collisions": [{"geom1": "a", "geom2": "b", "first_time_s": 7.0, "min_distance_mm": -1.0}],
        "near_misses": [{"geom1": "arm/c", "geom2": "platform/d", "first_time_s": 8.0, "min_distance_mm": 1.0}],
    }
    sc = types.SimpleNamespace(tolerances=Tolerances())
    found = replay.markers(log, rec, summary, sc)
    kinds = [("tracking", False), ("normal", True), ("normal", True), ("collision", True), ("near_miss", True)]
    assert [(m.kind, m.failed) for m in found] == kinds
    assert [m.frame for m in found] == [300, 500, 601, 700, 800]
    assert [m.t for m in found] == pytest.approx(t[[300, 500, 601, 700, 800]])
    assert "arm/c / platform/d: 1 mm (clearance 2 mm)" in found[4].label
    assert np.array_equal(found[1].point, rec.rel_pos[500])
    assert "worst normal error 0.8 deg" in found[1].label and "0.7 deg" in found[2].label
    assert "a / b" in found[3].label
