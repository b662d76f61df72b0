"""TOPP-RA time parametrisation: limits respected, endpoints kept, the layup speed binds."""

from __future__ import annotations

import numpy as np
import pytest

from cell.errors import ShapeError
from cell.planning.timing import TimingStatus, parametrize


def test_limits_and_endpoints():
    s = np.linspace(0.0, 0.2, 300)
    q = np.c_[np.sin(10 * s), np.cos(5 * s), 3 * s]
    vmax, amax, speed, dt = np.array([0.8, 0.8, 0.8]), np.array([2.0, 2.0, 2.0]), 0.05, 0.002
    timed = parametrize(q, s, vmax, amax, speed=speed, dt=dt)
    assert timed.status is TimingStatus.OK
    assert np.allclose(timed.q[0], q[0], atol=1e-9) and np.allclose(timed.q[-1], q[-1], atol=1e-9)
    assert np.all(np.abs(timed.qd) <= vmax * (1 + 1e-3))
    # Finite-difference accelerations stay within the limits (up to the sampling of a piecewise profile).
    acc = np.diff(timed.qd, axis=0) / np.diff(timed.t)[:, None]
    assert np.all(np.abs(acc) <= amax * 1.05 + 1e-6)
    # q3 = 3 s, so its speed is 3x the path speed: the path speed limit binds at 0.15 rad/s.
    assert abs(np.abs(timed.qd[:, 2]).max() - 3 * speed) < 1e-3
    assert np.all(np.diff(timed.t) <= dt + 1e-12)


def test_pure_joint_motion_where_the_arc_stalls():
    # A stage turn about a point on its axis: the tool does not move, the stage does a full turn.
    q = np.c_[np.zeros(100), np.linspace(0.0, 2 * np.pi, 100)]
    timed = parametrize(q, np.zeros(100), np.array([1.0, 1.0]), np.array([2.0, 2.0]), speed=0.05, dt=0.002)
    assert timed.status is TimingStatus.OK
    assert abs(timed.q[-1, 1] - 2 * np.pi) < 1e-9
    assert abs(np.abs(timed.qd[:, 1]).max() - 1.0) < 1e-3
    # Bang-coast-bang: 2π at 1 rad/s with 2 rad/s² ramps takes 2π + 0.5 s.
    assert abs(timed.duration - (2 * np.pi + 0.5)) < 0.02


def test_single_point_is_zero_duration():
    timed = parametrize(np.zeros((1, 3)), np.zeros(1), np.ones(3), np.ones(3), speed=0.1, dt=0.01)
    assert timed.duration == 0.0 and timed.q.shape == (1, 3)


def test_index_tracks_the_waypoints():
    s = np.linspace(0.0, 0.1, 50)
    q = np.c_[s, 2 * s]
    timed = parametrize(q, s, np.ones(2), np.ones(2) * 4, speed=0.05, dt=0.001)
    assert timed.index[0] == 0.0 and abs(timed.index[-1] - 49.0) < 1e-9
    assert np.all(np.diff(timed.index) >= -1e-9)
    # q is linear in the waypoint index, so interpolating it by `index` reproduces the joint samples.
    assert np.allclose(np.interp(timed.index, np.arange(50), q[:, 0]), timed.q[:, 0], atol=1e-6)


@pytest.mark.parametrize("n", [301, 1501])  # the grid is the waypoints, or (past 1000) a uniform one
def test_per_waypoint_speeds_bind_zone_by_zone(n: int) -> None:
    # A straight path, q0 = arc: its velocity is the tool's path speed. 50 mm/s for the first 0.1 m, then
    # 150 mm/s for 0.2 m.
    s = np.linspace(0.0, 0.3, n)
    q = np.c_[s, 0.5 * s]
    speed = np.where(s <= 0.1, 0.05, 0.15)
    timed = parametrize(q, s, np.ones(2), np.full(2, 4.0), speed=speed, dt=0.001)
    assert timed.status is TimingStatus.OK
    # The limit where each sample is: the lower of its segment's ends (at a waypoint, of both segments).
    k = np.minimum(np.floor(timed.index).astype(int), n - 2)
    limit = np.minimum(speed[k], speed[k + 1])
    # Tolerance 1e-6 relative: the arc is linear in the spline parameter, so the speed is exact up to
    # toppra's solver tolerance (measured 2e-8 below the limit).
    assert np.all(timed.qd[:, 0] <= limit * (1 + 1e-6))
    # Each zone is long enough to reach its limit in its middle.
    for middle, v in ((0.05, 0.05), (0.2, 0.15)):
        at = np.abs(np.interp(timed.index, np.arange(n), s) - middle) < 0.01
        assert timed.qd[at, 0].min() == pytest.approx(v, rel=1e-6)
    # Faster than the slow zone throughout, slower than the fast zone throughout.
    slow = parametrize(q, s, np.ones(2), np.full(2, 4.0), speed=0.05, dt=0.001)
    fast = parametrize(q, s, np.ones(2), np.full(2, 4.0), speed=0.15, dt=0.001)
    assert fast.duration < timed.duration < slow.duration


def test_a_constant_speed_array_is_the_scalar_bit_for_bit() -> None:
    s = np.linspace(0.0, 0.2, 300)
    q = np.c_[np.sin(10 * s), np.cos(5 * s), 3 * s]
    s[150:160] = s[150]  # a stall: the joints carry the spline parameter there
    args = (q, s, np.full(3, 0.8), np.full(3, 2.0))
    scalar = parametrize(*args, speed=0.05, dt=0.002)
    array = parametrize(*args, speed=np.full(300, 0.05), dt=0.002)
    assert scalar.duration == array.duration
    for a, b in ((scalar.t, array.t), (scalar.q, array.q), (scalar.qd, array.qd), (scalar.index, array.index)):
        np.testing.assert_array_equal(a, b)


def test_a_speed_array_of_the_wrong_length_is_refused() -> None:
    with pytest.raises(ShapeError, match="speed"):
        parametrize(np.zeros((5, 2)), np.linspace(0, 1, 5), np.ones(2), np.ones(2), speed=np.ones(4), dt=0.01)
