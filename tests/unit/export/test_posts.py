"""Every post's files parse back to the program they were written from, at the documented resolutions, and
the round-off those resolutions cause on the tool is bounded."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cell.errors import ConfigError
from cell.export import denso, posts, pvt
from cell.export.program import (
    ANGLE_DECIMALS,
    Event,
    Exported,
    course_of_events,
    io_of_events,
    tow_events,
)
from cell.robots import afp_head, vp6242

TOWS = 4
PERIOD = 0.005


def _program(seed: int = 0) -> Exported:
    """A small program: transit, course 0 (tows 1 and 2 added and cut inside it, tow 3 cut at its end),
    transit, course 1, transit; joints inside the arm's limits, seeded."""
    rng = np.random.default_rng(seed)
    rows = 60
    s = np.linspace(0.0, 1.0, rows)[:, None]
    lo, hi = np.r_[vp6242.LOWER, np.full(6, -1.2), -6.0], np.r_[vp6242.UPPER, np.full(6, 1.2), 6.0]
    a, b = lo + (hi - lo) * rng.uniform(0.3, 0.7, 13), lo + (hi - lo) * rng.uniform(0.3, 0.7, 13)
    q = (1 - s) * a + s * b + 1e-3 * rng.standard_normal((rows, 13))
    qd = np.gradient(q, PERIOD, axis=0)
    course = np.full(rows, -1)
    course[10:25], course[35:50] = 0, 1
    io = np.zeros((rows, TOWS), bool)
    io[12:20, 1], io[14:22, 2], io[11:25, 3], io[36:49, 0] = True, True, True, True
    arcs = np.where(course >= 0, 1e-3 * rng.uniform(0, 80, rows), np.nan)
    events = [*tow_events(course, io, np.nan_to_num(arcs))]
    for c, (start, end) in enumerate(((10, 24), (35, 49))):
        events += [
            Event("approach", start - 4, c),
            Event("course_start", start, c),
            Event("course_end", end, c, arc=0.0623),
            Event("lift_off", end + 4, c, arc=0.0623),
        ]
    events.sort(
        key=lambda e: (e.row, ("approach", "course_start", "add", "cut", "course_end", "lift_off").index(e.kind), e.tow)
    )
    return Exported(PERIOD, q, qd, course, io, tuple(events))


def _header(files: dict) -> dict:
    ctl = {"period_s": PERIOD}
    return {"tows": {"count": TOWS}, "controllers": {"arm": ctl, "platform": ctl, "stage": ctl}, "files": files}


def _key(events: tuple[Event, ...]) -> list[tuple[str, int, int, int]]:
    return sorted((e.kind, e.row, e.course, e.tow) for e in events)


@pytest.mark.parametrize("name", sorted(posts.POSTS))
def test_every_post_parses_back(name: str, tmp_path: Path) -> None:
    exported = _program()
    post = posts.POSTS[name]
    back = post.read(tmp_path, _header(post.write(exported, tmp_path)))
    want = exported.rounded()
    assert back.period == exported.period and back.rows == exported.rows
    # Positions read back as written: the rounded values, within the float round trip.
    np.testing.assert_allclose(back.q, want.q, rtol=0.0, atol=1e-12)
    # ... so the round-off is at most half the resolution (0.00005 deg).
    assert np.abs(np.rad2deg(back.q - exported.q)).max() <= 0.5 * 10.0**-ANGLE_DECIMALS + 1e-12
    if name == "denso":  # PacScript holds no speeds: the arm's are central differences of its moves
        np.testing.assert_allclose(back.qd[1:-1, :6], (want.q[2:, :6] - want.q[:-2, :6]) / (2 * PERIOD), atol=1e-9)
        np.testing.assert_allclose(back.qd[:, 6:], want.qd[:, 6:], atol=1e-12)
    else:
        np.testing.assert_allclose(back.qd, want.qd, rtol=0.0, atol=1e-12)
    np.testing.assert_array_equal(back.course, exported.course)
    np.testing.assert_array_equal(back.tow_io, exported.tow_io)
    assert _key(back.events) == _key(exported.events)


def test_events_and_states_are_one_description() -> None:
    """The per-row course ids and tow outputs follow from the events alone (what every parser relies on)."""
    exported = _program(3)
    np.testing.assert_array_equal(course_of_events(exported.events, exported.rows), exported.course)
    np.testing.assert_array_equal(io_of_events(exported.events, exported.rows, TOWS), exported.tow_io)


def test_round_off_on_the_tool_is_bounded() -> None:
    """0.0001 deg per joint moves the tool by at most sum_i |dq_i| r_i, r_i <= the arm's reach plus the tool
    (0.6 m), and turns it by at most sum_i |dq_i|: 3.7 µm and 0.0003 deg, far inside the replay's goal."""
    rng = np.random.default_rng(7)
    q = rng.uniform(vp6242.LOWER, vp6242.UPPER, (2000, 6))
    rounded = np.deg2rad(np.round(np.rad2deg(q), ANGLE_DECIMALS))
    tool = afp_head.flange_T_tool()
    a, b = vp6242.fk(q, tool=tool), vp6242.fk(rounded, tool=tool)
    dq = np.abs(rounded - q).sum(axis=1)
    assert np.all(dq <= 6 * np.deg2rad(0.5e-4) + 1e-15)
    reach = 0.6
    dp = np.linalg.norm(a[:, :3, 3] - b[:, :3, 3], axis=1)
    assert np.all(dp <= reach * dq)
    cos = np.clip((np.einsum("kij,kij->k", a[:, :3, :3], b[:, :3, :3]) - 1) / 2, -1, 1)
    assert np.all(np.arccos(cos) <= dq + 1e-7)
    assert reach * 6 * np.deg2rad(0.5e-4) < 4e-6


def test_a_bad_line_is_named(tmp_path: Path) -> None:
    denso.write(_program(), tmp_path)
    lines = (tmp_path / "arm.pcs").read_text().splitlines()
    k = next(i for i, line in enumerate(lines) if "Move P" in line)
    lines[k] = lines[k].replace("J(", "J(abc, ")
    (tmp_path / "arm.pcs").write_text("\n".join(lines) + "\n")
    with pytest.raises(ConfigError, match=f"arm.pcs: line {k + 1}"):
        denso.read(tmp_path, _header({}))
    pvt.write(_program(), tmp_path)
    text = (tmp_path / "platform.pvt").read_text().replace("PVT 0.005000", "PVT 0.007000", 1)
    (tmp_path / "platform.pvt").write_text(text)
    with pytest.raises(ConfigError, match=r"platform.pvt: line \d+ t_s"):
        pvt.read(tmp_path, _header({}))


def test_an_unknown_post_is_refused() -> None:
    with pytest.raises(ConfigError, match="--post = 'fanuc'|--post = fanuc"):
        posts.post("fanuc")
